"""The benchmark's statistics by hand, and the whole report on a tiny model and budget."""

import json
import re

import numpy as np
import pandas as pd
import pytest

from tmgym.version_info import code_version, version_line

from agents.evaluation import summarise_all
from agents.benchmark import BenchmarkConfig, goals, paired_differences, run_benchmark


def _episodes():
    rng = np.random.default_rng(0)
    rows = []
    for lat, lon, gap, gain in [(0.0, 10.0, 1.0, 0.9), (20.0, 30.0, 0.5, 0.3)]:
        base = rng.normal(3.0, 1.0, 200)
        for policy, cost in [("analytic", base), ("oracle", base - gap), ("ppo", base - gain + rng.normal(0, 0.1, 200)),
                             ("nominal", base + 0.2)]:
            rows.append(pd.DataFrame({"policy": policy, "lat": lat, "lon": lon, "restitution": 0.1,
                                      "seed": np.arange(200), "cost": cost, "status": "settled",
                                      "settling_time": 600.0, "miss_distance": 10.0, "travel_from_first_impact": 5.0,
                                      "time_cost": 1.0, "miss_cost": 1.0, "offset_east_m": 0.0,
                                      "offset_north_m": 0.0, "altitude_m": 100.0, "speed_down_mps": 0.2,
                                      "velocity_east_mps": 0.0, "velocity_north_mps": 0.0}))
    return pd.concat(rows, ignore_index=True)


def test_goals_by_hand():
    ep = _episodes()
    summary = summarise_all(ep)
    pairs = summary[["lat", "lon", "restitution"]].drop_duplicates()
    g = goals(ep, summary, pairs)
    d = paired_differences(ep, "ppo", "analytic")
    cost = summary.pivot_table(index=["lat", "lon"], columns="policy", values="mean_cost")
    gain = cost["analytic"] - cost["ppo"]
    assert g["gap_closure"] == pytest.approx(gain.mean() / 0.75)  # mean gap (1.0 + 0.5) / 2
    assert g["ppo_minus_analytic"] == pytest.approx(-gain.mean())
    # paired standard errors: only the 0.1 jitter, not the 1.0 spread shared by both policies
    assert np.all(d["sem"] < 0.02)
    assert g["ppo_minus_analytic_sem"] == pytest.approx(np.sqrt((d["sem"] ** 2).sum()) / 2)
    assert g["beats_analytic"] and g["sites_worse_than_analytic_by_2se"] == 0
    worse = ep.copy()
    worse.loc[(worse["policy"] == "ppo") & (worse["lat"] == 0.0), "cost"] += 1.5
    g2 = goals(worse, summarise_all(worse), pairs)
    assert g2["sites_worse_than_analytic_by_2se"] == 1


def test_tiny_benchmark_report(tiny_run, tmp_path):
    run_dir, _ = tiny_run
    cfg = BenchmarkConfig(n_sites=2, spread=[0.3], n_spread_sites=1, episodes=20,
                          oracle={"samples": 8, "population": 6, "iterations": 3}, convergence_budgets=[(4, 2), (8, 3)])
    out = tmp_path / "benchmark.md"
    result = run_benchmark(run_dir / "model.zip", out, cfg, work_dir=tmp_path / "work", progress=False)
    text = out.read_text()
    for link in re.findall(r"\]\(([^)]+)\)", text):
        assert (tmp_path / link).exists(), link
    for name in ("cost_by_site", "training", "what_ppo_learnt", "analytic_anatomy", "oracle_convergence",
                 "fig6_settling_vs_travel", "impact_map", "site_zoom"):
        assert (tmp_path / "benchmark" / f"{name}.png").stat().st_size > 10_000, name
    saved = json.loads((tmp_path / "benchmark" / "summary.json").read_text())
    assert saved["goals"]["main"]["pairs"] == 2 and saved["goals"]["spread"]["pairs"] == 1
    assert set(result["goals"]["all"]["mean_cost"]) == {"nominal", "analytic", "ppo", "oracle"}
    # the tiny run trained on the 'train' split of the same body: the held-out sites are checked to be none of its
    prov = saved["training_provenance"]
    assert prov["known"] and prov["same_body"] and prov["split"] == "train" and prov["eval_sites_in_training"] == 0
    assert prov["n_training_sites"] == 800 and prov["nearest_training_site_deg"] > 1.0  # 1000-site lattice, 20% out
    assert "none of them among the 800 sites of the model's recorded training split" in text
    assert saved["code_version"] == code_version() and version_line(saved["code_version"]) in text
    per_site = pd.read_csv(tmp_path / "benchmark" / "per_site.csv")
    assert len(per_site) == 3 * 4 and (per_site["episodes"] == 20).all()
