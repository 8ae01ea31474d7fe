"""Stable-Baselines3 DQN on the vector observation, compared with random actions and IDM.

Needs the package and Stable-Baselines3 (which brings PyTorch):

    pip install ./python stable-baselines3        # or: make python, then
    python/.venv/bin/pip install stable-baselines3
    python python/examples/sb3_dqn.py [--steps 30000] [--seed 0]

It trains a DQN (MLP on the flattened 4x13 select-stacked vector, the hybrid agent's rules
on) for `--steps` decisions, then runs the trained policy, random actions and IDM through
`ecodrive.evaluate` on the same scenarios and traffic seeds and prints the mean episode
return (the LSTR reward it was trained on), energy and travel time of each.
docs/python.md says how long it takes.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from gymnasium.wrappers import FlattenObservation
from stable_baselines3 import DQN

import ecodrive

SCENARIOS = ["C0S30", "C10S50", "C20S20", "C30S40", "C40S10", "C50S30"]
SEEDS = [101, 102, 103]


def episode_return(policy, scenario: str, seed: int) -> float:
    env = ecodrive.IntersectionEnv(camera=False, scenario=scenario, traffic_seed=seed)
    obs, _ = env.reset()
    total = 0.0
    while True:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        total += reward
        if terminated or truncated:
            return total


def main() -> None:
    p = argparse.ArgumentParser(description="SB3 DQN on ecodrive's vector observation")
    p.add_argument("--steps", type=int, default=30_000, help="training decisions")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    # Training: random entries and fresh traffic per episode, drawn from the seed.
    env = FlattenObservation(ecodrive.IntersectionEnv(camera=False))
    env.reset(seed=args.seed)
    model = DQN(
        "MlpPolicy",
        env,
        learning_rate=2.5e-4,
        buffer_size=50_000,
        learning_starts=2_000,
        batch_size=64,
        gamma=0.99,
        train_freq=4,
        target_update_interval=2_000,
        exploration_fraction=0.3,
        exploration_final_eps=0.02,
        policy_kwargs={"net_arch": [128, 128]},
        seed=args.seed,
        verbose=0,
    )
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps, progress_bar=False)
    print(f"trained {args.steps} decisions in {time.perf_counter() - start:.0f} s")

    def dqn(obs):
        # FlattenObservation of Dict(vector=(4, 13)) is the vector row by row.
        return int(model.predict(obs["vector"].reshape(-1), deterministic=True)[0])

    rng = np.random.default_rng(args.seed)

    def random(obs):
        return int(rng.integers(13))

    rows = ecodrive.evaluate(dqn, SCENARIOS, SEEDS, name="dqn", baselines=("idm",))
    rows += ecodrive.evaluate(random, SCENARIOS, SEEDS, name="random", baselines=())
    returns = {
        name: statistics.mean(episode_return(pol, s, seed) for s in SCENARIOS for seed in SEEDS)
        for name, pol in [("dqn", dqn), ("random", random)]
    }
    print("| policy | mean return | energy kJ | travel time s | collisions | red-light entries |")
    print("|---|---|---|---|---|---|")
    for name in ["dqn", "random", "idm"]:
        mine = [r for r in rows if r["policy"] == name]
        ret = f"{returns[name]:.1f}" if name in returns else "-"
        print(
            f"| {name} | {ret} | {statistics.mean(r['energy_kj'] for r in mine):.1f} "
            f"| {statistics.mean(r['travel_time_s'] for r in mine):.1f} "
            f"| {sum(r['collisions'] for r in mine)} | {sum(r['red_light_violations'] for r in mine)} |"
        )
    beats = returns["dqn"] > returns["random"]
    print("the DQN beats random actions" if beats else "the DQN does NOT beat random actions yet: train longer")


if __name__ == "__main__":
    main()
