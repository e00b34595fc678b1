"""The observation against the body's own geometry and gravity; pictures of an episode."""

import warnings

import gymnasium as gym
import numpy as np
import pytest

import tmgym  # noqa: F401
from tmgym.bodies import local_frame
from tmgym.envs import TMReleaseVectorEnv
from tmgym.envs.observation import NAMES, decode


def test_observation_decodes_to_the_site_geometry_and_gravity():
    env = gym.make("tmgym/TMRelease-v0", restitution=[0.05, 0.5], sites={"kind": "uniform", "n_sites": 300})
    body = env.unwrapped.body
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        assert obs.dtype == np.float32 and obs.shape == (len(NAMES),) and obs in env.observation_space
        assert np.all(np.abs(obs) < 10.0)  # of order 1 on the nominal body
        o = decode(obs)
        point, normal = body.surface_point(info["site_lat_deg"], info["site_lon_deg"])
        g = body.effective_gravity(point)
        east, north, up = local_frame(normal)
        tol = dict(rtol=2e-7, atol=2e-7)
        np.testing.assert_allclose(o["site_direction"], point / np.linalg.norm(point), **tol)
        np.testing.assert_allclose(o["normal"], normal, **tol)
        np.testing.assert_allclose(o["gravity_enu_mps2"], [g @ east, g @ north, g @ up], rtol=2e-7, atol=1e-12)
        assert o["normal_gravity_mps2"] == pytest.approx(-normal @ g, rel=2e-7)
        assert o["gravity_magnitude_mps2"] == pytest.approx(np.linalg.norm(g), rel=2e-7)
        slope = np.degrees(np.arccos(-normal @ g / np.linalg.norm(g)))
        assert o["slope_deg"] == pytest.approx(slope, rel=1e-6, abs=1e-5)
        assert o["restitution"] == pytest.approx(info["restitution"], rel=1e-7)
        assert o["surface_speed_mps"] == pytest.approx(body.omega * np.hypot(point[0], point[1]), rel=2e-7)
        assert o["site_radius_m"] == pytest.approx(np.linalg.norm(point), rel=2e-7)
    # the nominal body's surface gravity is of the order of the paper's 0.222 mm/s^2
    assert 0.5 < abs(obs[8]) < 3.5


def test_reset_options_pick_a_site_and_restitution():
    venv = TMReleaseVectorEnv(num_envs=3, sites={"kind": "uniform", "n_sites": 100})
    obs, info = venv.reset(seed=0, options={"lat_deg": [10.0, 20.0, 30.0], "lon_deg": 45.0, "restitution": 0.3})
    np.testing.assert_array_equal(info["site_lat_deg"], [10.0, 20.0, 30.0])
    np.testing.assert_array_equal(info["site_index"], [-1, -1, -1])
    np.testing.assert_allclose(decode(obs)["restitution"], 0.3, rtol=1e-7)
    with pytest.raises(ValueError, match="restitution"):
        venv.reset(options={"restitution": 1.5})
    with pytest.raises(ValueError, match="together"):
        venv.reset(options={"lat_deg": 3.0})


def test_rgb_array_shows_the_episode():
    env = gym.make("tmgym/TMRelease-v0", render_mode="rgb_array", restitution=0.4,
                   sites={"kind": "fixed", "lat_deg": 10.0, "lon_deg": 60.0})
    env.reset(seed=3)
    before = env.render()
    assert before.shape == (480, 960, 3) and before.dtype == np.uint8
    env.step(np.array([0.3, -0.2, 0.2, 0.5, 0.0], dtype=np.float32))
    after = env.render()
    assert after.shape == before.shape
    assert np.mean(np.any(before != after, axis=2)) > 0.01  # the trajectory and bounces were drawn
    blue = np.array([31, 119, 180])  # matplotlib tab:blue, the trajectory
    orange = np.array([255, 127, 14])  # tab:orange, the bounces

    def pixels(img, rgb):
        return int(np.sum(np.all(np.abs(img.astype(int) - rgb) < 40, axis=2)))

    assert pixels(after, blue) > pixels(before, blue) + 80  # the trajectory, in both panels
    assert pixels(after, orange) > pixels(before, orange) + 50  # the bounce points


def test_human_mode_without_a_display_warns_and_returns_none():
    env = gym.make("tmgym/TMRelease-v0", render_mode="human", sites={"kind": "fixed", "lat_deg": 0.0, "lon_deg": 0.0})
    env.reset(seed=0)
    import tmgym.envs.render as render

    render._warned_no_window = False
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert env.render() is None
    assert any("interactive" in str(w.message) for w in caught)
    with pytest.raises(ValueError, match="render_mode"), warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gymnasium's own notice of the unknown mode, before our error
        gym.make("tmgym/TMRelease-v0", render_mode="ascii")


def test_vector_env_renders_each_sub_env():
    venv = TMReleaseVectorEnv(num_envs=2, render_mode="rgb_array", sites={"kind": "uniform", "n_sites": 50})
    venv.reset(seed=0)
    venv.step(np.zeros((2, 5)))
    frames = venv.render()
    assert len(frames) == 2 and all(f.shape == (480, 960, 3) for f in frames)
    assert np.any(frames[0] != frames[1])
