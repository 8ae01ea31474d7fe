"""Throughput of the Python environments (docs/python.md quotes it):

    python/.venv/bin/python python/bench.py [--seconds 3]

after `make python` (a release build). Each figure runs random actions (seeded) for about
`--seconds` of wall time, episode resets (120 s warm-up each) included, and reports
decisions per second from Python, per second of wall time and per second of this
process's CPU time (all its threads): the second does not depend on what else shares the
machine's cores, the first does.
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np

import ecodrive


def rates(n: int, wall0: float, cpu0: float) -> tuple[float, float]:
    return n / (time.perf_counter() - wall0), n / (time.process_time() - cpu0)


def single(seconds: float, make) -> tuple[float, float]:
    env = make()
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    actions = rng.integers(0, 13, 1 << 16).tolist()
    n, start, cpu = 0, time.perf_counter(), time.process_time()
    while True:
        for _ in range(1000):
            _, _, term, trunc, _ = env.step(actions[n & 0xFFFF])
            n += 1
            if term or trunc:
                env.reset()
        if time.perf_counter() - start >= seconds:
            return rates(n, start, cpu)


def vector(seconds: float, num_envs: int, camera: bool) -> tuple[float, float]:
    env = ecodrive.VectorEnv(num_envs, camera=camera)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    n, start, cpu = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - start < seconds:
        env.step(rng.integers(0, 13, num_envs))
        n += num_envs
    return rates(n, start, cpu)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=3.0, help="wall time per figure")
    p.add_argument("--envs", type=int, default=16, help="VectorEnv size")
    args = p.parse_args()
    s, n = args.seconds, args.envs
    rows = [
        ("IntersectionEnv, no camera", single(s, lambda: ecodrive.IntersectionEnv(camera=False))),
        (
            "gym.make('ecodrive/Intersection-v0'), no camera (Gymnasium's wrappers)",
            single(s, lambda: gym.make("ecodrive/Intersection-v0", camera=False)),
        ),
        ("IntersectionEnv, camera", single(s, lambda: ecodrive.IntersectionEnv(camera=True))),
        (f"VectorEnv({n}), no camera, total", vector(s, n, camera=False)),
        (f"VectorEnv({n}), camera, total", vector(s, n, camera=True)),
    ]
    print(f"{os.cpu_count()} cores, random actions, resets included, {s:g} s per figure")
    print("| environment | decisions/s (wall) | decisions per CPU-second |\n|---|---|---|")
    for name, (wall, cpu) in rows:
        print(f"| {name} | {wall:,.0f} | {cpu:,.0f} |")


if __name__ == "__main__":
    main()
