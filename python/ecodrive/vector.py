"""`ecodrive.VectorEnv`: n environments stepped together inside Rust, on all cores with the
GIL released, as a `gymnasium.vector.VectorEnv` with Gymnasium 1.x's next-step autoreset.

Sub-environment i behaves bit for bit as an `IntersectionEnv` reset with seed `seed + i`
(its traffic seeds drawn from its own `np_random`, episode after episode), so
`VectorEnv(n)` and `SyncVectorEnv` over n `IntersectionEnv`s give the same arrays."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from ._settings import ACTIONS, FRAME_SHAPE, Episodes, Outputs, Settings, observation_space
from .env import RENDER_FPS


class VectorEnv(gym.vector.VectorEnv):
    """`num_envs` `IntersectionEnv`s (the same keyword options, see there) stepped in one
    Rust call.

    `step(actions)` takes an int array of shape (num_envs,); observations, rewards and
    flags come back as batched arrays, `info` as Gymnasium's vector info (an array per key
    with its `_key` mask). An environment whose episode ended is reset by the next `step`
    (reward 0, not done, its action ignored), as `autoreset_mode = NEXT_STEP` declares.
    `copy=False` hands out arrays the next call does not touch either way: each call
    returns fresh arrays, so the flag only exists for Gymnasium's signature.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": RENDER_FPS,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(self, num_envs: int, render_mode: str | None = None, **options: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a whole number >= 1, not {num_envs!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.settings = Settings.checked(options)
        self._batch = self.settings.batch(self.num_envs)
        self._episodes = Episodes(self.settings)
        self.single_observation_space = observation_space(self.settings.camera)
        self.single_action_space = spaces.Discrete(ACTIONS)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._seeds = np.zeros(self.num_envs, np.uint64)
        self._autoreset = np.zeros(self.num_envs, np.bool_)
        self._started = False

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Resets every environment (or those in `options["reset_mask"]`): `seed` an int
        (environment i gets `seed + i`), one seed per environment, or None."""
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} environments")
        if mask is None:
            mask = np.ones(self.num_envs, np.bool_)
        mask = np.asarray(mask)
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
            raise ValueError(
                f"options['reset_mask'] must be a bool array of shape ({self.num_envs},) "
                "with at least one True"
            )
        self._episodes.update(options)
        envs = [int(i) for i in np.flatnonzero(mask)]
        for i in envs:
            # As gymnasium.Env.reset: a seed reseeds, no seed keeps (or first creates) it.
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
        if seed is not None and isinstance(seed, (int, np.integer)):
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
        traffic = [self._next_seed(i) for i in envs]
        out = Outputs(self._batch.reset(envs, traffic, self._episodes.scenario), self.num_envs)
        self._autoreset[mask] = False
        self._started = True
        return out.obs(), self._infos(out)

    def step(
        self, actions: Any
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("step before reset: call reset() first")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(
                f"actions must be an integer array of shape ({self.num_envs},), "
                f"not {actions.dtype} {actions.shape}"
            )
        resets = [(int(i), self._next_seed(int(i))) for i in np.flatnonzero(self._autoreset)]
        out = Outputs(self._batch.step(actions.tolist(), resets), self.num_envs)
        self._autoreset = out.terminated | out.truncated
        return out.obs(), out.rewards, out.terminated, out.truncated, self._infos(out)

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Each environment's 320x160 camera frame (with `render_mode="rgb_array"`)."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(
            np.frombuffer(self._batch.frame(i), np.uint8).reshape(FRAME_SHAPE)
            for i in range(self.num_envs)
        )

    def _next_seed(self, i: int) -> int:
        """Environment i's next traffic seed, drawn from its own np_random as
        `IntersectionEnv.reset` draws it."""
        seed = self._episodes.seed(self._rngs[i])
        self._seeds[i] = seed
        return seed

    def _infos(self, out: Outputs) -> dict[str, Any]:
        infos = out.infos()
        infos["traffic_seed"] = self._seeds.copy()
        infos["_traffic_seed"] = infos["_stops"]
        return infos
