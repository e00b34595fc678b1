"""Same seed, same episodes: single env, native VectorEnv, SyncVectorEnv, SB3 VecEnv and DummyVecEnv agree."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from stable_baselines3.common.vec_env import DummyVecEnv

import tmgym  # noqa: F401
from tmgym.envs import TMReleaseEnv, TMReleaseSB3VecEnv, TMReleaseVectorEnv

VARIANT = {"restitution": [0.05, 0.5], "sites": {"kind": "uniform", "n_sites": 200}}


def _episode(env, seed, action):
    obs, reset_info = env.reset(seed=seed)
    out = env.step(action)
    return obs, reset_info, out


def test_same_seed_same_episode_different_seed_different_noise(assert_same):
    env = gym.make("tmgym/TMRelease-v0", **VARIANT)
    action = np.array([0.1, -0.2, 0.3, 0.0, 0.05])
    a = _episode(env, 7, action)
    b = _episode(env, 7, action)
    assert_same(a, b)
    c = _episode(env, 8, action)
    assert not np.array_equal(a[2][4]["position_noise_enu_m"], c[2][4]["position_noise_enu_m"])
    assert not np.array_equal(a[2][4]["velocity_noise_enu_mps"], c[2][4]["velocity_noise_enu_mps"])
    # continuing without a seed follows the seeded stream: the same second episode both times
    env.reset(seed=3)
    env.step(action)
    second_a = _episode(env, None, action)
    env.reset(seed=3)
    env.step(action)
    second_b = _episode(env, None, action)
    assert_same(second_a, second_b)


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_native_vector_env_matches_sync_vector_env_exactly(mode, assert_same):
    n = 5
    native = gym.make_vec("tmgym/TMRelease-v0", num_envs=n, autoreset_mode=mode, **VARIANT)
    assert isinstance(native.unwrapped, TMReleaseVectorEnv)
    sync = SyncVectorEnv([lambda: TMReleaseEnv(**VARIANT) for _ in range(n)], autoreset_mode=mode)
    rng = np.random.default_rng(0)
    ra = native.reset(seed=42)
    rb = sync.reset(seed=42)
    assert_same(ra, rb)
    for _ in range(4):
        actions = rng.uniform(-1.1, 1.1, (n, 5))
        sa = native.step(actions)
        sb = sync.step(actions)
        assert_same(sa, sb)
    # and each sub-env i is the single env seeded 42 + i
    single = TMReleaseEnv(**VARIANT)
    for i in range(n):
        obs, _ = single.reset(seed=42 + i)
        np.testing.assert_array_equal(obs, ra[0][i])


def test_vector_env_seed_list_and_unseeded_spawn():
    venv = TMReleaseVectorEnv(num_envs=3, **VARIANT)
    obs, _ = venv.reset(seed=[5, 9, 5])
    assert venv.np_random_seed == (5, 9, 5)
    np.testing.assert_array_equal(obs[0], obs[2])
    assert not np.array_equal(obs[0], obs[1])
    fresh = TMReleaseVectorEnv(num_envs=4, autoreset_mode=AutoresetMode.SAME_STEP, **VARIANT)
    o1, _ = fresh.reset()
    assert fresh.np_random_seed == (-1,) * 4  # spawned generators have no integer seed (gym.Env's -1)
    _, _, _, _, info = fresh.step(np.zeros((4, 5)))
    noise = info["final_info"]["position_noise_enu_m"]
    assert len({tuple(row) for row in noise}) == 4  # independent streams per sub-env


def test_sb3_vec_env_matches_dummy_vec_env_exactly(assert_same):
    n = 4
    ours = TMReleaseSB3VecEnv(num_envs=n, **VARIANT)
    dummy = DummyVecEnv([lambda: TMReleaseEnv(**VARIANT) for _ in range(n)])
    ours.seed(11)
    dummy.seed(11)
    assert_same(ours.reset(), dummy.reset())
    assert_same(ours.reset_infos, dummy.reset_infos)
    rng = np.random.default_rng(1)
    for _ in range(3):
        actions = rng.uniform(-1, 1, (n, 5)).astype(np.float32)
        a = ours.step(actions)
        b = dummy.step(actions)
        assert_same(a, b)
        assert_same(ours.reset_infos, dummy.reset_infos)


def test_episode_draws_are_the_seeded_generators_stream():
    """Each episode takes random(2) (site, restitution), then standard_normal(6) (the noise) from its generator."""
    from gymnasium.utils import seeding

    venv = TMReleaseVectorEnv(num_envs=3, autoreset_mode=AutoresetMode.SAME_STEP, **VARIANT)
    _, reset_info = venv.reset(seed=9)
    assert venv.np_random_seed == (9, 10, 11)
    _, _, _, _, info = venv.step(np.zeros((3, 5)))
    pool = venv.core.pool
    for i in range(3):
        g = seeding.np_random(9 + i)[0]
        u = g.random(2)
        assert reset_info["restitution"][i] == 0.05 + (0.5 - 0.05) * u[1]
        assert reset_info["site_index"][i] == pool.active[np.searchsorted(pool.cdf, u[0], side="right")]
        z = g.standard_normal(6)  # 100 m up, 10 m noise: never inside the body, so never drawn again
        np.testing.assert_array_equal(info["final_info"]["position_noise_enu_m"][i], z[:3] * 10.0)
        np.testing.assert_array_equal(info["final_info"]["velocity_noise_enu_mps"][i], z[3:] * 0.01)
        u_next = g.random(2)  # the autoreset's next episode continues the same stream
        assert info["restitution"][i] == 0.05 + (0.5 - 0.05) * u_next[1]
