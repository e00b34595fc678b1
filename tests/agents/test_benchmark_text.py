"""The benchmark report's text follows the numbers: its conclusions change when the measurements do, and
every set-up figure is the config's and the body's (made-up measurements: a unit test of the rules)."""

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tmgym.envs.config import NoiseConfig, load_config

from agents.benchmark import BenchmarkConfig, goals, paired_differences
from agents.benchmark import text
from agents.benchmark.experiments import Measurements, TrainingProvenance, TrainingRecord
from agents.evaluation import summarise_all

SITES = [(0.0, 10.0), (30.0, -60.0), (-45.0, 120.0)]
E = 0.1


def _episodes(speed_ratio: float, ppo_gain: float, ppo_rest_m: float, ppo_vel_east: float) -> pd.DataFrame:
    """Made-up releases at SITES: eq. (11) at 0.3 m/s resting 6 m east; PPO's speed, gain and rest given."""
    rng = np.random.default_rng(0)
    rows = []
    for lat, lon in SITES:
        base = rng.normal(3.0, 0.5, 50)
        for policy, cost, speed, rest_e, vel_e in [
                ("nominal", base + 0.3, 0.2, 8.0, 0.0), ("analytic", base, 0.3, 6.0, 0.0),
                ("ppo", base - ppo_gain + rng.normal(0, 0.02, 50), 0.3 * speed_ratio, ppo_rest_m, ppo_vel_east),
                ("oracle", base - 0.5, 0.24, 1.0, -0.01)]:
            rows.append(pd.DataFrame({
                "policy": policy, "lat": lat, "lon": lon, "restitution": E, "seed": np.arange(50), "cost": cost,
                "status": "settled", "settling_time": 600.0 / speed ** 0.2, "miss_distance": abs(rest_e) + 5.0,
                "travel_from_first_impact": rest_e - 1.0, "time_cost": 1.0, "miss_cost": 1.0,
                "offset_east_m": 0.0, "offset_north_m": 0.0, "altitude_m": 100.0, "speed_down_mps": speed,
                "velocity_east_mps": vel_e, "velocity_north_mps": 0.0, "first_impact_east_m": 1.0,
                "first_impact_north_m": 0.0, "rest_east_m": rest_e, "rest_north_m": 0.0}))
    return pd.concat(rows, ignore_index=True)


def _anatomy(time_optimal_ratio: float, drift_east_m: float) -> pd.DataFrame:
    rows = []
    for body, east in (("rotating", drift_east_m), ("at rest", 0.2)):
        for k, (lat, lon) in enumerate(SITES):
            rows.append({"body": body, "lat": lat, "lon": lon, "restitution": E, "g_n": 4e-5, "slope_deg": 5.0 * k,
                         "v_eq11": 0.3, "v_time_optimal": 0.3 * time_optimal_ratio, "t_eq12": 660.0,
                         "t_sim_eq11": 650.0, "t_sim_optimal": 649.0, "first_east_m": 0.5, "first_north_m": 0.0,
                         "rest_east_m": east, "rest_north_m": 0.1, "downhill_east": 1.0, "downhill_north": 0.0})
    return pd.DataFrame(rows)


def _grid(speed_ratio: float, vel_east: float) -> pd.DataFrame:
    lat, lon = np.meshgrid([-40.0, 0.0, 40.0], [-90.0, 0.0, 90.0], indexing="ij")
    n = lat.size
    return pd.DataFrame({"lat": lat.ravel(), "lon": lon.ravel(), "speed_down_mps": np.full(n, 0.3 * speed_ratio),
                         "v_eq11": np.full(n, 0.3), "offset_east_m": np.full(n, 2.0), "offset_north_m": np.zeros(n),
                         "velocity_east_mps": np.full(n, vel_east), "velocity_north_mps": np.zeros(n),
                         "aim_east_m": np.ones(n), "aim_north_m": np.zeros(n), "rest_east_m": np.full(n, 1.5),
                         "rest_north_m": np.zeros(n), "analytic_rest_east_m": np.full(n, 4.0),
                         "analytic_rest_north_m": np.zeros(n)})


