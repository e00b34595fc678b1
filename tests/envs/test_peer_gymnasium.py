"""Gymnasium's own vector-env and vector-wrapper test cases, adapted to the native TMReleaseVectorEnv.

Each test names the Gymnasium 1.x case it adapts (Farama-Foundation/Gymnasium, file::test). The oracle is
Gymnasium's SyncVectorEnv over single TMReleaseEnv instances: the native batch must give the same bits in every
autoreset mode, partial resets and vector wrappers included (compared by ``_assert_same``: exact, types and dtypes
too, NaN equal to NaN, where Gymnasium's ``data_equivalence`` would call two NaN infos different).
"""

import functools
import multiprocessing
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv
from gymnasium.wrappers import vector as vector_wrappers

import tmgym  # noqa: F401
from tmgym.envs import ENV_ID, TMReleaseEnv, TMReleaseVectorEnv
from tmgym.envs.vector import TMReleaseSubEnv

from env_helpers import _assert_same

N = 3
VARIANT = {"restitution": [0.05, 0.5], "sites": {"kind": "uniform", "n_sites": 64}}
MODES = list(AutoresetMode)


def _pair(mode, n=N, **kwargs):
    """The native batch and its oracle, a SyncVectorEnv of single envs, in the same autoreset mode."""
    kw = {**VARIANT, **kwargs}
    native = gym.make_vec(ENV_ID, num_envs=n, autoreset_mode=mode, **kw)
    sync = SyncVectorEnv([lambda: TMReleaseEnv(**kw) for _ in range(n)], autoreset_mode=mode)
    return native, sync


def _both(native, sync, method, *args, **kwargs):
    """Call ``method`` on both envs (each with its own copy of dict arguments, which SyncVectorEnv pops from)."""
    def fresh(v):
        return dict(v) if isinstance(v, dict) else v
    a = getattr(native, method)(*args, **{k: fresh(v) for k, v in kwargs.items()})
    b = getattr(sync, method)(*args, **{k: fresh(v) for k, v in kwargs.items()})
    _assert_same(a, b, method)
    return a


@pytest.mark.parametrize("mode", MODES)
def test_every_autoreset_mode_matches_sync_vector_env_with_partial_resets(mode):
    """Gymnasium tests/vector/test_vector_env.py::test_vector_env_equal and ::test_partial_reset, and
    tests/vector/test_autoreset_mode.py::test_autoreset_next_step / ::test_autoreset_within_step /
    ::test_autoreset_disabled: the same observations, rewards, flags and infos step by step, with seeded,
    optioned and masked resets in between."""
    native, sync = _pair(mode)
    assert native.metadata["autoreset_mode"] is sync.metadata["autoreset_mode"] is mode
    rng = np.random.default_rng(0)
    _both(native, sync, "reset", seed=42)
    assert native.np_random_seed == sync.np_random_seed == (42, 43, 44)
    masks = [np.array([True, False, True]), np.array([False, True, False])]
    for step in range(6):
        actions = rng.uniform(-1.1, 1.1, (N, 5))
        _, rew, term, trunc, info = _both(native, sync, "step", actions)
        if mode is AutoresetMode.DISABLED:
            assert term.all() and not trunc.any()
            with pytest.raises(RuntimeError, match="reset_mask"):
                native.step(actions)
            for m in masks:  # two partial resets make every sub-env ready again
                _both(native, sync, "reset", options={"reset_mask": m.copy()})
        elif step == 2:  # a partial reset mid-run: seeds and options for the masked sub-envs only
            _both(native, sync, "reset", seed=[7, None, 9], options={"reset_mask": masks[0].copy(), "restitution": 0.3})
            assert native.np_random_seed == sync.np_random_seed
    if mode is AutoresetMode.NEXT_STEP:  # a step right after a partial reset simulates some and resets the others
        _both(native, sync, "reset", seed=1)
        _both(native, sync, "step", np.zeros((N, 5)))
        _both(native, sync, "reset", options={"reset_mask": masks[0].copy()})
        _, rew, term, _, info = _both(native, sync, "step", np.zeros((N, 5)))
        np.testing.assert_array_equal(term, [True, False, True])  # 0 and 2 simulated, 1 starts anew
        assert rew[1] == 0.0 and np.all(np.isfinite(rew)) and rew[0] != 0.0
        np.testing.assert_array_equal(info["_status"], [True, False, True])
        np.testing.assert_array_equal(info["_site_index"], [True, True, True])
        np.testing.assert_array_equal(native.last_outcome_rows, [0, 2])


