"""The env config: YAML = kwargs = typed fields; bad configs are refused by name; sites and their split."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

import tmgym  # noqa: F401  (registers the env)
from tmgym.bodies import Ellipsoid
from tmgym.envs.config import ENV_CONFIG_DIR, RewardCliffWarning, TMReleaseConfig, load_config
from tmgym.envs.site_pool import build_site_pool


def test_nominal_yaml_is_the_default():
    assert load_config("nominal") == TMReleaseConfig()
    assert load_config(ENV_CONFIG_DIR / "nominal.yaml") == load_config(None)


def test_kwargs_use_the_yaml_names_and_merge_deeply():
    env = gym.make("tmgym/TMRelease-v0", restitution=[0.05, 0.5], release={"speed_down_mps": [0.0, 1.0]},
                   reward={"miss_scale_m": 5.0})
    cfg = env.unwrapped.config
    assert cfg.restitution == (0.05, 0.5)
    assert cfg.release.speed_down_mps == (0.0, 1.0)
    assert cfg.release.offset_east_m == (-50.0, 50.0)  # untouched keys keep their values
    assert cfg.reward.miss_scale_m == 5.0 and cfg.reward.time_scale_s == 600.0


@pytest.mark.parametrize("overrides, named", [
    ({"colour": "red"}, "colour"),
    ({"reward": {"time_scale": 600.0}}, "time_scale"),
    ({"reward": {"time_scale_s": -600.0}}, "time_scale_s"),
    ({"reward": {"miss_scale_m": 0.0}}, "miss_scale_m"),
    ({"noise": {"position_std_m": -1.0}}, "position_std_m"),
    ({"sites": []}, "sites"),
    ({"sites": {"kind": "list", "sites": []}}, "sites"),
    ({"sites": {"kind": "list", "sites": [[95.0, 0.0]]}}, "sites[0] latitude"),
    ({"restitution": 1.0}, "restitution"),
    ({"restitution": [0.5, 0.1]}, "restitution"),
    ({"release": {"altitude_m": 0.0}}, "altitude_m"),
    ({"release": {"speed_down_mps": [0.6, 0.0]}}, "speed_down_mps"),
    ({"release": {"speed_down_mps": [-0.1, 0.5]}}, "speed_down_mps"),
    ({"release": {"speed_down_mps": ["fast", 0.5]}}, "speed_down_mps"),
    ({"release": {"offset_east_m": [0.0, float("inf")]}}, "offset_east_m"),
    ({"scale_height": float("nan")}, "scale_height"),
    ({"split": "test"}, "split"),
    ({"sites": {"kind": "box", "lat_deg": [10.0, 10.0], "lon_deg": [0.0, 20.0]}}, "lat_deg"),
])
def test_bad_configs_are_refused_by_name(overrides, named):
    with pytest.raises(ValueError, match=named.replace("[", r"\[")):
        load_config(None, **overrides)


def test_unknown_variant_and_all_pinned_release_are_refused():
    with pytest.raises(ValueError, match="no environment variant named"):
        load_config("no_such_variant")
    pinned = {d: 0.0 for d in ("offset_east_m", "offset_north_m", "velocity_east_mps", "velocity_north_mps")}
    with pytest.raises(ValueError, match="every parameter is pinned"):
        gym.make("tmgym/TMRelease-v0", release={**pinned, "speed_down_mps": 0.2})


def test_split_is_disjoint_reproducible_and_used():
    body = Ellipsoid.nominal()
    base = {"sites": {"kind": "uniform", "n_sites": 500, "holdout_fraction": 0.2, "split_seed": 3}}
    pool = build_site_pool(body, load_config(None, **base))
    assert len(pool.train) == 400 and len(pool.heldout) == 100
    assert not set(pool.train) & set(pool.heldout)
    assert sorted(set(pool.train) | set(pool.heldout)) == list(range(500))
    again = build_site_pool(body, load_config(None, **base))
    np.testing.assert_array_equal(again.heldout, pool.heldout)
    other = build_site_pool(body, load_config(None, sites={**base["sites"], "split_seed": 4}))
    assert set(other.heldout) != set(pool.heldout)

    env = gym.make("tmgym/TMRelease-v0", split="heldout", **base)
    drawn = {env.reset(seed=s)[1]["site_index"] for s in range(200)}
    assert drawn <= set(pool.heldout) and len(drawn) > 50
    with pytest.raises(ValueError, match="selects no site"):
        gym.make("tmgym/TMRelease-v0", split="heldout", sites={"kind": "fixed", "lat_deg": 0.0, "lon_deg": 0.0})


def test_area_weights_integrate_to_the_surface_area():
    """Fibonacci cells are equal solid angles, so sum(r^2 / (n . r_hat)) 4 pi / n is the body's area."""
    body = Ellipsoid.nominal()
    a, b, _ = body.semi_axes
    ecc = math.sqrt(1.0 - b**2 / a**2)
    area = 2.0 * math.pi * b**2 * (1.0 + a / (b * ecc) * math.asin(ecc))  # prolate spheroid
    pool = build_site_pool(body, load_config(None, sites={"kind": "uniform", "n_sites": 20000}))
    t = pool.table
    weights = t.radius**2 / (np.einsum("ij,ij->i", t.normal, t.point) / t.radius)
    assert weights.sum() * 4.0 * math.pi / len(t) == pytest.approx(area, rel=1e-3)
    # and the draw follows them: the long ends (|x| > a/2) hold more area than direction share
    ends = np.abs(t.point[:, 0]) > a / 2
    p_area = np.diff(np.concatenate([[0.0], pool.cdf]))
    assert p_area[ends].sum() == pytest.approx(weights[ends].sum() / weights.sum(), rel=1e-9)


