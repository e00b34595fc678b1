"""The env's outcome against direct simulator calls, its reward against the formula, its noise statistics."""

import gymnasium as gym
import numpy as np
import pytest

import tmgym  # noqa: F401
from tmgym.bodies import site_properties
from tmgym.bodies.geodesy import surface_distance
from tmgym.envs.config import RewardCliffWarning, load_config
from tmgym.envs.reward import SETTLED, TIMEOUT, reward as reward_of
from tmgym.envs.release import release_for_action
from tmgym.sim import simulate


def test_noise_off_outcome_equals_a_direct_simulate_call(fixed_site):
    env = gym.make("tmgym/TMRelease-v0", restitution=[0.05, 0.5], **fixed_site)
    body = env.unwrapped.body
    site = site_properties(body, 0.0, 45.0)
    p, n, e, u = site.point[0], site.normal[0], site.east[0], site.north[0]
    rng = np.random.default_rng(11)
    for seed in range(4):
        obs, reset_info = env.reset(seed=seed)
        action = rng.uniform(-1, 1, 5)
        _, reward, terminated, truncated, info = env.step(action)
        assert terminated is True and truncated is False
        r = release_for_action(action, env.unwrapped.config)
        pos = p + r.altitude_m * n + r.offset_east_m * e + r.offset_north_m * u
        vel = -r.speed_down_mps * n + r.velocity_east_mps * e + r.velocity_north_mps * u
        np.testing.assert_allclose(info["release_position_m"], pos, rtol=0, atol=1e-12)
        np.testing.assert_allclose(info["release_velocity_mps"], vel, rtol=0, atol=1e-16)
        direct = simulate(body, info["release_position_m"], info["release_velocity_mps"],
                          restitution=reset_info["restitution"], scale_height=0.02,
                          max_time=env.unwrapped.config.max_time)
        assert info["status"] == direct.status
        assert info["n_impacts"] == direct.n_impacts
        assert info["settling_time_s"] == direct.settling_time
        np.testing.assert_array_equal(info["first_impact_point_m"], direct.first_impact)
        if direct.status == "settled":
            np.testing.assert_array_equal(info["rest_point_m"], direct.final_position)
            miss = surface_distance(body, direct.final_position, p)
            assert info["miss_distance_m"] == pytest.approx(miss, rel=1e-12)
            travel = surface_distance(body, direct.first_impact, direct.final_position)
            assert info["first_impact_to_rest_m"] == pytest.approx(travel, rel=1e-12)
            expected = -(direct.settling_time / 600.0 + miss / 10.0)
            assert reward == pytest.approx(expected, rel=1e-12)
            lat, lon = body.lat_lon(direct.final_position)
            assert (info["rest_lat_deg"], info["rest_lon_deg"]) == pytest.approx((lat, lon), abs=1e-12)


def test_penalties_for_escape_and_weights():
    # 2 m/s sideways from above the tip of the long axis is far above the escape speed (~0.3 m/s)
    env = gym.make("tmgym/TMRelease-v0", sites={"kind": "fixed", "lat_deg": 0.0, "lon_deg": 0.0},
                   noise=None, release={"speed_down_mps": 0.0, "velocity_east_mps": [-2.0, 2.0]},
                   reward={"escape_penalty": 7.5})
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([0.0, 0.0, 1.0, 0.0]))
    assert info["status"] == "escaped"
    assert reward == -7.5
    assert np.isnan(info["miss_distance_m"]) and np.isnan(info["settling_time_s"])

    with pytest.warns(RewardCliffWarning, match="timeout_penalty"):  # 2 * 12000 s / 300 s = 80 > 20
        env = gym.make("tmgym/TMRelease-v0", sites={"kind": "fixed", "lat_deg": 0.0, "lon_deg": 45.0}, noise=None,
                       reward={"time_weight": 2.0, "miss_weight": 0.0, "time_scale_s": 300.0})
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(5))
    assert info["status"] == "settled"
    assert reward == pytest.approx(-2.0 * info["settling_time_s"] / 300.0, rel=1e-14)
    assert info["miss_cost"] == 0.0


@pytest.mark.parametrize("distribution", ["gaussian", "uniform"])
def test_dispersion_has_the_configured_size_and_is_applied(distribution):
    venv = gym.make_vec("tmgym/TMRelease-v0", num_envs=600, sites={"kind": "fixed", "lat_deg": 20.0, "lon_deg": -30.0},
                        noise={"distribution": distribution, "position_std_m": 10.0, "velocity_std_mps": 0.01})
    venv.reset(seed=123)
    _, _, _, _, info = venv.step(np.zeros((600, 5)))
    fi = info  # NEXT_STEP (the default): the step's own info carries the outcome
    pos_noise, vel_noise = fi["position_noise_enu_m"], fi["velocity_noise_enu_mps"]
    # 1800 draws per quantity: the sample std is within 5 % of the configured one (about 3 sigma)
    assert np.std(pos_noise) == pytest.approx(10.0, rel=0.05)
    assert np.std(vel_noise) == pytest.approx(0.01, rel=0.05)
    assert abs(np.mean(pos_noise)) < 4 * 10.0 / np.sqrt(1800)
    if distribution == "uniform":
        assert np.max(np.abs(pos_noise)) <= np.sqrt(3.0) * 10.0
    site = site_properties(venv.unwrapped.body, 20.0, -30.0)
    frame = np.stack([site.east[0], site.north[0], site.normal[0]])
    nominal = site.point[0] + 100.0 * site.normal[0]
    np.testing.assert_allclose(fi["release_position_m"] - nominal, pos_noise @ frame, atol=1e-9)
    v0 = -0.3 * site.normal[0]
    np.testing.assert_allclose(fi["release_velocity_mps"] - v0, vel_noise @ frame, atol=1e-15)


def test_default_reward_is_continuous_and_monotone_at_the_time_limit():
    cfg = load_config()
    r = cfg.reward
    # the time cost of settling exactly at max_time is the time-out penalty (both from the config)
    assert r.time_weight * cfg.max_time / r.time_scale_s == r.timeout_penalty
    t = np.linspace(0.0, cfg.max_time, 1001)
    settled, _, _ = reward_of(np.full(t.size, SETTLED), t, np.zeros(t.size), r)
    timeout, _, _ = reward_of(np.array([TIMEOUT]), np.array([np.nan]), np.array([np.nan]), r)
    assert timeout[0] == -r.timeout_penalty
    assert settled[-1] == timeout[0]  # continuous at the limit
    assert np.all(np.diff(settled) < 0.0)  # slower settling always costs more ...
    assert np.all(settled >= timeout[0])  # ... and never less than a time-out


def test_max_time_reaches_the_simulator():
    site = {"sites": {"kind": "fixed", "lat_deg": 0.0, "lon_deg": 45.0}, "noise": None}
    env = gym.make("tmgym/TMRelease-v0", **site)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(5))
    assert info["status"] == "settled"
    t_settle = info["settling_time_s"]
    # the same release under a limit shorter than its settling time times out at that limit
    short = gym.make("tmgym/TMRelease-v0", max_time=0.5 * t_settle, **site)
    short.reset(seed=0)
    _, reward, _, _, info = short.step(np.zeros(5))
    assert info["status"] == "timeout"
    assert reward == -short.unwrapped.config.reward.timeout_penalty
    assert info["final_time_s"] == pytest.approx(0.5 * t_settle, rel=1e-12)