def test_partial_reset_keeps_the_other_sub_envs():
    """Gymnasium tests/vector/test_vector_env.py::test_partial_reset: masked sub-envs restart from their seeds,
    the others keep their observations."""
    venv = TMReleaseVectorEnv(num_envs=N, autoreset_mode=AutoresetMode.DISABLED, **VARIANT)
    initial, _ = venv.reset(seed=[0, 1, 2])
    venv.step(np.zeros((N, 5)))
    venv.reset(seed=[20, 21, 22])
    after = venv.step(np.zeros((N, 5)))[0]
    masked, info = venv.reset(seed=[0, 1, 0], options={"reset_mask": np.array([True, True, False])})
    np.testing.assert_array_equal(masked[:2], initial[:2])
    np.testing.assert_array_equal(masked[2], after[2])
    np.testing.assert_array_equal(info["_site_index"], [True, True, False])
    assert info["site_index"][2] == 0  # SyncVectorEnv's fill value for a sub-env without the key


def test_partial_reset_failures_are_value_errors():
    """Gymnasium tests/vector/test_vector_env.py::test_partial_reset_failure (there AssertionError or TypeError;
    here ValueError naming reset_mask)."""
    venv = TMReleaseVectorEnv(num_envs=N, **VARIANT)
    with pytest.raises(ValueError, match="reset_mask needs every sub-env reset once"):
        venv.reset(options={"reset_mask": np.array([True, True, False])})
    venv.reset(options={"reset_mask": np.array([True, True, True])})
    for bad in (np.array([True]), np.array([True] * 4), np.array([[True] * 3]), np.array([1, 1, 0]),
                np.array([1.0, 1.0, 0.0]), [True, True, False], np.zeros(3, dtype=bool)):
        with pytest.raises(ValueError, match="reset_mask"):
            venv.reset(options={"reset_mask": bad})


@pytest.mark.parametrize("mode", MODES)
def test_autoreset_mode_by_enum_or_value(mode):
    """Gymnasium tests/vector/test_autoreset_mode.py::test_autoreset_metadata and ::test_make_vec_autoreset."""
    for given in (mode, mode.value):
        venv = gym.make_vec(ENV_ID, num_envs=2, autoreset_mode=given, **VARIANT)
        assert venv.metadata["autoreset_mode"] is mode
        venv.close()


def test_seeds_are_kept_by_an_unseeded_reset():
    """Gymnasium tests/vector/test_vector_env.py::test_random_seeding_basics."""
    native, sync = _pair(AutoresetMode.NEXT_STEP)
    _both(native, sync, "reset", seed=42)
    _both(native, sync, "reset", seed=None)
    assert native.np_random_seed == sync.np_random_seed == (42, 43, 44)
    assert all(a.bit_generator.state == b.bit_generator.state for a, b in zip(native.np_random, sync.np_random))


