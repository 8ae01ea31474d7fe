"""ecodrive: the signalized-intersection eco-driving world of `ecodrive-core` from Python.

- `IntersectionEnv`: the hybrid agent's training environment as a `gymnasium.Env`
  (registered as `ecodrive/Intersection-v0`).
- `VectorEnv(num_envs, ...)`: n of them stepped inside Rust on all cores.
- `evaluate(policy, scenarios, seeds)`: a Python policy through the paper's protocol, with
  IDM and GBTPA on the same runs, as `ecodrive eval`'s rows; `runs_csv(rows)` writes them.

docs/python.md has the details and the measured figures.
"""

import gymnasium as gym

from .env import IntersectionEnv
from .evaluate import GRID, HEADER, evaluate, runs_csv
from .vector import VectorEnv

__all__ = ["GRID", "HEADER", "IntersectionEnv", "VectorEnv", "evaluate", "runs_csv"]

ENV_ID = "ecodrive/Intersection-v0"

if ENV_ID not in gym.registry:
    # The time limit is the world's own (300 s, truncated): no TimeLimit wrapper needed.
    gym.register(
        id=ENV_ID,
        entry_point="ecodrive.env:IntersectionEnv",
        vector_entry_point="ecodrive.vector:VectorEnv",
    )
