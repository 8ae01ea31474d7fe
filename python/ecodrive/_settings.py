"""What the environments share: their options, checked once, and the buffers the Rust batch
hands back, read as numpy arrays without copying them again."""

from __future__ import annotations

import inspect
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from . import _ecodrive

STACK, OBS_LEN = _ecodrive.STACK, _ecodrive.OBS_LEN
IMAGE_SHAPE = tuple(_ecodrive.IMAGE_SHAPE)
FRAME_SHAPE = tuple(_ecodrive.FRAME_SHAPE)
ACTIONS = _ecodrive.ACTIONS
INFO_KEYS = tuple(name for name, _ in _ecodrive.INFO_KEYS)
_DTYPES = {"f": np.float64, "i": np.int64, "b": np.bool_}
INFO_DTYPES = {name: _DTYPES[kind] for name, kind in _ecodrive.INFO_KEYS}
# Traffic seeds drawn from np_random lie in [0, 2^32): every one can be rerun with
# `ecodrive eval --seeds N` or typed into the page.
SEED_BOUND = 2**32
RESET_OPTIONS = ("scenario", "traffic_seed")


def observation_space(camera: bool) -> spaces.Dict:
    """Dict(vector=(4, 13) float32 [, camera=(12, 80, 80) uint8]): the select-stacked
    observation vector (oldest first; scaled to about [0, 1], unbounded above since a
    configured world may have traffic faster than the speed limit) and camera frames."""
    parts: dict[str, spaces.Space] = {
        "vector": spaces.Box(0.0, np.inf, (STACK, OBS_LEN), np.float32),
    }
    if camera:
        parts["camera"] = spaces.Box(0, 255, IMAGE_SHAPE, np.uint8)
    return spaces.Dict(parts)


def scenario_name(scenario: str | None) -> str | None:
    """`"C30S20"` as given; None or `"random"`: a random entry per episode."""
    if scenario is None or scenario == "random":
        return None
    if not isinstance(scenario, str):
        raise TypeError(f"scenario must be a name like 'C30S20' or 'random', not {scenario!r}")
    return scenario


def checked_seed(seed: Any) -> int | None:
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise ValueError(f"traffic_seed must be a whole number in [0, 2^64), not {seed!r}")
    return int(seed)


@dataclass(frozen=True)
class Settings:
    """The constructor's options, checked (the Rust side checks the world and the weights
    and names the field at fault)."""

    camera: bool
    rules: bool
    scenario: str | None
    traffic_seed: int | None
    config: str | None
    demand: list[float] | None
    weights: str | None
    entry_speed_kph: tuple[float, float] | None
    stop_rule: str | None
    queue_start: bool | None

    @staticmethod
    def of(
        *,
        camera: bool = True,
        rules: bool = True,
        scenario: str | None = None,
        traffic_seed: int | None = None,
        config: str | os.PathLike | None = None,
        demand: float | Sequence[float] | None = None,
        reward_weights: Mapping[str, float] | None = None,
        entry_speed_kph: tuple[float, float] | None = None,
        stop_rule: str | None = None,
        queue_start: bool | None = None,
    ) -> Settings:
        """The environments' options (IntersectionEnv's docstring says what each does)."""
        text = None
        if config is not None:
            with open(config, encoding="utf-8") as f:
                text = f.read()
        if demand is not None:
            demand = [float(demand)] if np.isscalar(demand) else [float(d) for d in demand]
        weights = None
        if reward_weights is not None:
            if not isinstance(reward_weights, Mapping):
                raise TypeError(
                    "reward_weights must be a mapping like {'energy': 0.35}, "
                    f"not {reward_weights!r}"
                )
            weights = ",".join(f"{k}={float(v)!r}" for k, v in reward_weights.items())
        if entry_speed_kph is not None:
            lo, hi = entry_speed_kph
            entry_speed_kph = (float(lo), float(hi))
        if stop_rule is not None and not isinstance(stop_rule, str):
            raise TypeError(f"stop_rule must be 'paper' or 'arrival', not {stop_rule!r}")
        if queue_start is not None and not isinstance(queue_start, (bool, np.bool_)):
            raise TypeError(f"queue_start must be True or False, not {queue_start!r}")
        return Settings(
            camera=bool(camera),
            rules=bool(rules),
            scenario=scenario_name(scenario),
            traffic_seed=checked_seed(traffic_seed),
            config=text,
            demand=demand,
            weights=weights,
            entry_speed_kph=entry_speed_kph,
            stop_rule=stop_rule,
            queue_start=None if queue_start is None else bool(queue_start),
        )

    @staticmethod
    def checked(options: dict[str, Any]) -> Settings:
        """`Settings.of(**options)`, an unknown option named as such."""
        known = [p for p in inspect.signature(Settings.of).parameters]
        unknown = sorted(set(options) - set(known))
        if unknown:
            raise TypeError(f"unknown option(s) {unknown}: the options are {known}")
        return Settings.of(**options)

    def batch(self, n: int) -> _ecodrive.Batch:
        return _ecodrive.Batch(
            n,
            self.camera,
            self.rules,
            config=self.config,
            demand=self.demand,
            weights=self.weights,
            entry_speed_kph=self.entry_speed_kph,
            stop_rule=self.stop_rule,
            queue_start=self.queue_start,
        )


