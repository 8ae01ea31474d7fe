"""VectorEnv: the same arrays as Gymnasium's SyncVectorEnv over IntersectionEnvs, autoreset
as Gymnasium 1.x declares it, batched outputs."""

import gymnasium as gym
import numpy as np
import pytest

import ecodrive


def test_it_equals_sync_vector_env_over_intersection_envs_bit_for_bit():
    # Three environments, full throttle from the fastest entry (short episodes, about 40 s),
    # long enough for several next-step autoresets.
    n, steps, kw = 3, 2000, {"camera": False, "scenario": "C0S50"}
    ours = ecodrive.VectorEnv(n, **kw)
    sync = gym.vector.SyncVectorEnv([lambda: ecodrive.IntersectionEnv(**kw) for _ in range(n)])
    o1, _ = ours.reset(seed=10)
    o2, _ = sync.reset(seed=10)
    assert o1["vector"].tobytes() == o2["vector"].tobytes()
    rng = np.random.default_rng(1)
    done, resetting = 0, np.zeros(n, np.bool_)
    for _ in range(steps):
        a = rng.integers(0, 4, n)  # accelerating actions
        r1 = ours.step(a)
        r2 = sync.step(a)
        assert r1[0]["vector"].tobytes() == r2[0]["vector"].tobytes()
        for x, y in zip(r1[1:4], r2[1:4]):
            assert x.tobytes() == y.astype(x.dtype).tobytes()
        # The decisions' info (an autoreset step's info is the reset's).
        for key in ["energy_kj", "travel_time_s", "reward_gp", "action"]:
            assert np.array_equal(r1[4][key][~resetting], r2[4][key][~resetting])
        resetting = r1[2] | r1[3]
        done += int(resetting.sum())
    assert done >= n


def test_the_next_step_after_an_episode_ends_resets_that_environment():
    env = ecodrive.VectorEnv(2, camera=False, scenario="C0S50", traffic_seed=3)
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    first, _ = env.reset(seed=0)
    ended = None
    for t in range(2000):
        obs, rew, term, trunc, info = env.step(np.array([0, 5]))
        if ended is not None:
            break
        if term[0] or trunc[0]:
            ended = t
    assert ended is not None
    # The step after the end: environment 0 starts over (the same traffic seed, so the
    # same first observation), with reward 0 and not done; environment 1 drove on.
    assert rew[0] == 0.0 and not term[0] and not trunc[0]
    assert obs["vector"][0].tobytes() == first["vector"][0].tobytes()
    assert info["traffic_seed"][0] == 3 and info["physics_steps"][0] == 0


def test_batched_outputs_with_the_camera():
    env = ecodrive.VectorEnv(4, render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    assert obs["camera"].shape == (4, 12, 80, 80) and obs["vector"].shape == (4, 4, 13)
    assert env.observation_space.contains(obs)
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    assert rew.shape == (4,) and rew.dtype == np.float64 and term.dtype == np.bool_
    assert info["energy_kj"].shape == (4,) and info["_energy_kj"].all()
    assert info["stops"].dtype == np.int64 and info["completed"].dtype == np.bool_
    assert len(set(info["traffic_seed"].tolist())) == 4
    frames = env.render()
    assert len(frames) == 4 and frames[0].shape == (160, 320, 3)


def test_reset_mask_resets_only_the_chosen_environments():
    env = ecodrive.VectorEnv(3, camera=False)
    env.reset(seed=0)
    for _ in range(10):
        obs, *_ = env.step(np.zeros(3, np.int64))
    before = obs["vector"].copy()
    again, _ = env.reset(options={"reset_mask": np.array([False, True, False])})
    assert again["vector"][0].tobytes() == before[0].tobytes()
    assert again["vector"][1].tobytes() != before[1].tobytes()


def test_bad_calls_are_exceptions():
    with pytest.raises(ValueError, match="num_envs"):
        ecodrive.VectorEnv(0)
    env = ecodrive.VectorEnv(2, camera=False)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.zeros(2, np.int64))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step(np.zeros(3, np.int64))
    with pytest.raises(ValueError, match=r"action 13 \(env 1\)"):
        env.step(np.array([0, 13]))
    with pytest.raises(ValueError, match="2 seeds for"):
        ecodrive.VectorEnv(3, camera=False).reset(seed=[1, 2])
