"""`ecodrive.evaluate`: a Python policy through the paper's protocol, beside IDM and GBTPA
on the same runs, with `ecodrive eval`'s per-run rows (`runs.csv`)."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from . import _ecodrive
from .env import IntersectionEnv

# The columns of `ecodrive eval`'s runs.csv, in its order.
HEADER = (
    "policy,scenario,entry_s,speed_kph,seed,energy_kj,energy_regen_kj,travel_time_s,stops,"
    "lane_changes,collisions,red_light_violations,completed,sweep,demand_veh_h,entry_delay_s,"
    "exit_speed_kph,exit_debt_kj,exit_debt_s,stopped_s"
).split(",")

# The paper's grid, C-major as `ecodrive eval --scenarios all` runs it.
GRID = [f"C{c}S{s}" for c in (0, 10, 20, 30, 40, 50) for s in (10, 20, 30, 40, 50)]


def evaluate(
    policy: Callable[[dict[str, Any]], int],
    scenarios: str | Sequence[str] = "all",
    seeds: Iterable[int] = range(1, 11),
    *,
    name: str = "python",
    baselines: Sequence[str] = ("idm", "graph"),
    camera: bool = False,
    config: str | os.PathLike | None = None,
    demand: float | None = None,
) -> list[dict[str, Any]]:
    """Runs `policy` (a callable from an `IntersectionEnv` observation to an action in
    0..13) behind the hybrid agent's rules on every scenario x traffic seed, and the
    `baselines` on the same runs. Returns `ecodrive eval`'s rows (see `HEADER`), scenario
    by scenario, then policy (the baselines, then `name`), then seed: the baselines' rows
    are the ones `ecodrive eval --policies idm,graph --scenarios ... --seeds ...` writes.

    `scenarios` is "all" (the paper's 30) or names like "C30S20"; `camera` gives the policy
    the camera too; `config` and `demand` as for `IntersectionEnv` (`demand`: veh/h in
    every lane, the `demand_veh_h` column)."""
    names = GRID if scenarios == "all" else [scenarios] if isinstance(scenarios, str) else list(scenarios)
    seeds = [int(s) for s in seeds]
    if not names or not seeds:
        raise ValueError("evaluate needs at least one scenario and one seed")
    if not callable(policy):
        raise TypeError(f"policy must be a callable from an observation to an action, not {policy!r}")
    text = None
    if config is not None:
        with open(config, encoding="utf-8") as f:
            text = f.read()
    demands = None if demand is None else [float(demand)]
    base = _ecodrive.run_baselines(list(baselines), names, seeds, config=text, demand=demands)
    env = IntersectionEnv(camera=camera, config=config, demand=demand)
    rows: list[dict[str, Any]] = []
    per_scenario = len(baselines) * len(seeds)
    for k, scenario in enumerate(names):
        rows += [_complete(r, demand) for r in base[k * per_scenario : (k + 1) * per_scenario]]
        for seed in seeds:
            rows.append(_complete(_run(env, policy, name, scenario, seed), demand))
    return rows


def _run(env: IntersectionEnv, policy: Callable, name: str, scenario: str, seed: int) -> dict:
    obs, start = env.reset(options={"scenario": scenario, "traffic_seed": seed})
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            break
    return {
        "policy": name,
        "scenario": start["scenario"],
        "entry_s": start["entry_s"],
        "speed_kph": start["entry_speed_kph"],
        "seed": seed,
        "energy_kj": info["energy_kj"],
        "energy_regen_kj": info["energy_regen_kj"],
        "travel_time_s": info["travel_time_s"],
        "stops": info["stops"],
        "lane_changes": info["lane_changes"],
        "collisions": info["collisions"],
        "red_light_violations": info["red_light_entries"],
        "completed": info["completed"],
        "entry_delay_s": start["entry_delay_s"],
        "exit_speed_kph": info["exit_speed_kph"],
        "exit_debt_kj": info["exit_debt_kj"],
        "exit_debt_s": info["exit_debt_s"],
        "stopped_s": info["stopped_s"],
    }


def _complete(row: dict, demand: float | None) -> dict:
    row["sweep"] = "grid"
    row["demand_veh_h"] = demand
    return {k: row[k] for k in HEADER}


def runs_csv(rows: Iterable[dict[str, Any]]) -> str:
    """The rows as `ecodrive eval` writes runs.csv, number for number."""
    lines = [",".join(HEADER)]
    for r in rows:
        lines.append(
            ",".join(
                [
                    r["policy"],
                    r["scenario"],
                    _num(r["entry_s"]),
                    _num(r["speed_kph"]),
                    str(r["seed"]),
                    f"{r['energy_kj']:.4f}",
                    f"{r['energy_regen_kj']:.4f}",
                    f"{r['travel_time_s']:.3f}",
                    str(r["stops"]),
                    str(r["lane_changes"]),
                    str(r["collisions"]),
                    str(r["red_light_violations"]),
                    str(r["completed"]).lower(),
                    r["sweep"],
                    "" if r["demand_veh_h"] is None else _num(r["demand_veh_h"]),
                    f"{r['entry_delay_s']:.2f}",
                    f"{r['exit_speed_kph']:.3f}",
                    f"{r['exit_debt_kj']:.4f}",
                    f"{r['exit_debt_s']:.3f}",
                    f"{r['stopped_s']:.2f}",
                ]
            )
        )
    return "\n".join(lines) + "\n"


def _num(x: float) -> str:
    """A float as Rust's `{}` prints it: the shortest round trip, whole numbers bare."""
    return str(int(x)) if float(x).is_integer() else repr(float(x))