def _measurements(env_config, *, speed_ratio, ppo_gain, ppo_rest_m, vel_east, time_optimal_ratio, drift_east_m,
                  provenance=TrainingProvenance(known=False), altitude_m=100.0) -> Measurements:
    cfg = BenchmarkConfig(n_sites=len(SITES), restitution=E, spread=[], n_spread_sites=0, episodes=50,
                          oracle={"samples": 16, "population": 6, "iterations": 4})
    episodes = _episodes(speed_ratio, ppo_gain, ppo_rest_m, vel_east)
    summary = summarise_all(episodes)
    pairs = pd.DataFrame([(lat, lon, E) for lat, lon in SITES], columns=["lat", "lon", "restitution"])
    g = {**goals(episodes, summary, pairs), "label": f"e = {E:g}, {len(SITES)} sites"}
    conv = pd.DataFrame([{"samples": 16, "iterations": 4, "simulated": 384, "wall_s": 1.0, "sample_cost": 2.5,
                          "fresh_cost": 2.6, "fresh_sem": 0.05, "gain_over_analytic": 0.4, "gain_sem": 0.05}])
    return Measurements(
        config=cfg, env_config=env_config, sites=SITES, pairs=pairs, episodes=episodes, summary=summary,
        goals={"main": g, "spread": None, "all": {**g, "label": "all"}},
        per_pair=paired_differences(episodes, "ppo", "analytic"), focus=0,
        anatomy=_anatomy(time_optimal_ratio, drift_east_m), grid=_grid(speed_ratio, vel_east), convergence=conv,
        training=TrainingRecord(), provenance=provenance, nominal_speed_mps=0.2, nominal_altitude_m=altitude_m,
        altitude_m=altitude_m, n_free_parameters=5, evaluation_wall_s=1.0)


def _render(m: Measurements, tmp_path: Path) -> str:
    names = ("cost", "fig6", "map", "zoom", "learnt", "anatomy", "convergence")
    figs = {k: tmp_path / "benchmark" / f"{k}.png" for k in names}
    return text.report_text(m, figs, tmp_path / "benchmark.md", {"benchmark_evaluation": 60.0, "benchmark_total": 90.0},
                            "made-up", "`made-up.yaml`")


@pytest.fixture(scope="module")
def nominal_env():
    return load_config("nominal")


def test_conclusions_follow_the_numbers(nominal_env, tmp_path):
    good = _render(_measurements(nominal_env, speed_ratio=0.8, ppo_gain=0.4, ppo_rest_m=2.0, vel_east=-0.01,
                                 time_optimal_ratio=1.005, drift_east_m=2.0), tmp_path)
    bad = _render(_measurements(nominal_env, speed_ratio=1.25, ppo_gain=-0.4, ppo_rest_m=9.0, vel_east=-0.01,
                                time_optimal_ratio=1.10, drift_east_m=-2.0), tmp_path)
    # the goals: PPO beats eq. (11) by 0.4 with a paired se of ~0.003, or loses by 0.4
    assert "| yes |" in good and "| NO |" not in good and "| NO |" in bad and "| yes |" not in bad
    assert "The agent drops slower than eq. (11) (0.80 times" in good
    assert "The agent drops faster than eq. (11) (1.25 times" in bad and "drops slower" not in bad
    # eq. (11) on its own objective: within 0.5% of the simulated optimum, or 10% off
    assert "as good as exact here" in good and "the objective (1.) is what moves it" in good
    assert "even on its own objective the formula is off" in bad and "by up to 10.0%" in bad
    # the rotation's drift: 2.0 - 0.2 = 1.8 m east, or 2.2 m west
    assert "the rotation moves the rest point 1.8 m east" in good and "2.2 m west" in bad
    # what PPO learnt: a westward (upstream) velocity against an eastward drift, or westward with a westward drift
    assert "A westward (upstream) velocity against the rotation's drift" in good
    assert "**Lateral velocity.**" in bad and "upstream" not in bad.split("## What the agent learnt")[1]
    assert "PPO's rest 2.0 m away, nearer the target than eq. (11)'s" in good
    assert "PPO's rest 9.0 m away, no nearer the target than eq. (11)'s" in bad
    for report in (good, bad):  # nothing is claimed about training that the (missing) record cannot show
        assert "never drawn in training" not in report and "whether the model was trained on them is not known" in report


