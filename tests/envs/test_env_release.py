"""Actions <-> releases: the documented scaling, exact round trips, clipping, and refusal of NaN."""

import gymnasium as gym
import numpy as np
import pytest

import tmgym  # noqa: F401
from tmgym.analytic import optimal_release_speed
from tmgym.envs.config import RELEASE_DIMENSIONS, load_config
from tmgym.envs.observation import decode
from tmgym.envs.release import action_for_release, release_for_action


def test_scaling_table_of_the_default_config():
    cfg = load_config(None)
    # action order: offset east, offset north, speed down, velocity east, velocity north (altitude pinned)
    lo = release_for_action(-np.ones(5), cfg)
    mid = release_for_action(np.zeros(5), cfg)
    hi = release_for_action(np.ones(5), cfg)
    assert (lo.offset_east_m, lo.offset_north_m, lo.speed_down_mps, lo.velocity_east_mps) == (-50.0, -50.0, 0.0, -0.1)
    assert (mid.offset_east_m, mid.speed_down_mps, mid.velocity_north_mps) == (0.0, 0.3, 0.0)
    assert (hi.offset_north_m, hi.speed_down_mps, hi.velocity_north_mps) == (50.0, 0.6, 0.1)
    assert lo.altitude_m == mid.altitude_m == hi.altitude_m == 100.0
    q = release_for_action(np.array([0.5, -0.25, -0.5, 0.5, 1.0]), cfg)
    assert (q.offset_east_m, q.offset_north_m, q.speed_down_mps, q.velocity_east_mps) == pytest.approx(
        (25.0, -12.5, 0.15, 0.05), rel=1e-15)


def test_a_range_frees_the_altitude_and_a_number_pins_a_dimension():
    env = gym.make("tmgym/TMRelease-v0", release={"altitude_m": [50.0, 150.0], "velocity_east_mps": 0.0})
    assert env.unwrapped.action_names == ("offset_east_m", "offset_north_m", "altitude_m", "speed_down_mps",
                                          "velocity_north_mps")
    assert env.action_space.shape == (5,)
    r = release_for_action(np.array([0.0, 0.0, 0.5, 0.0, 0.0]), env.unwrapped.config)
    assert r.altitude_m == 125.0 and r.velocity_east_mps == 0.0
    with pytest.raises(ValueError, match="velocity_east_mps is pinned"):
        action_for_release(0.2, velocity_east_mps=0.01, altitude_m=100.0, config=env.unwrapped.config)
    with pytest.raises(ValueError, match="altitude_m is a free parameter"):
        action_for_release(0.2, config=env.unwrapped.config)


HALF_ULP_06 = np.spacing(0.6) / 2  # the resolution of float64 actions over 0-0.6 m/s


def test_analytic_optimum_round_trips_exactly(fixed_site):
    """Straight down at eq. (11) with the site's normal gravity: the action gives back that release.

    Offsets, lateral speeds and altitude to the bit; the speed to the bit wherever a float action
    maps onto it, else within half an ulp of 0.6 m/s (5.6e-17 m/s), the resolution of the action.
    """
    env = gym.make("tmgym/TMRelease-v0", restitution=[0.05, 0.5], noise=None)
    cfg = env.unwrapped.config
    speeds, actions, exact = [], [], []
    for seed in range(40):
        obs, info = env.reset(seed=seed)
        o = decode(obs)
        v = optimal_release_speed(100.0, o["normal_gravity_mps2"], o["restitution"])
        a = action_for_release(v, config=cfg)
        r = release_for_action(a, cfg)
        assert abs(r.speed_down_mps - v) <= HALF_ULP_06
        exact.append(r.speed_down_mps == v)
        assert (r.offset_east_m, r.offset_north_m, r.velocity_east_mps, r.velocity_north_mps) == (0.0, 0.0, 0.0, 0.0)
        assert r.altitude_m == 100.0 and not r.clipped
        speeds.append(v)
        actions.append(a)
    assert np.mean(exact) > 0.6  # most to the bit
    # batched form gives the same actions
    np.testing.assert_array_equal(action_for_release(np.array(speeds), config=cfg), np.array(actions))

    # and the environment releases exactly that: straight down from 100 m above the site
    env = gym.make("tmgym/TMRelease-v0", **fixed_site)
    obs, _ = env.reset(seed=0)
    o = decode(obs)
    v = optimal_release_speed(100.0, o["normal_gravity_mps2"], o["restitution"])
    a = action_for_release(v, config=env.unwrapped.config)
    _, _, _, _, info = env.step(a)
    point, normal = env.unwrapped.body.surface_point(0.0, 45.0)
    v_back = release_for_action(a, env.unwrapped.config).speed_down_mps
    assert info["speed_down_mps"] == v_back and abs(v_back - v) <= HALF_ULP_06
    np.testing.assert_array_equal(info["release_position_m"], point + 100.0 * normal)
    np.testing.assert_array_equal(info["release_velocity_mps"], -v_back * normal)


def test_round_trip_of_random_releases_is_exact_to_the_action_resolution():
    cfg = load_config(None)
    rng = np.random.default_rng(5)
    v = rng.uniform(0.0, 0.6, 1000)
    ve = rng.uniform(-0.1, 0.1, 1000)
    r = release_for_action(action_for_release(v, velocity_east_mps=ve, config=cfg), cfg)
    assert np.max(np.abs(r.speed_down_mps - v)) <= HALF_ULP_06
    np.testing.assert_array_equal(r.velocity_east_mps, ve)  # symmetric +-0.1: every value is reachable
    off = rng.uniform(-50, 50, 1000)
    r = release_for_action(action_for_release(0.2, offset_east_m=off, config=cfg), cfg)
    assert np.max(np.abs(r.offset_east_m - off)) <= np.spacing(50.0) / 2


def test_out_of_range_actions_are_clipped_and_reported(fixed_site):
    env = gym.make("tmgym/TMRelease-v0", **fixed_site)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([2.0, 0.0, 5.0, 0.0, -3.0]))
    assert info["action_clipped"] is True
    assert (info["offset_east_m"], info["speed_down_mps"], info["velocity_north_mps"]) == (50.0, 0.6, -0.1)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0, 0.0, -1.0, 0.0, 0.0]))
    assert info["action_clipped"] is False
    assert action_for_release(0.9, config=env.unwrapped.config)[2] == pytest.approx(2.0)
    assert action_for_release(0.9, config=env.unwrapped.config, clip=True)[2] == 1.0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_raise(bad, fixed_site):
    env = gym.make("tmgym/TMRelease-v0", **fixed_site)
    env.reset(seed=0)
    action = np.zeros(5)
    action[2] = bad
    with pytest.raises(ValueError, match="finite"):
        env.step(action)
    with pytest.raises(ValueError, match="finite"):
        release_for_action(action)
    venv = gym.make_vec("tmgym/TMRelease-v0", num_envs=3, **fixed_site)
    venv.reset(seed=0)
    actions = np.zeros((3, 5))
    actions[1, 0] = bad
    with pytest.raises(ValueError, match="finite"):
        venv.step(actions)


def test_wrong_action_shapes_raise(fixed_site):
    env = gym.make("tmgym/TMRelease-v0", **fixed_site)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((1, 5)))
    venv = gym.make_vec("tmgym/TMRelease-v0", num_envs=3, **fixed_site)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((2, 5)))


def test_release_dimensions_are_the_documented_order():
    assert RELEASE_DIMENSIONS == ("offset_east_m", "offset_north_m", "altitude_m", "speed_down_mps",
                                  "velocity_east_mps", "velocity_north_mps")
