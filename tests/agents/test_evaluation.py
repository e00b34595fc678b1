"""Per-site evaluation: the environment's own episodes, deterministic, and statistics checked by hand."""

import math

import numpy as np
import pandas as pd
import pytest

from agents.evaluation import SUMMARY_COLUMNS, heldout_sites, run_site_episodes, summarise, summarise_all
from agents.policies import AnalyticPolicy, NominalPolicy
from tmgym.envs.config import load_config
from tmgym.envs.core import ReleaseCore
from tmgym.envs.tm_release import TMReleaseEnv


def test_episodes_are_the_single_envs_episodes_and_deterministic():
    config = load_config("nominal")
    policy = AnalyticPolicy(config)
    df = run_site_episodes(policy, config, 0.0, 45.0, 0.1, 40, 11)
    assert len(df) == 40 and list(df["seed"]) == list(range(11, 51))
    again = run_site_episodes(policy, config, 0.0, 45.0, 0.1, 40, 11)
    pd.testing.assert_frame_equal(df, again)
    other = run_site_episodes(policy, config, 0.0, 45.0, 0.1, 40, 12)
    assert not np.array_equal(df["cost"].to_numpy(), other["cost"].to_numpy())
    np.testing.assert_array_equal(df["cost"].to_numpy()[1:], other["cost"].to_numpy()[:-1])  # seed i is episode i
    env = TMReleaseEnv(config)
    for i in (0, 7, 39):
        obs, _ = env.reset(seed=11 + i, options={"lat_deg": 0.0, "lon_deg": 45.0, "restitution": 0.1})
        _, reward, _, _, info = env.step(policy.act(obs[None])[0])
        assert df["cost"].iloc[i] == -reward
        assert df["settling_time"].iloc[i] == info["settling_time_s"]
        assert df["miss_distance"].iloc[i] == info["miss_distance_m"]
        assert df["status"].iloc[i] == info["status"]
        # release after noise: commanded + dispersion, in the site frame
        assert df["release_offset_east_m"].iloc[i] == pytest.approx(info["position_noise_enu_m"][0], abs=1e-12)
        assert df["release_speed_down_mps"].iloc[i] == pytest.approx(
            info["speed_down_mps"] - info["velocity_noise_enu_mps"][2], abs=1e-15)


def test_episode_columns_are_consistent():
    config = load_config("nominal")
    df = run_site_episodes(NominalPolicy(config), config, 30.0, 60.0, 0.1, 50, 0)
    settled = df["status"] == "settled"
    assert settled.all()
    np.testing.assert_allclose(df["cost"], df["time_cost"] + df["miss_cost"], rtol=1e-12)
    np.testing.assert_allclose(df["time_cost"], df["settling_time"] / 600.0, rtol=1e-12)
    # the miss is measured along the surface, so at least the straight-line tangent-plane distance, and close to it
    plane = np.hypot(df["rest_east_m"], df["rest_north_m"])
    assert np.all(df["miss_distance"] >= plane - 1e-6)
    np.testing.assert_allclose(df["miss_distance"], plane, rtol=0.05)


def test_bad_site_arguments_name_the_parameter():
    config = load_config("nominal")
    p = AnalyticPolicy(config)
    for kwargs, name in [({"lat_deg": 91.0}, "lat_deg"), ({"lon_deg": float("nan")}, "lon_deg"),
                         ({"restitution": 1.0}, "restitution"), ({"episodes": 0}, "episodes"),
                         ({"seed": -1}, "seed")]:
        args = {"lat_deg": 0.0, "lon_deg": 45.0, "restitution": 0.1, "episodes": 5, "seed": 0, **kwargs}
        with pytest.raises(ValueError, match=name):
            run_site_episodes(p, config, **args)


class _Broken:
    name = "broken"

    def act(self, obs):
        return np.zeros((obs.shape[0], 2))


def test_a_policy_with_the_wrong_action_shape_is_refused():
    with pytest.raises(ValueError, match="broken"):
        run_site_episodes(_Broken(), "nominal", 0.0, 45.0, 0.1, 3, 0)


def _synthetic():
    rng = np.random.default_rng(3)
    n = 50
    status = np.array(["settled"] * 46 + ["escaped"] * 3 + ["timeout"])
    t = rng.uniform(500, 900, n)
    miss = rng.uniform(0, 40, n)
    df = pd.DataFrame({"policy": "p", "lat": 1.0, "lon": 2.0, "restitution": 0.1, "cost": rng.normal(3, 1, n),
                       "status": status, "settling_time": np.where(status == "settled", t, np.nan),
                       "miss_distance": np.where(status == "settled", miss, np.nan),
                       "travel_from_first_impact": np.where(status == "settled", miss / 2, np.nan),
                       "time_cost": 0.0, "miss_cost": 0.0})
    for c in ("offset_east_m", "offset_north_m", "altitude_m", "speed_down_mps", "velocity_east_mps",
              "velocity_north_mps"):
        df[c] = 1.0
    return df


def test_summarise_by_hand():
    df = _synthetic()
    s = summarise(df)
    assert list(s.index) == list(SUMMARY_COLUMNS)
    cost = df["cost"].to_numpy()
    assert s["mean_cost"] == pytest.approx(cost.mean())
    assert s["sem_cost"] == pytest.approx(np.std(cost, ddof=1) / math.sqrt(50))
    t = np.sort(df["settling_time"].dropna().to_numpy())
    assert s["median_settling_time"] == pytest.approx(0.5 * (t[22] + t[23]))
    assert s["p95_settling_time"] == pytest.approx(np.percentile(t, 95))
    assert s["escape_rate"] == pytest.approx(3 / 50) and s["timeout_rate"] == pytest.approx(1 / 50)
    # CEP90 counts the 4 unsettled markers as infinitely far: the 90th percentile of 50 values
    m = np.sort(np.concatenate([df["miss_distance"].dropna().to_numpy(), np.full(4, np.inf)]))
    assert s["cep90_miss"] == pytest.approx(m[44] + 0.1 * (m[45] - m[44]))
    assert s["mean_miss"] == pytest.approx(df["miss_distance"].mean())


def test_cep90_is_nan_when_more_than_a_tenth_did_not_settle():
    df = _synthetic()
    df.loc[:10, "status"] = "escaped"
    assert math.isnan(summarise(df)["cep90_miss"])


def test_summarise_refuses_mixed_groups_and_summarise_all_groups():
    df = pd.concat([_synthetic(), _synthetic().assign(policy="q")])
    with pytest.raises(ValueError, match="group first"):
        summarise(df)
    out = summarise_all(df)
    assert list(out["policy"]) == ["p", "q"]


def test_heldout_sites_are_held_out_and_spread():
    config = load_config("nominal")
    sites = heldout_sites(config, 8)
    core = ReleaseCore(config)
    held = core.pool.table.take(core.pool.heldout)
    train = core.pool.table.take(core.pool.train)
    held_set = set(zip(held.lat_deg.round(9), held.lon_deg.round(9)))
    train_set = set(zip(train.lat_deg.round(9), train.lon_deg.round(9)))
    for lat, lon in sites:
        assert (round(lat, 9), round(lon, 9)) in held_set and (round(lat, 9), round(lon, 9)) not in train_set
    assert len(set(sites)) == 8
    with pytest.raises(ValueError, match="n must be"):
        heldout_sites(config, 10_000)