def test_call_get_attr_and_set_attr_act_on_sub_env_views():
    """Gymnasium tests/vector/test_sync_vector_env.py::test_call_sync_vector_env and ::test_set_attr_sync_vector_env,
    and tests/vector/test_vector_make.py::test_vector_make_wrappers (``envs[i]`` is a gym.Env with a spec)."""
    native, sync = _pair(AutoresetMode.NEXT_STEP)
    _both(native, sync, "reset", seed=1)
    assert native.call("action_names") == sync.call("action_names")
    assert native.get_attr("observation_space") == sync.get_attr("observation_space")
    assert native.get_attr("render_mode") == sync.get_attr("render_mode") == (None,) * N
    assert native.get_attr("np_random_seed") == sync.get_attr("np_random_seed") == (1, 2, 3)
    native.set_attr("max_count", [2, 3, 3])  # a client's own attribute is kept per sub-env
    assert native.get_attr("max_count") == (2, 3, 3)
    gens = [np.random.default_rng(s) for s in range(N)]
    native.set_attr("np_random", gens)
    assert native.np_random == tuple(gens) and native.np_random_seed == (-1,) * N  # as gym.Env's setter
    native.set_attr("render_mode", "rgb_array")
    assert native.render_mode == "rgb_array"
    with pytest.raises(ValueError, match="same value"):
        native.set_attr("render_mode", [None, "rgb_array", None])
    with pytest.raises(ValueError, match="render_mode must be one of"):
        native.set_attr("render_mode", "ascii")
    with pytest.raises(ValueError, match="'config' is shared"):
        native.set_attr("config", native.config)
    with pytest.raises(ValueError, match="one value per sub-env"):
        native.set_attr("max_count", [1, 2])
    sub = native.envs[1]
    assert isinstance(sub, gym.Env) and isinstance(sub, TMReleaseSubEnv) and len(native.envs) == N
    assert sub.spec.id == ENV_ID and sub.spec.kwargs == VARIANT and native.spec.kwargs["num_envs"] == N
    assert sub.observation_space == native.single_observation_space and sub.unwrapped is sub
    with pytest.raises(ValueError, match="shared by all 3 sub-envs"):
        sub.render_mode = "rgb_array"
    for call in (sub.reset, lambda: sub.step(np.zeros(5))):
        with pytest.raises(RuntimeError, match="row of a batched"):
            call()
    # gym.Env's wrapper-attribute protocol on the vector env itself
    assert native.has_wrapper_attr("core") and native.get_wrapper_attr("num_envs") == N
    assert native.set_wrapper_attr("user_note", 1) and native.user_note == 1
    assert not native.set_wrapper_attr("other_note", 1, force=False) and not hasattr(native, "other_note")


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED])
def test_each_sub_env_renders_its_own_episode(mode, monkeypatch):
    """Gymnasium tests/vector/test_sync_vector_env.py::test_call_sync_vector_env (``call("render")``): sub-env i
    shows what single env i shows, also after a partial reset. The picture itself is replaced by what it is drawn
    from (site, restitution, last reward), so that no frame is drawn."""
    import tmgym.envs.render as render

    def summary(core, ep, last):
        return (int(ep.sites.index[0]), float(ep.restitution[0]), None if last is None else float(last[1].reward[0]))

    monkeypatch.setattr(render, "render_episode", summary)
    native, sync = _pair(mode, render_mode="rgb_array")
    _both(native, sync, "reset", seed=3)
    assert native.call("render") == native.render() == sync.call("render")
    for step in range(3):
        _both(native, sync, "step", np.full((N, 5), 0.2))
        assert native.call("render") == sync.call("render")
        assert step > 0 or all(s[2] is not None for s in native.render())  # every sub-env shows its release
        _both(native, sync, "reset", options={"reset_mask": np.array([True, False, True])})
        assert native.call("render") == sync.call("render")
        if mode is AutoresetMode.DISABLED:
            _both(native, sync, "reset", options={"reset_mask": np.array([False, True, False])})


WRAPPER_CASES = [
    ("ClipAction", {}),
    ("RescaleAction", {"min_action": np.float32(0.0), "max_action": np.float32(2.0)}),
    ("ClipReward", {"min_reward": -2.0, "max_reward": 0.0}),  # holds 0, the reward of a NEXT_STEP reset step, which
    # SyncVectorEnv sets without the single-env wrapper while the vector wrapper clips it (any env, Gymnasium's design)
    ("DtypeObservation", {"dtype": np.float64}),
    ("FlattenObservation", {}),
    ("RescaleObservation", {"min_obs": np.float32(-1.0), "max_obs": np.float32(1.0)}),
]


@pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")  # Box(float32 -> float64) itself
@pytest.mark.parametrize("wrapper_name, kwargs", WRAPPER_CASES, ids=[c[0] for c in WRAPPER_CASES])
def test_vector_wrappers_on_the_default_env_match_wrapped_single_envs(wrapper_name, kwargs):
    """Gymnasium tests/wrappers/vector/test_vector_wrappers.py::test_vector_wrapper_equivalence: the vector wrapper
    over the native batch equals make_vec(sync) over the single-env wrapper, on the default (NEXT_STEP) env."""
    wrapped_native = getattr(vector_wrappers, wrapper_name)(gym.make_vec(ENV_ID, num_envs=N, **VARIANT), **kwargs)
    single_wrapper = getattr(gym.wrappers, wrapper_name)
    wrapped_singles = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="sync",
                                   wrappers=(lambda env: single_wrapper(env, **kwargs),), **VARIANT)
    for attr in ("action_space", "observation_space", "single_action_space", "single_observation_space"):
        assert getattr(wrapped_native, attr) == getattr(wrapped_singles, attr), attr
    _assert_same(wrapped_native.reset(seed=123), wrapped_singles.reset(seed=123))
    wrapped_native.action_space.seed(5)
    for _ in range(4):
        action = wrapped_native.action_space.sample()
        a, b = wrapped_native.step(action), wrapped_singles.step(action)
        _assert_same(a, b)


@pytest.mark.parametrize("mode", MODES)
def test_record_episode_statistics_in_every_mode(mode):
    """Gymnasium tests/wrappers/vector/test_record_episode_statistics.py::test_record_episode_statistics and
    ::test_episode_statistics_with_autoreset_mode: the vector wrapper over the native batch records what the
    single-env wrapper records, one-step episodes of the step's reward."""
    native, sync = _pair(mode)
    a = vector_wrappers.RecordEpisodeStatistics(native)
    b = SyncVectorEnv([lambda: gym.wrappers.RecordEpisodeStatistics(TMReleaseEnv(**VARIANT)) for _ in range(N)],
                      autoreset_mode=mode)
    _assert_same(a.reset(seed=123), b.reset(seed=123))
    rng = np.random.default_rng(2)
    ends, rewards = 0, []
    for _ in range(5):
        actions = rng.uniform(-1, 1, (N, 5))
        *out_a, info_a = a.step(actions)
        *out_b, info_b = b.step(actions)
        _assert_same(out_a, out_b)
        if mode is AutoresetMode.SAME_STEP and "episode" in info_b.get("final_info", {}):
            info_b["episode"] = info_b["final_info"].pop("episode")
            info_b["_episode"] = info_b["final_info"].pop("_episode")
        if "episode" in info_a:
            assert info_a["episode"].pop("t").shape == info_b["episode"].pop("t").shape
            for key in ("_l", "_r", "_t"):
                info_b["episode"].pop(key)
            done = out_a[2] | out_a[3]
            np.testing.assert_array_equal(info_a["episode"]["l"][done], 1)
            np.testing.assert_array_equal(info_a["episode"]["r"][done], out_a[1][done])
            ends += int(done.sum())
            rewards.extend(out_a[1][done])
        _assert_same(info_a, info_b)
        if mode is AutoresetMode.DISABLED:
            a.reset(options={"reset_mask": np.ones(N, dtype=bool)})
            b.reset(options={"reset_mask": np.ones(N, dtype=bool)})
    assert a.episode_count == ends == len(a.return_queue) > 0
    np.testing.assert_array_equal(np.array(a.return_queue), np.array(rewards)[-len(a.return_queue):])
    assert set(a.length_queue) == {1}


