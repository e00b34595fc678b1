"""stable-baselines3's VecEnv test cases, adapted to the batched TMReleaseSB3VecEnv.

Each test names the SB3 2.x case it adapts (DLR-RM/stable-baselines3, tests/file::test). The oracle is SB3's own
DummyVecEnv over single TMReleaseEnv instances, seeded alike: the adapter must give the same bits, under SB3's
VecEnv wrappers too.
"""

import csv
import json
import multiprocessing
import warnings

import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor, get_monitor_files, load_results
from stable_baselines3.common.vec_env import (DummyVecEnv, SubprocVecEnv, VecCheckNan, VecFrameStack, VecMonitor,
                                              VecNormalize, sync_envs_normalization)

import tmgym  # noqa: F401
from tmgym.envs import ENV_ID, TMReleaseEnv, TMReleaseSB3VecEnv
from tmgym.envs.observation import decode

from env_helpers import _assert_same

N = 3
VARIANT = {"restitution": [0.05, 0.5], "sites": {"kind": "uniform", "n_sites": 64}}
WRAPPERS = {"none": lambda v: v, "VecNormalize": VecNormalize, "VecFrameStack": lambda v: VecFrameStack(v, n_stack=2)}


def _pair(wrap=lambda v: v, n=N, **kwargs):
    """The adapter and its oracle (DummyVecEnv of single envs), wrapped alike."""
    kw = {**VARIANT, **kwargs}
    return (wrap(TMReleaseSB3VecEnv(num_envs=n, **kw)),
            wrap(DummyVecEnv([lambda: TMReleaseEnv(**kw) for _ in range(n)])))


def _actions(rng, n=N):
    return rng.uniform(-1, 1, (n, 5)).astype(np.float32)


@pytest.mark.parametrize("wrapper", list(WRAPPERS))
def test_vecenv_custom_calls(wrapper):
    """SB3 tests/test_vec_envs.py::test_vecenv_custom_calls: env_method, set_attr and get_attr, per index, on a
    subset and through VecEnv wrappers; attributes the batch rows share can only be set for all of them."""
    ours, dummy = _pair(WRAPPERS[wrapper])
    for env in (ours, dummy):
        env.seed(0)
        env.reset()
    assert ours.get_attr("np_random_seed") == dummy.get_attr("np_random_seed") == [0, 1, 2]
    assert ours.get_attr("action_names") == dummy.get_attr("action_names")
    assert ours.get_attr("observation_space") == dummy.get_attr("observation_space")
    obs = ours.unwrapped.venv._obs  # the raw observations (VecNormalize and VecFrameStack change what step gives)
    decoded = ours.env_method("decode", obs[1])
    assert len(decoded) == N and all(d["restitution"] == decode(obs[1])["restitution"] for d in decoded)
    assert [len(x) for x in ours.env_method("decode", obs, indices=[0, 2])] == [len(decode(obs))] * 2
    for i in range(N):
        assert ours.set_attr("current_step", i, indices=i) is None
    assert ours.get_attr("current_step") == [0, 1, 2]
    ours.set_attr("current_step", 42, indices=None)
    assert ours.get_attr("current_step") == [42] * N
    ours.set_attr("current_step", 12, indices=[0, -1])
    assert ours.get_attr("current_step") == [12, 42, 12] and ours.get_attr("current_step", indices=[-1]) == [12]
    assert ours.has_attr("current_step") and not ours.has_attr("no_such_attribute")
    with pytest.raises(ValueError, match="share 'render_mode'"):
        ours.set_attr("render_mode", "rgb_array", indices=[0])
    with pytest.raises(ValueError, match="'config' is shared"):
        ours.set_attr("config", None)
    ours.set_attr("render_mode", "rgb_array")
    assert ours.get_attr("render_mode") == ["rgb_array"] * N and ours.unwrapped.render_mode == "rgb_array"
    assert len(ours.unwrapped.envs) == N and ours.unwrapped.envs[2].np_random is ours.unwrapped.venv.np_random[2]


@pytest.mark.parametrize("wrapper", list(WRAPPERS))
def test_vecenv_terminal_obs(wrapper):
    """SB3 tests/test_vec_envs.py::test_vecenv_terminal_obs: every step ends every episode, with the finished
    observation in ``terminal_observation`` and the next one returned, exactly as DummyVecEnv does it."""
    ours, dummy = _pair(WRAPPERS[wrapper])
    for env in (ours, dummy):
        env.seed(3)
    prev = ours.reset()
    _assert_same(prev, dummy.reset())
    rng = np.random.default_rng(0)
    for _ in range(3):
        actions = _actions(rng)
        out = ours.step(actions)
        _assert_same(out, dummy.step(actions))
        obs, _, dones, infos = out
        assert dones.all() and len(infos) == N
        assert all("terminal_observation" in d and d["TimeLimit.truncated"] is False for d in infos)
        if wrapper == "none":
            np.testing.assert_array_equal(np.stack([d["terminal_observation"] for d in infos]), prev)
        prev = obs


