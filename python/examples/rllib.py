"""Ray RLlib PPO on ecodrive with several env runners: the same script on a laptop and on a
Ray cluster, where only `--address` changes.

Needs the package and RLlib (which brings PyTorch) on every machine that runs env runners:

    pip install ./python "ray[rllib]" torch
    python python/examples/rllib.py [--runners 2] [--iterations 5]        # local Ray
    python python/examples/rllib.py --address auto --runners 32            # on a cluster node
    python python/examples/rllib.py --address ray://HEAD:10001 --runners 32  # Ray client

Each env runner steps `--envs-per-runner` environments (RLlib vectorizes them); the world
runs in Rust, so a runner spends its time in the policy, not in the simulator.
docs/python.md says how long it takes.
"""

from __future__ import annotations

import argparse
import time

import ray
from gymnasium.wrappers import FlattenObservation
from ray.rllib.algorithms.ppo import PPOConfig
from ray.tune.registry import register_env


def make_env(config: dict):
    # Imported here: runners on other machines import ecodrive in their own process.
    import ecodrive

    return FlattenObservation(ecodrive.IntersectionEnv(camera=False, **config))


def main() -> None:
    p = argparse.ArgumentParser(description="RLlib PPO on ecodrive")
    p.add_argument("--address", default=None, help="Ray cluster address (default: start Ray locally)")
    p.add_argument("--runners", type=int, default=2, help="env runners (processes)")
    p.add_argument("--envs-per-runner", type=int, default=4)
    p.add_argument("--iterations", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    ray.init(address=args.address)
    register_env("ecodrive", make_env)
    config = (
        PPOConfig()
        .environment("ecodrive", env_config={})
        .env_runners(
            num_env_runners=args.runners,
            num_envs_per_env_runner=args.envs_per_runner,
            # Episodes are 500-3,000 decisions: keep fragments short, so runners hand in often.
            rollout_fragment_length=250,
        )
        .training(
            lr=3e-4,
            gamma=0.99,
            train_batch_size_per_learner=args.runners * args.envs_per_runner * 250,
            minibatch_size=256,
            num_epochs=5,
        )
        .debugging(seed=args.seed)
    )
    # Ray >= 2.43 calls it build_algo(); earlier releases build().
    algo = getattr(config, "build_algo", config.build)()
    for i in range(args.iterations):
        start = time.perf_counter()
        result = algo.train()
        runners = result.get("env_runners", {})
        # An iteration in which no episode ended reports no (or a NaN) mean return.
        mean = runners.get("episode_return_mean", float("nan"))
        returns = "no episode ended" if mean != mean else f"mean return {mean:.1f}"
        print(
            f"iteration {i}: {runners.get('num_env_steps_sampled_lifetime', '?')} decisions sampled, "
            f"{returns}, {time.perf_counter() - start:.1f} s"
        )
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
