"""Campaign statistics against hand-computed values and agents.evaluation.summarise; the report's files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from tmgym.version_info import code_version

from agents.campaign import read_dataset
from agents.campaign.cli import main as cli_main
from agents.campaign.stats import feature_correlations, policy_gain, rank_sites, site_statistics
from agents.evaluation import summarise

REPO = Path(__file__).resolve().parents[2]


def synthetic(n_sites: int = 4, n: int = 20, seed: int = 0) -> pd.DataFrame:
    """Episodes with known statuses and costs: policy 'better' costs exactly 0.5 less than 'analytic'."""
    rng = np.random.default_rng(seed)
    rows = []
    for site in range(n_sites):
        for e in (0.1, 0.3):
            base = 1.0 + site + rng.random(n)
            status = np.where(np.arange(n) < site, "escaped", "settled")  # site k: k escapes out of n
            for pol, cost in (("analytic", base), ("better", base - 0.5)):
                settled = status == "settled"
                rows.append(pd.DataFrame({
                    "policy": pol, "site": site, "restitution": e, "lat": 10.0 * site, "lon": 5.0 * site,
                    "release": np.arange(n), "cost": cost, "status": status,
                    "settling_time": np.where(settled, 600 + 60 * site + rng.random(n), np.nan),
                    "miss_distance": np.where(settled, 10 + rng.random(n) * 30, np.nan),
                    "travel_from_first_impact": np.where(settled, rng.random(n) * 20, np.nan),
                    "time_cost": cost / 2, "miss_cost": cost / 2,
                    **{k: 0.0 for k in ("offset_east_m", "offset_north_m", "altitude_m", "speed_down_mps",
                                        "velocity_east_mps", "velocity_north_mps")}}))
    return pd.concat(rows, ignore_index=True)


def test_site_statistics_equal_summarise_per_group():
    df = synthetic()
    stats = site_statistics(df).set_index(["policy", "site", "restitution"])
    assert len(stats) == 4 * 2 * 2
    for (pol, site, e), g in df.groupby(["policy", "site", "restitution"]):
        ref = summarise(g)  # the per-site definition of tmgym-evaluate, applied to one group
        got = stats.loc[(pol, site, e)]
        for col in ("mean_cost", "sem_cost", "mean_settling_time", "median_settling_time", "p95_settling_time",
                    "mean_miss", "cep90_miss", "escape_rate", "timeout_rate", "settled_rate",
                    "mean_travel_from_first_impact"):
            np.testing.assert_allclose(got[col], ref[col], rtol=1e-12, equal_nan=True, err_msg=col)
    # and by hand: site k had k of 20 escapes; CEP90 counts them infinitely far, so it is undefined (NaN) at 3
    # of 20, and at 1 of 20 it is the 90th percentile of the 19 finite misses and one infinite one
    assert stats.loc[("analytic", 3, 0.1), "escape_rate"] == pytest.approx(3 / 20)
    assert np.isnan(stats.loc[("analytic", 3, 0.1), "cep90_miss"])
    g = df[(df.policy == "analytic") & (df.site == 1) & (df.restitution == 0.1)]
    miss = np.sort(g["miss_distance"].dropna().to_numpy())  # 19 values; rank 0.9 * 19 = 17.1 of 20
    assert stats.loc[("analytic", 1, 0.1), "cep90_miss"] == pytest.approx(miss[17] + 0.1 * (miss[18] - miss[17]))


def test_policy_gain_is_the_paired_difference():
    df = synthetic()
    g = policy_gain(df)
    assert set(g["policy"]) == {"better"} and len(g) == 8
    np.testing.assert_allclose(g["gain"], 0.5, rtol=1e-12)  # costs differ by exactly 0.5, release by release
    np.testing.assert_allclose(g["sem_gain"], 0.0, atol=1e-12)  # ... so the paired spread is nil
    with pytest.raises(ValueError, match="no 'analytic' policy"):
        policy_gain(df[df.policy == "better"])


def test_ranking_and_reasons_follow_the_features():
    df = synthetic(n_sites=10)
    stats = site_statistics(df)
    sites = pd.DataFrame({"site": np.arange(10), "slope_deg": np.arange(10) * 3.0,  # cost rises with the site id,
                          "normal_gravity_mps2": 2e-4 - np.arange(10) * 1e-6,  # as slope rises and g falls
                          "long_end_angle_deg": np.full(10, 45.0), "radius_m": np.full(10, 265.0),
                          "surface_speed_mps": np.full(10, 0.02)})
    corr = feature_correlations(stats, sites).set_index(["policy", "restitution", "feature"])["spearman_rho"]
    assert corr[("analytic", 0.1, "slope_deg")] == pytest.approx(1.0)
    assert corr[("analytic", 0.1, "normal_gravity_mps2")] == pytest.approx(-1.0)
    assert np.isnan(corr[("analytic", 0.1, "radius_m")])  # a constant explains nothing
    best, worst = rank_sites(stats, sites, "analytic", 0.1, n=2)
    assert best["site"].tolist() == [0, 1] and worst["site"].tolist() == [9, 8]
    assert worst["rank"].tolist() == [10, 9]
    assert "high slope" in worst.iloc[0]["reasons"] and "low normal gravity" in worst.iloc[0]["reasons"]
    assert "escapes 45%" in worst.iloc[0]["reasons"]
    assert "low slope" in best.iloc[0]["reasons"] and "radius" not in best.iloc[0]["reasons"]


def test_report_files(tmp_path, monkeypatch):
    """Run and report through the command line from a working directory outside the checkout, with relative
    output_dir and report_dir: both land in that directory (issue #17: they went into the install folder)."""
    spec = {"name": "rep", "sites": {"kind": "lattice", "n_sites": 60}, "policies": ["analytic", "nominal"],
            "restitution": [0.1], "releases_per_site": 4, "chunk_size": 4, "seed": 1,
            "output_dir": "data", "report_dir": "report"}
    (tmp_path / "rep.yaml").write_text(yaml.safe_dump(spec))
    monkeypatch.chdir(tmp_path)
    assert cli_main(["run", "rep.yaml", "--serial", "--no-progress"]) == 0
    assert cli_main(["report", "rep.yaml"]) == 0
    out = tmp_path / "report"
    assert not (REPO / "data").exists() and not (REPO / "report").exists()
    names = {p.name for p in out.iterdir()}
    for q in ("settling_time", "cep90_miss", "escape_probability", "gain_over_analytic"):
        for kind in ("map", "body"):
            path = out / f"{kind}_{q}.png"
            assert path.name in names and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
    table = pd.read_csv(out / "site_stats.csv")
    assert len(table) == 60 * 2
    df = read_dataset(tmp_path / "data")
    mine = df[(df.policy == "nominal") & (df.site == 7)]
    row = table[(table.policy == "nominal") & (table.site == 7)].iloc[0]
    assert row["mean_cost"] == pytest.approx(mine["cost"].mean(), rel=1e-5)
    base = df[(df.policy == "analytic") & (df.site == 7)].sort_values("release")["cost"].to_numpy()
    assert row["gain"] == pytest.approx((base - mine.sort_values("release")["cost"].to_numpy()).mean(), rel=1e-5)
    text = (out / "sites.md").read_text()
    assert "## Best 10 sites" in text and "## Worst 10 sites" in text and "Spearman" in text
    readme = (out / "README.md").read_text()
    assert "120 of 120 chunks, 480 of 480 trajectories" in readme
    assert "60 (lattice)" in readme and "map_gain_over_analytic.png" in readme
    assert "- dataset: `data` —" in readme  # shown as given, relative to the working directory
    commit = code_version()["git_commit"]  # made and reported by this checkout: both lines name its commit
    assert "- report made from: Code: tmgym" in readme and "another commit" not in readme
    assert readme.count(f"commit {commit[:12]}" if commit else "not a git checkout") == 2