def test_vec_seeding():
    """SB3 tests/test_vec_envs.py::test_vec_seeding and ::test_backward_compat_seed: an unseeded ``seed()`` gives
    each sub-env its own stream; the same seed gives the same observations."""
    venv = TMReleaseSB3VecEnv(num_envs=N, **VARIANT)
    venv.seed()
    obs = venv.reset()
    _, rewards, _, _ = venv.step(_actions(np.random.default_rng(1)))
    assert not np.allclose(obs[0], obs[1]) and not np.allclose(obs[1], obs[2])
    assert len(set(rewards.tolist())) == N
    venv.seed(3)
    first = venv.reset()
    venv.seed(3)
    np.testing.assert_array_equal(venv.reset(), first)


def test_vec_env_is_wrapped():
    """SB3 tests/test_vec_envs.py::test_vec_env_is_wrapped: no sub-env is wrapped (in Monitor or anything else)."""
    ours = TMReleaseSB3VecEnv(num_envs=N, **VARIANT)
    assert ours.env_is_wrapped(Monitor) == [False] * N
    assert VecFrameStack(ours, n_stack=2).env_is_wrapped(Monitor) == [False] * N
    assert ours.env_is_wrapped(Monitor, indices=[1]) == [False]


def test_render_tiles_every_sub_env(monkeypatch):
    """SB3 tests/test_vec_envs.py::test_vecenv_custom_calls (render with and without a mode) and ::test_render, with
    each picture replaced by a small one made of what it shows (no frame drawn): before a step the adapter shows
    what DummyVecEnv shows; after one it shows the finished releases (DummyVecEnv's envs have already reset)."""
    import tmgym.envs.render as render

    def picture(core, ep, last):
        value = ep.restitution[0] if last is None else -last[1].reward[0]
        return np.full((2, 3, 3), value * 10.0).astype(np.uint8)

    monkeypatch.setattr(render, "render_episode", picture)
    ours, dummy = _pair(render_mode="rgb_array")
    for env in (ours, dummy):
        env.seed(2)
        env.reset()
    np.testing.assert_array_equal(ours.render(), dummy.render(mode="rgb_array"))
    np.testing.assert_array_equal(ours.render(), ours.render(mode="rgb_array"))
    with pytest.warns(UserWarning):
        assert ours.render(mode="something_else") is None
    _, rewards, _, _ = ours.step(np.zeros((N, 5), dtype=np.float32))
    frames = ours.get_images()
    assert [int(f[0, 0, 0]) for f in frames] == [int((-r * 10.0).astype(np.uint8)) for r in rewards.astype(np.float64)]


def test_subproc_workers_make_the_prefixed_id():
    """SB3 tests/test_vec_envs.py::test_subproc_start_method with the issue's finding: SubprocVecEnv workers started by
    forkserver (SB3's default where it exists) do not import tmgym, so ``make_vec_env`` needs the ``tmgym:`` prefix
    there; with it the worker gives what a DummyVecEnv gives. (One worker: each imports torch with SB3.)"""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        pytest.skip("no forkserver start method on this platform")
    remote = make_vec_env("tmgym:" + ENV_ID, n_envs=1, seed=4, vec_env_cls=SubprocVecEnv, env_kwargs=VARIANT)
    local = make_vec_env("tmgym:" + ENV_ID, n_envs=1, seed=4, vec_env_cls=DummyVecEnv, env_kwargs=VARIANT)
    try:
        _assert_same(remote.reset(), local.reset())
        actions = np.full((1, 5), 0.2, dtype=np.float32)
        a, b = remote.step(actions), local.step(actions)
        _assert_same(a[0], b[0])
        _assert_same(a[2], b[2])
        # SubprocVecEnv stacks the workers' float rewards as float64, DummyVecEnv keeps float32
        np.testing.assert_array_equal(a[1].astype(np.float32), b[1])
        for da, db in zip(a[3], b[3]):
            da["episode"].pop("t")
            db["episode"].pop("t")
            _assert_same(da, db)
    finally:
        remote.close()


