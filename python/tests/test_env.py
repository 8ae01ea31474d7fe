"""IntersectionEnv: Gymnasium's checker, determinism, options and errors."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ecodrive
from ecodrive._settings import INFO_KEYS


def bits(obs):
    return {k: v.tobytes() for k, v in obs.items()}


@pytest.mark.parametrize("camera", [False, True])
def test_it_passes_gymnasiums_env_checker(camera):
    check_env(ecodrive.IntersectionEnv(camera=camera, render_mode="rgb_array"), skip_render_check=False)


def test_it_is_registered_and_made_through_gymnasium():
    env = gym.make("ecodrive/Intersection-v0", camera=False)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"vector"} and obs["vector"].shape == (4, 13)
    assert env.unwrapped.action_space == gym.spaces.Discrete(13)
    vec = gym.make_vec("ecodrive/Intersection-v0", num_envs=2, vectorization_mode="vector_entry_point", camera=False)
    assert isinstance(vec.unwrapped, ecodrive.VectorEnv) and vec.num_envs == 2


def test_the_camera_observation_and_the_rendered_frame():
    env = ecodrive.IntersectionEnv(render_mode="rgb_array", scenario="C30S20", traffic_seed=1)
    obs, _ = env.reset()
    assert obs["camera"].shape == (12, 80, 80) and obs["camera"].dtype == np.uint8
    # The first frame fills the stack.
    assert all((obs["camera"][3 * k : 3 * k + 3] == obs["camera"][:3]).all() for k in range(4))
    frame = env.render()
    assert frame.shape == (160, 320, 3) and frame.dtype == np.uint8 and frame.std() > 10
    obs, *_ = env.step(0)
    assert obs["camera"].shape == (12, 80, 80)


def run(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [(bits(obs), info["traffic_seed"])]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((bits(obs), r, term, trunc, sorted(info.items())))
        if term or trunc:
            obs, info = env.reset()
            out.append((bits(obs), info["traffic_seed"]))
    return out


def test_same_seed_same_bits_and_another_seed_other_traffic():
    actions = np.random.default_rng(0).integers(0, 13, 1500)
    env = ecodrive.IntersectionEnv(camera=False)
    a, b = run(env, 5, actions), run(ecodrive.IntersectionEnv(camera=False), 5, actions)
    assert a == b
    assert run(env, 6, actions[:5]) != a[: len(run(env, 6, actions[:5]))]


def test_the_traffic_seed_and_scenario_fix_the_episode_as_ecodrive_eval_does():
    env = ecodrive.IntersectionEnv(camera=False)
    o1, i1 = env.reset(seed=1, options={"scenario": "C30S20", "traffic_seed": 7})
    o2, i2 = env.reset(seed=99)  # options persist: the same episode again
    assert bits(o1) == bits(o2) and i1 == i2
    assert i1["scenario"] == "C30S20" and i1["traffic_seed"] == 7
    assert (i1["entry_s"], i1["entry_speed_kph"]) == (30.0, 20.0)
    _, i3 = env.reset(seed=3, options={"scenario": "random", "traffic_seed": None})
    assert i3["scenario"] != "C30S20" and 0 <= i3["entry_s"] < 64 and 10 <= i3["entry_speed_kph"] <= 50


def test_info_has_every_reward_term_and_the_runs_measures():
    env = ecodrive.IntersectionEnv(camera=False, scenario="C0S50", traffic_seed=1)
    env.reset()
    _, reward, *_, info = env.step(5)
    assert set(INFO_KEYS) <= set(info)
    terms = ["velocity", "energy", "time", "lanechange", "danger", "gp", "hold", "stand"]
    weights = dict(zip(terms, [2.0, 0.1, 0.002, 3.0, 1.0, 0.1, 0.0, 0.0]))
    assert reward == pytest.approx(sum(weights[t] * info[f"reward_{t}"] for t in terms))
    for key in ["energy_kj", "energy_regen_kj", "travel_time_s", "stops", "lane_changes",
                "collisions", "red_light_entries", "traffic_seed", "speed", "action"]:
        assert key in info, key
    assert info["action"] == 5 and info["physics_steps"] == 4


def test_reward_weights_change_the_reward():
    w = {"velocity": 0.0, "energy": 0.0, "time": 0.0, "lanechange": 0.0, "danger": 0.0, "gp": 1.0}
    env = ecodrive.IntersectionEnv(camera=False, scenario="C0S50", traffic_seed=1, reward_weights=w)
    env.reset()
    _, reward, *_, info = env.step(0)
    assert reward == info["reward_gp"]


def test_without_the_rules_the_ego_is_raw_controlled():
    # Full throttle all the way: the rules brake for the queue and the red light; raw
    # control does not, so the two runs part.
    def drive(rules):
        env = ecodrive.IntersectionEnv(camera=False, rules=rules, scenario="C20S50", traffic_seed=1)
        env.reset()
        while True:
            _, _, term, trunc, info = env.step(0)
            if term or trunc:
                return info
    ruled, raw = drive(True), drive(False)
    assert (ruled["collisions"], ruled["red_light_entries"]) == (0, 0)
    assert raw != ruled
    assert raw["collisions"] + raw["red_light_entries"] > 0


def _hold_speed(**options):
    """The last info of a trip whose policy holds its speed (action 5) throughout."""
    env = ecodrive.IntersectionEnv(camera=False, traffic_seed=1, **options)
    env.reset()
    while True:
        _, _, term, trunc, info = env.step(5)
        if term or trunc:
            return info


def test_the_arrival_stop_rule_lets_a_glide_through_on_green():
    # Holding 40 km/h from cycle second 18 on an empty road: the paper's stop-in-red brakes
    # the ego near the line in red; the arrival rule lets it through, just after green.
    def drive(stop_rule):
        return _hold_speed(scenario="C18S40", demand=0, stop_rule=stop_rule)

    paper, arrival = drive(None), drive("arrival")
    assert drive("paper") == paper
    for info in (paper, arrival):
        assert (info["collisions"], info["red_light_entries"]) == (0, 0)
    assert arrival["travel_time_s"] < paper["travel_time_s"] - 3


def test_the_earliest_crossing_counts_down_to_the_next_green_and_is_0_past_the_line():
    # At the limit from the green's start the line is 36.7 s away: a flat-out arrival falls
    # in red, so the earliest crossing is the next green's onset, 64 s after entry, while
    # stop-in-red brakes and holds the ego (until the last second, when even flat out from
    # its stand 2 m before the line it arrives after the onset); past the line it is 0.
    env = ecodrive.IntersectionEnv(camera=False, scenario="C0S50", traffic_seed=1, demand=0)
    _, info = env.reset()
    assert info["crossing_eta_s"] == pytest.approx(64.0 - 0.02)
    while True:
        _, _, term, trunc, info = env.step(5)
        if info["travel_time_s"] < 62.0:
            assert info["travel_time_s"] + info["crossing_eta_s"] == pytest.approx(64.0)
        if term or trunc:
            break
    assert term and info["crossing_eta_s"] == 0.0


def test_queue_start_can_be_switched_off_as_training_can():
    # Holding its speed from cycle second 30 in 900 veh/h, the ego stops behind the red's
    # queue far from the line: queue start takes it along when the queue leaves; without it
    # a policy that keeps a = 0 stands there until the time limit.
    def drive(queue_start):
        return _hold_speed(scenario="C30S50", demand=900, queue_start=queue_start)

    on = drive(None)
    assert drive(True) == on and on["completed"]
    off = drive(False)
    assert not off["completed"] and off["stopped_s"] > 200
    with pytest.raises(TypeError, match="queue_start"):
        ecodrive.IntersectionEnv(camera=False, queue_start="yes")


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"stop_rule": "late"}, "stop_rule"),
        ({"scenario": "C70S20"}, "cycle second"),
        ({"scenario": "fast"}, "invalid scenario"),
        ({"demand": [100, 100]}, "traffic.demand"),
        ({"demand": -5}, "traffic.demand"),
        ({"reward_weights": {"speed": 1}}, "speed"),
        ({"reward_weights": {"energy": float("nan")}}, "energy"),
        ({"entry_speed_kph": (10, 90)}, "entry_speed_kph"),
        ({"traffic_seed": -1}, "traffic_seed"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_options_are_value_errors_that_name_the_problem(kwargs, message):
    with pytest.raises(ValueError, match=message):
        env = ecodrive.IntersectionEnv(camera=False, **kwargs)
        env.reset(seed=0)


def test_bad_calls_are_exceptions_not_crashes():
    with pytest.raises(TypeError, match=r"unknown option\(s\) \['cameras'\]"):
        ecodrive.IntersectionEnv(cameras=False)
    env = ecodrive.IntersectionEnv(camera=False, scenario="C0S50", traffic_seed=1)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(0)
    env.reset()
    for bad in [13, -1, 2.5, "left", None]:
        with pytest.raises(ValueError, match="actions 0..13"):
            env.step(bad)
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"demand": 100})
    with pytest.raises(ValueError, match="unknown baseline"):
        env.step_baseline("mpc")
    while True:
        *_, term, trunc, _ = env.step(0)
        if term or trunc:
            break
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step(0)
    # A numpy integer is an action too.
    env.reset()
    env.step(np.int64(3))
