"""Every configured variant passes Gymnasium's and SB3's checkers; the vector envs pass their own checks."""

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

import tmgym  # noqa: F401
from tmgym.envs import ENV_ID, TMReleaseEnv, TMReleaseSB3VecEnv, TMReleaseVectorEnv
from tmgym.envs.config import ENV_CONFIG_DIR, load_config
from tmgym.envs.reward import STATUS_NAMES

from env_helpers import REPO, shape_file

VARIANTS = sorted(p.stem for p in ENV_CONFIG_DIR.glob("*.yaml"))
SHAPES_NEEDED = {"castalia": "castalia.obj"}
SMALL = {"sites": {"kind": "uniform", "n_sites": 64}}


def _variant_kwargs(name):
    """The variant as configured, but irregular bodies on the direct (exact) gravity sum: the precomputed
    field of the YAML takes minutes to build on a fresh machine and changes nothing the checkers look at."""
    if name in SHAPES_NEEDED:
        shape_file(SHAPES_NEEDED[name])
    kwargs = {"config": name}
    body = load_config(name).body
    if isinstance(body, dict) and body.get("field") == "grid":
        kwargs["body"] = {"field": "direct"}
    return kwargs


def test_a_missing_shape_model_fails_under_ci_and_skips_otherwise(monkeypatch, tmp_path):
    import env_helpers
    import shape_models

    monkeypatch.setattr(shape_models, "SHAPES", tmp_path)
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI is set"):
        env_helpers.shape_file("castalia.obj")
    monkeypatch.delenv("CI")
    with pytest.raises(pytest.skip.Exception):
        env_helpers.shape_file("castalia.obj")


def test_the_configured_variants_include_the_three_bodies():
    assert {"nominal", "embedded_irregular", "castalia"} <= set(VARIANTS)


@pytest.mark.parametrize("name", VARIANTS)
def test_gymnasium_and_sb3_checkers_pass(name):
    kwargs = _variant_kwargs(name)
    env = gym.make(ENV_ID, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*render_mode='human' needs an interactive")
        gym_check_env(env.unwrapped)
        sb3_check_env(gym.make(ENV_ID, **kwargs).unwrapped, warn=True)
    env.close()


def test_registration_forms():
    assert gym.spec(ENV_ID).vector_entry_point == "tmgym.envs.vector:TMReleaseVectorEnv"
    assert isinstance(gym.make("tmgym:tmgym/TMRelease-v0").unwrapped, TMReleaseEnv)
    venv = gym.make_vec(ENV_ID, num_envs=3, **SMALL)
    assert isinstance(venv, TMReleaseVectorEnv) and venv.spec.id == ENV_ID
    sync = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", **SMALL)
    assert isinstance(sync, gym.vector.SyncVectorEnv)
    # a fresh interpreter, as a forkserver or spawn worker: the plain id is unknown until tmgym is imported; the
    # registered spec, which gym.make_vec(..., vectorization_mode="async") sends each worker, imports it through its
    # entry point (the "tmgym:" prefix is checked in real workers in test_peer_gymnasium.py and test_peer_sb3.py)
    code = ("import pickle, sys, gymnasium as gym\n"
            "try:\n    gym.make('tmgym/TMRelease-v0')\nexcept gym.error.NamespaceNotFound:\n    print('unknown')\n"
            "assert 'tmgym' not in sys.modules\n"
            "o, _ = gym.make(pickle.loads(sys.stdin.buffer.read())).reset(seed=0)\n"
            "print(o.shape, gym.make('tmgym/TMRelease-v0').spec.id)")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, input=pickle.dumps(gym.spec(ENV_ID)),
                         capture_output=True, timeout=120)
    assert out.returncode == 0, out.stderr.decode()
    assert out.stdout.decode().split() == ["unknown", "(14,)", ENV_ID]


