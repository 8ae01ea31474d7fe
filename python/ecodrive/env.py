"""`ecodrive.IntersectionEnv`: the training environment of `ecodrive-core` (`agent::Env`) as
a `gymnasium.Env`. A thin Python class over the Rust batch of one environment, since a PyO3
class cannot subclass `gymnasium.Env`."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._settings import ACTIONS, FRAME_SHAPE, Episodes, Outputs, Settings, observation_space

# One decision is decision_every = 4 physics steps of 0.02 s: 12.5 decisions per second.
RENDER_FPS = 12.5


class IntersectionEnv(gym.Env):
    """The signalized approach with the ego driven by the hybrid agent (the paper's HRL):
    one step is one decision (4 physics steps, the rules applied at each) with one of 13
    actions (0..=10: accelerations +1.0 .. -1.0 x 3 m/s^2; 11/12: lane change left/right),
    rewarded with the LSTR reward.

    Args (keywords):
        render_mode: None or "rgb_array" (`render()` returns the 320x160 camera frame).
        camera: observe the select-stacked camera (12, 80, 80) besides the vector.
        rules: the hybrid agent's decision manager and safety rules (off: raw control,
            where the ego can collide and enter on red).
        scenario: "C30S20" (entry cycle second, entry km/h) or None / "random": the
            training entry, drawn per episode from the traffic seed.
        traffic_seed: fix the traffic of every episode (as `ecodrive eval --seeds N`);
            None: drawn from `self.np_random` at each reset.
        config: a world configuration TOML file (every key optional, as `ecodrive
            simulate --config`).
        demand: background arrivals, veh/h in every lane (one value) or per lane.
        reward_weights: LSTR weights by name (velocity, energy, time, lanechange, danger,
            gp, hold, the price of a second held by the stop-in-red rule, and stand, of a
            second stood still); the paper's for those not named (hold and stand 0).
        entry_speed_kph: the random entry speed's range (default (10, 50)).
        stop_rule: "paper" (None, the default) or "arrival": in red, stop-in-red lets
            through an ego that reaches the line after green at its current speed, and caps
            its acceleration so that it still does (docs/agent.md); a network trained so
            drives so in `ecodrive eval` when its manifest says `stop_rule: arrival`.
        queue_start: the decision manager's queue start (docs/agent.md "3b."); None or
            True, the default, runs it as evaluation always does; False trains without it
            (`ecodrive train --set queue_start=false`).

    `reset(options=...)` takes `scenario` and `traffic_seed` for one episode and the ones
    after it. `info` holds every LSTR term (unweighted), the run's energy (truncated and
    regen, kJ), travel time, stops, lane changes, collisions, red-light entries,
    `crossing_eta_s` (the earliest the ego could cross the stop line from the new state with
    the road to itself, s, also after a reset: the potential of `ecodrive train --set
    shaping=K`), and `traffic_seed` and `scenario`, which rerun the episode natively.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}

    def __init__(self, render_mode: str | None = None, **options: Any):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self.render_mode = render_mode
        self.settings = Settings.checked(options)
        self._batch = self.settings.batch(1)
        self._episodes = Episodes(self.settings)
        self._seed: int | None = None
        self._done = True
        self.observation_space = observation_space(self.settings.camera)
        self.action_space = spaces.Discrete(ACTIONS)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        self._episodes.update(options)
        seed = self._episodes.seed(self.np_random)
        out = Outputs(self._batch.reset([0], [seed], self._episodes.scenario), 1)
        self._seed, self._done = seed, False
        return out.obs(0), self._reset_info(out)

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        return self._finish(Outputs(self._batch.step([_action(action)], []), 1))

    def step_baseline(
        self, name: str
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One decision driven by the baseline `name` ("idm" or "graph") instead of an
        action, observed and rewarded as `step`. An episode of these is the baseline's run in
        `ecodrive eval` for the same scenario and traffic seed, bit for bit; its observations
        with `info["action"]` (the action nearest to what the baseline did) are
        demonstrations for imitation learning."""
        return self._finish(Outputs(self._batch.step_baseline(name, []), 1))

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._seed is None:
            raise RuntimeError("render before reset: call reset() first")
        return np.frombuffer(self._batch.frame(0), np.uint8).reshape(FRAME_SHAPE)

    def _finish(self, out: Outputs):
        info = out.info_of(0)
        info["traffic_seed"] = self._seed
        terminated, truncated = bool(out.terminated[0]), bool(out.truncated[0])
        self._done = terminated or truncated
        return out.obs(0), float(out.rewards[0]), terminated, truncated, info

    def _reset_info(self, out: Outputs) -> dict[str, Any]:
        info = out.info_of(0)
        return {
            "scenario": self._batch.scenario(0),
            "traffic_seed": self._seed,
            "entry_s": info["entry_s"],
            "entry_speed_kph": info["entry_speed_kph"],
            "entry_delay_s": info["entry_delay_s"],
            "crossing_eta_s": info["crossing_eta_s"],
        }


def _action(action: Any) -> int:
    """An action as the index Rust checks (0..13): Python and numpy integers, and 0-d
    integer arrays (what `Discrete.sample()` and most libraries' policies return)."""
    if isinstance(action, np.ndarray) and action.shape == ():
        action = action.item()
    if isinstance(action, (int, np.integer)) and not isinstance(action, (bool, np.bool_)):
        return int(action)
    raise ValueError(f"action {action!r} is not one of the agent's actions 0..13")