def test_vec_normalize_bounds_save_load_and_original_values(tmp_path):
    """SB3 tests/test_vec_normalize.py::test_vec_env, ::test_get_original and ::test_sync_vec_normalize: clipped
    normalized values, the same statistics as over DummyVecEnv, a saved and loaded copy equal to the original, and
    synchronised evaluation statistics."""
    clip_obs, clip_reward = 0.5, 5.0
    ours, dummy = _pair(lambda v: VecNormalize(v, clip_obs=clip_obs, clip_reward=clip_reward))
    for env in (ours, dummy):
        env.seed(0)
    _assert_same(ours.reset(), dummy.reset())
    rng = np.random.default_rng(5)
    for _ in range(4):
        actions = _actions(rng)
        obs, rew, _, _ = out = ours.step(actions)
        _assert_same(out, dummy.step(actions))
        assert np.max(np.abs(obs)) <= clip_obs and np.max(np.abs(rew)) <= clip_reward
        np.testing.assert_allclose(ours.normalize_obs(ours.get_original_obs()), obs, rtol=1e-6)
        np.testing.assert_allclose(ours.unnormalize_reward(rew), ours.get_original_reward(), rtol=1e-5)
    for name in ("mean", "var", "count"):
        np.testing.assert_array_equal(getattr(ours.obs_rms, name), getattr(dummy.obs_rms, name))
        np.testing.assert_array_equal(getattr(ours.ret_rms, name), getattr(dummy.ret_rms, name))
    path = tmp_path / "vec_normalize.pkl"
    ours.save(path)
    loaded = VecNormalize.load(path, venv=TMReleaseSB3VecEnv(num_envs=N, **VARIANT))
    for name in ("mean", "var", "count"):
        np.testing.assert_array_equal(getattr(loaded.obs_rms, name), getattr(ours.obs_rms, name))
    assert (loaded.clip_obs, loaded.clip_reward, loaded.gamma) == (clip_obs, clip_reward, ours.gamma)
    evaluation = VecNormalize(TMReleaseSB3VecEnv(num_envs=N, **VARIANT), training=False, clip_obs=clip_obs)
    raw = ours.get_original_obs()
    assert not np.allclose(evaluation.normalize_obs(raw), ours.normalize_obs(raw))
    sync_envs_normalization(ours, evaluation)
    np.testing.assert_array_equal(evaluation.normalize_obs(raw), ours.normalize_obs(raw))


def test_vec_monitor_records_one_step_episodes(tmp_path):
    """SB3 tests/test_vec_monitor.py::test_vec_monitor, ::test_vec_monitor_info_keywords,
    ::test_vec_monitor_load_results and ::test_vec_monitor_ppo (evaluate_policy without a warning)."""
    path = str(tmp_path / "tm.monitor.csv")
    venv = VecMonitor(TMReleaseSB3VecEnv(num_envs=N, **VARIANT), path, info_keywords=("status", "settling_time_s"))
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(6)
    episodes = []
    for _ in range(3):
        _, rewards, dones, infos = venv.step(_actions(rng))
        assert dones.all()
        for r, info in zip(rewards, infos):
            ep = info["episode"]
            assert ep["r"] == pytest.approx(r, rel=1e-6) and ep["l"] == 1 and ep["status"] == info["status"]
            episodes.append((ep["r"], info["status"]))
    venv.close()
    with open(path) as fh:
        assert set(json.loads(fh.readline()[1:])) == {"t_start", "env_id"}
        rows = list(csv.DictReader(fh))
    assert set(rows[0]) == {"r", "l", "t", "status", "settling_time_s"} and len(rows) == len(episodes) == 3 * N
    assert [r["status"] for r in rows] == [s for _, s in episodes]
    np.testing.assert_allclose([float(r["r"]) for r in rows], [e for e, _ in episodes], rtol=1e-6)
    assert get_monitor_files(str(tmp_path)) == [path] and len(load_results(str(tmp_path)).index) == 3 * N

    monitored = VecMonitor(TMReleaseSB3VecEnv(num_envs=N, **VARIANT))

    class Policy:  # evaluate_policy's model protocol: predict(obs, state, episode_start, deterministic)
        @staticmethod
        def predict(obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(obs), 5), dtype=np.float32), None

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rewards, lengths = evaluate_policy(Policy(), monitored, n_eval_episodes=2 * N, return_episode_rewards=True)
    assert lengths == [1] * (2 * N) and all(np.isfinite(rewards))


def test_vec_check_nan():
    """SB3 tests/test_vec_check_nan.py::test_check_nan: finite actions pass; a NaN action is stopped by VecCheckNan
    before it reaches the env, which would also refuse it."""
    venv = VecCheckNan(TMReleaseSB3VecEnv(num_envs=N, **VARIANT), raise_exception=True)
    venv.reset()
    venv.step(np.zeros((N, 5), dtype=np.float32))
    bad = np.zeros((N, 5), dtype=np.float32)
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="nan"):
        venv.step(bad)
    raw = TMReleaseSB3VecEnv(num_envs=N, **VARIANT)
    raw.reset()
    with pytest.raises(ValueError, match="finite"):
        raw.step(bad)