def test_box_sites_stay_inside_the_box_also_across_the_antimeridian():
    body = Ellipsoid.nominal()
    pool = build_site_pool(body, load_config(None, sites={"kind": "box", "lat_deg": [-20.0, 30.0],
                                                          "lon_deg": [160.0, -170.0], "n_sites": 300}))
    t = pool.table
    assert np.all((t.lat_deg >= -20.0) & (t.lat_deg <= 30.0))
    assert np.all((t.lon_deg >= 160.0) | (t.lon_deg <= -170.0))
    assert 240 <= len(t) <= 360  # about n_sites, from a lattice sized to the box


def test_a_time_limit_that_pays_time_outs_warns_by_name():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the defaults, and a limit exactly at the penalty, do not warn
        load_config("nominal")
        load_config(max_time=24000.0, reward={"time_weight": 0.5})  # 0.5 * 24000 / 600 = 20
    with pytest.warns(RewardCliffWarning) as record:
        cfg = load_config(max_time=86400.0)  # 86400 / 600 = 144 > 20
    assert cfg.max_time == 86400.0  # accepted, not refused
    text = str(record[0].message)
    for name in ("max_time", "reward.time_weight", "reward.time_scale_s", "reward.timeout_penalty", "144",
                 "12000 s"):
        assert name in text
    with pytest.warns(RewardCliffWarning, match="= 20.01 exceeds reward.timeout_penalty = 20"):
        load_config(max_time=12006.0)


@pytest.mark.parametrize("sites", [{"kind": "uniform", "n_sites": 500},
                                   {"kind": "box", "lat_deg": [0.0, 10.0], "lon_deg": [0.0, 10.0]}])
def test_overrides_on_a_config_keep_its_default_site_kind(sites):
    """A config re-loaded with overrides kept only non-default values, so a default ``kind`` vanished."""
    cfg = load_config(sites=sites)
    again = load_config(cfg, split="heldout")
    assert again.sites == cfg.sites and again.split == "heldout"
    assert load_config(cfg, sites={"n_sites": 40}).sites.n_sites == 40  # a partial override merges