class Episodes:
    """The entry and traffic seed of the coming episodes: the constructor's, changed by
    reset options, which hold for the episodes after them too."""

    def __init__(self, settings: Settings):
        self.scenario = settings.scenario
        self.traffic_seed = settings.traffic_seed

    def update(self, options: Mapping[str, Any] | None) -> None:
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {unknown}: the options are {list(RESET_OPTIONS)}"
            )
        if "scenario" in options:
            self.scenario = scenario_name(options["scenario"])
        if "traffic_seed" in options:
            self.traffic_seed = checked_seed(options["traffic_seed"])

    def seed(self, rng: np.random.Generator) -> int:
        """The next episode's traffic seed: the fixed one, else a draw from `rng` (the
        environment's np_random)."""
        if self.traffic_seed is not None:
            return self.traffic_seed
        return int(rng.integers(SEED_BOUND))


class Outputs:
    """One batch call's results as numpy arrays over the returned bytearrays (writable, no
    copy): vectors (n, 4, 13) f32, camera (n, 12, 80, 80) u8 or None, rewards (n,) f64,
    terminated and truncated (n,) bool, info (n, len(INFO_KEYS)) f64."""

    __slots__ = ("vectors", "camera", "rewards", "terminated", "truncated", "info")

    def __init__(self, raw: tuple, n: int):
        vectors, camera, rewards, terminated, truncated, info = raw
        self.vectors = np.frombuffer(vectors, np.float32).reshape(n, STACK, OBS_LEN)
        self.camera = (
            None if camera is None else np.frombuffer(camera, np.uint8).reshape(n, *IMAGE_SHAPE)
        )
        self.rewards = np.frombuffer(rewards, np.float64)
        self.terminated = np.frombuffer(terminated, np.bool_)
        self.truncated = np.frombuffer(truncated, np.bool_)
        self.info = np.frombuffer(info, np.float64).reshape(n, len(INFO_KEYS))

    def obs(self, k: int | None = None) -> dict[str, np.ndarray]:
        """Environment k's observation (None: the batch's)."""
        pick = slice(None) if k is None else k
        obs = {"vector": self.vectors[pick]}
        if self.camera is not None:
            obs["camera"] = self.camera[pick]
        return obs

    def info_of(self, k: int) -> dict[str, Any]:
        """Environment k's info as Python scalars."""
        row = self.info[k].tolist()
        return {
            name: (v if dtype is np.float64 else bool(v) if dtype is np.bool_ else int(v))
            for (name, dtype), v in zip(INFO_DTYPES.items(), row)
        }

    def infos(self) -> dict[str, np.ndarray]:
        """The batch's info as Gymnasium's vector info: an array per key and a `_key` mask
        (every environment has every key)."""
        out: dict[str, np.ndarray] = {}
        every = np.ones(len(self.rewards), np.bool_)
        for k, (name, dtype) in enumerate(INFO_DTYPES.items()):
            out[name] = self.info[:, k].astype(dtype)
            out["_" + name] = every
        return out
