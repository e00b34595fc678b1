"""The baseline policies reproduce their defining releases exactly."""

import numpy as np
import pytest

from agents.policies import AnalyticPolicy, NominalPolicy, make_policy
from agents.policies.base import Policy, check_observations
from tmgym import analytic
from tmgym.envs.config import load_config
from tmgym.envs.core import ReleaseCore
from tmgym.envs.observation import decode
from tmgym.envs.release import release_for_action

SITES = [(0.0, 0.0), (0.0, 45.0), (30.0, 60.0), (-60.0, -120.0), (85.0, 10.0)]


def _observations(config, restitution):
    core = ReleaseCore(config)
    lat = np.array([s[0] for s in SITES])
    lon = np.array([s[1] for s in SITES])
    ep = core.new_episodes([np.random.default_rng(i) for i in range(len(SITES))],
                           {"lat_deg": lat, "lon_deg": lon, "restitution": np.full(len(SITES), restitution)})
    return core.observe(ep), ep


@pytest.mark.parametrize("e", [0.05, 0.1, 0.3, 0.6])
def test_analytic_is_eq11_straight_down(e):
    config = load_config("nominal")
    obs, ep = _observations(config, e)
    policy = make_policy("analytic", config)
    assert isinstance(policy, Policy) and policy.name == "analytic"
    rel = release_for_action(policy.act(obs), config)
    # eq. (11) from the observation's own normal gravity: reproduced to the last bits
    g_obs = decode(obs)["normal_gravity_mps2"]
    expected = analytic.optimal_release_speed(100.0, g_obs, decode(obs)["restitution"])
    np.testing.assert_allclose(rel.speed_down_mps, expected, rtol=1e-13, atol=0)
    # ... and from the site's float64 geometry (independent of the float32 observation): within its rounding
    np.testing.assert_allclose(rel.speed_down_mps, analytic.optimal_release_speed(100.0, ep.sites.normal_gravity, e),
                               rtol=1e-6)
    for name in ("offset_east_m", "offset_north_m", "velocity_east_mps", "velocity_north_mps"):
        assert np.all(getattr(rel, name) == 0.0), name
    assert np.all(rel.altitude_m == 100.0)
    assert not np.any(rel.clipped)


def test_analytic_clips_an_unbounded_speed_to_the_range():
    config = load_config("nominal")
    obs, _ = _observations(config, 0.001)  # eq. (11) asks for several m/s
    rel = release_for_action(AnalyticPolicy(config).act(obs), config)
    assert np.all(rel.speed_down_mps == 0.6)


def test_nominal_is_20_cm_s_from_100_m():
    config = load_config("nominal")
    obs, _ = _observations(config, 0.1)
    rel = release_for_action(NominalPolicy(config).act(obs), config)
    assert np.all(np.abs(rel.speed_down_mps - 0.20) <= 1e-16)
    assert np.all(rel.altitude_m == 100.0)
    for name in ("offset_east_m", "offset_north_m", "velocity_east_mps", "velocity_north_mps"):
        assert np.all(getattr(rel, name) == 0.0), name


def test_free_altitude_is_set_to_100_m():
    config = load_config("nominal", release={"altitude_m": [50.0, 150.0]})
    obs, _ = _observations(config, 0.1)
    for spec in ("analytic", "nominal"):
        rel = release_for_action(make_policy(spec, config).act(obs), config)
        np.testing.assert_allclose(rel.altitude_m, 100.0, rtol=0, atol=1e-13)


def test_baselines_refuse_a_config_that_cannot_express_them():
    with pytest.raises(ValueError, match="altitude_m"):
        NominalPolicy(load_config("nominal", release={"altitude_m": 50.0}))
    with pytest.raises(ValueError, match="speed_down_mps"):
        NominalPolicy(load_config("nominal", release={"speed_down_mps": [0.3, 0.6]}))
    with pytest.raises(ValueError, match="offset_east_m"):
        AnalyticPolicy(load_config("nominal", release={"offset_east_m": 5.0}))


def test_observations_are_checked():
    with pytest.raises(ValueError, match=r"shape \(N, 14\)"):
        check_observations(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="finite"):
        check_observations(np.full((1, 14), np.nan))


def test_unknown_policy_spec_is_a_missing_file():
    with pytest.raises(FileNotFoundError, match="does not exist"):
        make_policy("runs/nowhere/model.zip", "nominal")


# --- check_policy_spec: the cheap check every CLI runs over every policy first (issue #17) ---------
def test_check_policy_spec_names_typos_missing_files_and_non_models(tmp_path):
    import zipfile

    from agents.policies import BASELINES, check_policy_spec

    assert [check_policy_spec(b) for b in BASELINES] == list(BASELINES)
    for typo, near in (("oracel", "oracle"), ("Nominal", "nominal"), ("analitic", "analytic")):
        with pytest.raises(ValueError, match=f"unknown policy '{typo}' \\(did you mean '{near}'\\?\\)"):
            check_policy_spec(typo)
    with pytest.raises(ValueError, match=r"unknown policy 'greedy': allowed are 'analytic', 'nominal', 'oracle'"):
        check_policy_spec("greedy")
    for bad in (None, 3, "", "  "):
        with pytest.raises(ValueError, match="policy must be a name or a path"):
            check_policy_spec(bad)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        check_policy_spec(str(tmp_path / "runs" / "model.zip"))
    with pytest.raises(FileNotFoundError, match="holds no model.zip"):
        check_policy_spec(tmp_path)
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="is not a loadable stable-baselines3 PPO model"):
        check_policy_spec(junk)
    with zipfile.ZipFile(tmp_path / "other.zip", "w") as z:
        z.writestr("readme.txt", "hello")
    with pytest.raises(ValueError, match="the zip has no 'data' entry"):
        check_policy_spec(tmp_path / "other.zip")
    run = tmp_path / "run"
    run.mkdir()
    with zipfile.ZipFile(run / "model.zip", "w") as z:
        z.writestr("data", "{}")
    assert check_policy_spec(run) == run / "model.zip"  # a run folder names its model
    assert check_policy_spec(str(run / "model.zip")) == run / "model.zip"


@pytest.mark.parametrize("settings, words", [
    ({"samples": True}, "samples must be an integer, got True (bool)"),
    ({"samples": "10"}, "samples must be an integer, got '10' (str)"),
    ({"population": 4.5}, "population must be an integer, got 4.5 (float)"),
    ({"initial_std": None}, "initial_std must be a real number, got None (NoneType)"),
    ({"tolerance": float("nan")}, "must be finite"),
    ({"iterations": 0}, "iterations must be >= 1, got 0"),
])
def test_oracle_settings_are_typed_and_named(settings, words):
    from agents.policies import OracleSettings

    with pytest.raises(ValueError) as info:
        OracleSettings(**settings)
    assert words in str(info.value)
    ok = OracleSettings(samples=16.0, initial_std=np.float32(0.5))  # integral floats and numpy numbers are fine
    assert (ok.samples, type(ok.samples), ok.initial_std) == (16, int, 0.5)
