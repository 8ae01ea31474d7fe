"""The Python world is `ecodrive eval`'s: IDM driven through the environment from Python,
and `evaluate`'s baseline rows, equal the binary's runs.csv for the same runs."""

import csv
import io
import subprocess

import numpy as np
import pytest

import ecodrive

SCENARIOS, SEEDS = ["C30S20", "C0S50", "C40S10"], [1, 2]


@pytest.fixture(scope="module")
def eval_csv(ecodrive_bin, tmp_path_factory):
    out = tmp_path_factory.mktemp("eval")
    subprocess.run(
        [ecodrive_bin, "eval", "--policies", "idm,graph", "--scenarios", ",".join(SCENARIOS),
         "--seeds", f"{SEEDS[0]}..{SEEDS[-1]}", "--out", str(out)],
        check=True, capture_output=True,
    )
    return (out / "runs.csv").read_text()


def rows_of(text):
    return list(csv.DictReader(io.StringIO(text)))


@pytest.mark.parametrize("baseline", ["idm", "graph"])
def test_a_baseline_driven_through_python_gives_ecodrive_evals_metrics(eval_csv, baseline):
    expected = {(r["policy"], r["scenario"], r["seed"]): r for r in rows_of(eval_csv)}
    env = ecodrive.IntersectionEnv(camera=False)
    for scenario in SCENARIOS:
        for seed in SEEDS:
            _, start = env.reset(options={"scenario": scenario, "traffic_seed": seed})
            while True:
                _, _, term, trunc, info = env.step_baseline(baseline)
                if term or trunc:
                    break
            row = {
                "policy": baseline, "scenario": scenario, "entry_s": start["entry_s"],
                "speed_kph": start["entry_speed_kph"], "seed": seed,
                "energy_kj": info["energy_kj"], "energy_regen_kj": info["energy_regen_kj"],
                "travel_time_s": info["travel_time_s"], "stops": info["stops"],
                "lane_changes": info["lane_changes"], "collisions": info["collisions"],
                "red_light_violations": info["red_light_entries"],
                "completed": info["completed"], "sweep": "grid", "demand_veh_h": None,
                "entry_delay_s": start["entry_delay_s"],
                "exit_speed_kph": info["exit_speed_kph"],
                "exit_debt_kj": info["exit_debt_kj"], "exit_debt_s": info["exit_debt_s"],
                "stopped_s": info["stopped_s"],
            }
            ours = rows_of(ecodrive.runs_csv([row]))[0]
            assert ours == expected[(baseline, scenario, str(seed))]


def test_evaluates_baseline_rows_are_ecodrive_evals_runs_csv_line_for_line(eval_csv):
    rows = ecodrive.evaluate(lambda obs: 5, SCENARIOS, SEEDS, name="keep")
    ours = ecodrive.runs_csv(r for r in rows if r["policy"] != "keep")
    assert ours == eval_csv
    # Scenario by scenario: the baselines, then the Python policy, on the same seeds.
    assert [r["policy"] for r in rows[:6]] == ["idm", "idm", "graph", "graph", "keep", "keep"]


def test_a_python_policy_runs_behind_the_rules_and_is_safe():
    rng = np.random.default_rng(0)
    rows = ecodrive.evaluate(lambda obs: int(rng.integers(13)), ["C20S50", "C50S30"], [1], baselines=())
    assert len(rows) == 2
    for r in rows:
        assert r["policy"] == "python" and r["completed"]
        assert (r["collisions"], r["red_light_violations"]) == (0, 0)
    assert ecodrive.runs_csv(rows).splitlines()[0] == ",".join(ecodrive.HEADER)


def test_evaluate_refuses_what_it_cannot_run():
    with pytest.raises(ValueError, match="unknown baseline"):
        ecodrive.evaluate(lambda o: 5, ["C0S10"], [1], baselines=["mpc"])
    with pytest.raises(ValueError, match="invalid scenario"):
        ecodrive.evaluate(lambda o: 5, ["C0S99"], [1])
    with pytest.raises(ValueError, match="at least one"):
        ecodrive.evaluate(lambda o: 5, [], [1])