def test_normalize_observation_and_reward_work_on_the_default_env():
    """Gymnasium tests/wrappers/vector/test_normalize_observation.py::test_against_wrapper and ::test_update_running_mean,
    tests/wrappers/vector/test_normalize_reward.py: on the default env the running statistics are those of the same
    wrappers over SyncVectorEnv; SAME_STEP is refused by NormalizeObservation (why NEXT_STEP is the default)."""
    native, sync = _pair(AutoresetMode.NEXT_STEP)
    a = vector_wrappers.NormalizeReward(vector_wrappers.NormalizeObservation(native))
    b = vector_wrappers.NormalizeReward(vector_wrappers.NormalizeObservation(sync))
    _assert_same(a.reset(seed=0), b.reset(seed=0))
    rng = np.random.default_rng(3)
    for _ in range(6):
        actions = rng.uniform(-1, 1, (N, 5))
        _assert_same(a.step(actions), b.step(actions))
    rms_a, rms_b = a.env.obs_rms, b.env.obs_rms
    np.testing.assert_array_equal(rms_a.mean, rms_b.mean)
    np.testing.assert_array_equal(rms_a.var, rms_b.var)
    assert rms_a.count == rms_b.count > 6 * N  # every observation seen, reset steps included
    a.env.update_running_mean = False
    frozen = rms_a.mean.copy()
    a.step(rng.uniform(-1, 1, (N, 5)))
    np.testing.assert_array_equal(rms_a.mean, frozen)
    with pytest.raises(ValueError, match="NEXT_STEP"):
        vector_wrappers.NormalizeObservation(gym.make_vec(ENV_ID, num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP,
                                                          **VARIANT))


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_dict_info_to_list(mode):
    """Gymnasium tests/wrappers/vector/test_dict_info_to_list.py: the per-sub-env info dicts are the single envs'."""
    native, sync = _pair(mode)
    a, b = vector_wrappers.DictInfoToList(native), vector_wrappers.DictInfoToList(sync)
    _assert_same(a.reset(seed=4), b.reset(seed=4))
    for _ in range(2):
        *_, infos_a = a.step(np.zeros((N, 5)))
        *_, infos_b = b.step(np.zeros((N, 5)))
        _assert_same(infos_a, infos_b)
        assert len(infos_a) == N


def test_pickled_env_continues_identically():
    """Gymnasium tests/envs/test_envs.py::test_pickle_env, for the single env and the native batch."""
    env = gym.make(ENV_ID, **VARIANT).unwrapped
    env.reset(seed=8)
    clone = pickle.loads(pickle.dumps(env))
    _assert_same(clone.step(np.full(5, 0.3)), env.step(np.full(5, 0.3)))
    venv = TMReleaseVectorEnv(num_envs=N, **VARIANT)
    venv.reset(seed=8)
    vclone = pickle.loads(pickle.dumps(venv))
    assert vclone.envs[2]._venv is vclone
    for _ in range(2):
        _assert_same(vclone.step(np.full((N, 5), 0.3)), venv.step(np.full((N, 5), 0.3)))


def test_forkserver_workers_need_the_prefixed_id():
    """Gymnasium tests/vector/test_async_vector_env.py (workers started another way than fork) and the issue's
    finding: a forkserver or spawn worker imports only what its env function references, so the plain id is
    unknown there (Gymnasium 1.x loads no plugins), while the ``tmgym:`` prefix works and gives what the same env
    gives here. The env functions reference gymnasium alone. (make_vec(..., "async") sends the registered spec,
    which is checked in a fresh interpreter by test_env_checkers.py::test_registration_forms.)"""
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    with multiprocessing.get_context(method).Pool(1) as pool, \
            pytest.raises(gym.error.NamespaceNotFound, match="tmgym"):  # AsyncVectorEnv would only see the pipe close
        pool.apply(gym.make, (ENV_ID,), VARIANT)
    fns = [functools.partial(gym.make, "tmgym:" + ENV_ID, **VARIANT)]
    workers = AsyncVectorEnv(fns, context=method)
    local = SyncVectorEnv(fns)
    try:
        _assert_same(workers.reset(seed=5), local.reset(seed=5))
        for _ in range(2):
            actions = np.full((1, 5), 0.1)
            _assert_same(workers.step(actions), local.step(actions))
    finally:
        workers.close()