def test_vector_env_default_is_gymnasiums_next_step():
    """The registered vector entry point autoresets as SyncVectorEnv does by default (NEXT_STEP)."""
    native = gym.make_vec(ENV_ID, num_envs=2, **SMALL)
    sync = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", **SMALL)
    assert native.metadata["autoreset_mode"] is sync.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert TMReleaseVectorEnv(num_envs=2, **SMALL).autoreset_mode is AutoresetMode.NEXT_STEP


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_vector_env_contract(mode):
    n = 4
    venv = gym.make_vec(ENV_ID, num_envs=n, autoreset_mode=mode, **SMALL)
    assert venv.metadata["autoreset_mode"] is mode
    assert venv.observation_space == gym.vector.utils.batch_space(venv.single_observation_space, n)
    assert venv.action_space.shape == (n, 5) and venv.action_space.dtype == np.float32
    obs, info = venv.reset(seed=0)
    assert obs in venv.observation_space and obs.dtype == np.float32
    assert info["_site_index"].all() and info["site_index"].shape == (n,)
    venv.action_space.seed(0)
    for step in range(4):
        obs2, rew, term, trunc, info = venv.step(venv.action_space.sample())
        assert obs2 in venv.observation_space
        assert rew.shape == (n,) and rew.dtype == np.float64 and np.all(np.isfinite(rew))
        assert trunc.dtype == np.bool_ and not trunc.any()
        if mode is AutoresetMode.SAME_STEP:
            assert term.all()
            assert not np.array_equal(obs2, obs)  # the next episodes, drawn at once
            np.testing.assert_array_equal(np.stack(info["final_obs"]), obs)
            assert info["_final_info"].all() and set(info["final_info"]["status"]) <= set(STATUS_NAMES) - {"invalid"}
        elif step % 2 == 0:
            assert term.all()
            np.testing.assert_array_equal(obs2, obs)  # the finished episodes' observations
            assert "status" in info
        else:
            assert not term.any() and np.all(rew == 0.0)  # the reset step
            assert "status" not in info and info["_site_index"].all()
        obs = obs2
    venv.close()
    venv.close()  # closing twice is allowed


def test_vector_env_pickles_and_rejects_bad_arguments():
    venv = TMReleaseVectorEnv(num_envs=2, **SMALL)
    venv.reset(seed=1)
    clone = pickle.loads(pickle.dumps(venv))
    a = np.zeros((2, 5))
    np.testing.assert_array_equal(clone.step(a)[1], venv.step(a)[1])
    with pytest.raises(ValueError, match="num_envs"):
        TMReleaseVectorEnv(num_envs=0)
    for bad in ("next_step", None, 1):
        with pytest.raises(ValueError, match="autoreset_mode must be .*NextStep"):
            TMReleaseVectorEnv(num_envs=2, autoreset_mode=bad)
    assert TMReleaseVectorEnv(num_envs=2, autoreset_mode="SameStep").autoreset_mode is AutoresetMode.SAME_STEP
    for bad in (-1, 1.5, True, "3"):
        with pytest.raises(ValueError, match="seed"):
            venv.reset(seed=bad)
    with pytest.raises(ValueError, match=r"seed\[1\]"):
        venv.reset(seed=[1, -2])
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="reset options"):
        venv.reset(options={"latitude": 3.0})


def test_sb3_vec_env_trains_and_evaluates_like_dummy_vec_env():
    venv = VecNormalize(VecMonitor(TMReleaseSB3VecEnv(num_envs=8, **SMALL)), norm_reward=False)
    model = PPO("MlpPolicy", venv, n_steps=4, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=64)
    assert model.num_timesteps == 64
    assert len(model.ep_info_buffer) == 64 and all(np.isfinite(e["r"]) and e["l"] == 1 for e in model.ep_info_buffer)
    assert venv.get_attr("render_mode") == [None] * 8
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * 8
    # the trained policy scores the same on our VecEnv as on a DummyVecEnv of single envs
    ours = VecMonitor(TMReleaseSB3VecEnv(num_envs=4, **SMALL))
    dummy = VecMonitor(DummyVecEnv([lambda: TMReleaseEnv(**SMALL) for _ in range(4)]))
    results = []
    for env in (ours, dummy):
        env.seed(5)
        results.append(evaluate_policy(model.policy, env, n_eval_episodes=8, deterministic=True,
                                       return_episode_rewards=True))
    assert results[0] == results[1]