def test_numbers_are_the_configs(tmp_path):
    body = {"kind": "ellipsoid", "shape_ratio": [1.5, 1.0, 1.0], "mean_radius": 480.0, "density": 2500.0,
            "rotation_period_hours": 7.5}
    env = load_config("nominal", body=body, release={"altitude_m": 150.0}, max_time=6000.0,
                      noise={"position_std_m": 4.0, "velocity_std_mps": 0.02},
                      reward={"time_scale_s": 300.0, "miss_scale_m": 5.0},
                      sites={"kind": "uniform", "n_sites": 400, "holdout_fraction": 0.25})
    prov = TrainingProvenance(known=True, same_body=True, split="train", n_training_sites=300,
                              eval_sites_in_training=0, nearest_training_site_deg=4.2, restitution_range=(0.2, 0.4))
    report = _render(_measurements(env, speed_ratio=0.9, ppo_gain=0.2, ppo_rest_m=3.0, vel_east=-0.01,
                                   time_optimal_ratio=1.0, drift_east_m=1.0, provenance=prov, altitude_m=150.0),
                     tmp_path)
    assert "semi-axes" in report and "(1.5:1:1)" in report and "mean radius 480 m" in report
    assert "2.5 g/cm^3" in report and "rotation period 7.5 h" in report and "omega = 2 pi / 7.5 h" in report
    assert "Release from 150 m" in report and "4 m and 2 cm/s" in report
    assert "settling time / 5 min" in report and "miss / 5 m" in report and "(5 m cost as much as 5 min)" in report
    assert "25% of the 400 uniform sites" in report and "300 sites of the model's recorded training split" in report
    assert "e = 0.1 outside its training range [0.2, 0.4]" in report
    assert "(480/630)^2 = 0.58" in report
    omega = 2 * math.pi / (7.5 * 3600)
    assert f"{200 * omega * 150:.1f} cm/s at the equator" in report
    assert f"about {4.0 * math.sqrt(math.pi / 2):.1f} m" in report  # mean miss from 4 m position errors alone
    # none of the nominal body's or the default config's figures is typed in anywhere
    for nominal in ("265", "19 h", "100 m", "10 m and 1 cm/s", "/ 10 min", "1000 ", "12.5 m", "0.53", "ppo_short"):
        assert nominal not in report, nominal
    for link in re.findall(r"\]\(([^)]+)\)", report):  # every figure link names one of the figures given
        assert link.startswith("benchmark/"), link


def test_provenance_phrases():
    p = TrainingProvenance(known=True, same_body=True, split="all", n_training_sites=1000, eval_sites_in_training=12,
                           nearest_training_site_deg=0.0, restitution_range=(0.05, 0.35))
    assert "**12 of them are among the model's 1000 training sites**" in text.provenance_phrase(p, [0.1])
    other = TrainingProvenance(known=True, same_body=False, train_body="Ellipsoid(semi_axes=(1, 1, 1))", split="train",
                               n_training_sites=800, restitution_range=(0.05, 0.35))
    assert "trained on another body (Ellipsoid(semi_axes=(1, 1, 1)))" in text.provenance_phrase(other, [0.1])
    assert "every evaluated e inside its training range" in text.provenance_phrase(
        TrainingProvenance(known=True, same_body=True, split="train", n_training_sites=800,
                           nearest_training_site_deg=3.0, restitution_range=(0.05, 0.35)), [0.05, 0.35])


def test_rule_phrases_at_their_edges():
    assert text.speed_phrase(1 - text.SPEED_TOLERANCE - 1e-9).startswith("slower")
    assert text.speed_phrase(1 - text.SPEED_TOLERANCE / 2).startswith("at about")
    assert text.downhill_phrase(0.9, 3).count("lies downhill") == 1
    assert "tends downhill" in text.downhill_phrase(0.2, 3) and "does not lie downhill" in text.downhill_phrase(-0.2, 3)
    assert "no site here is steeper" in text.downhill_phrase(math.nan, 0)
    assert "as the oracle's does" in text.trend_phrase([0.05, 0.3], [0.7, 0.9], [0.6, 0.8])
    assert "unlike the oracle's" in text.trend_phrase([0.05, 0.3], [0.7, 0.9], [0.9, 0.6])
    assert "only one e" in text.trend_phrase([0.1], [0.8], [0.7])
    uniform = NoiseConfig(distribution="uniform", position_std_m=10.0)
    # uniform errors of the same std: E|r| of a square of side 2 sqrt(3) std, (sqrt(2) + asinh(1)) / 3 * half side
    half = math.sqrt(3) * 10.0
    assert text.position_miss_m(uniform) == pytest.approx((math.sqrt(2) + math.asinh(1)) / 3 * half, rel=5e-3)
    assert text.position_miss_m(NoiseConfig(distribution="none")) == 0.0
