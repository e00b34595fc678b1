"""Per-site statistics of a campaign dataset, the policy gain over the analytic optimum, and site rankings.

The statistics are those of :func:`agents.evaluation.summarise` (the same definitions as
``tmgym-evaluate``), computed for every (policy, site, restitution) at once with pandas group-bys:
settling-time figures over the settled episodes (s); ``cep90_miss`` the 90th percentile of the miss
(m) with unsettled markers infinitely far (NaN when more than 10% did not settle); rates as
fractions. The gain of a policy is the paired difference of costs against ``analytic`` on the same
releases (same seeds: common random numbers), mean and standard error.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

KEYS = ["policy", "site", "restitution"]
#: Site features that may explain a site's cost: column, label, unit scale, unit text.
FEATURES = {
    "slope_deg": ("slope", 1.0, "deg"),
    "normal_gravity_mps2": ("normal gravity", 1e3, "mm/s^2"),
    "long_end_angle_deg": ("angle from the long axis", 1.0, "deg"),
    "radius_m": ("distance from the centre", 1.0, "m"),
    "surface_speed_mps": ("rotation speed", 100.0, "cm/s"),
}


def _p90_with_inf(values: np.ndarray) -> float:
    with np.errstate(invalid="ignore"):  # inf - inf where the percentile reaches the unsettled ones
        p = float(np.percentile(values, 90))
    return p if np.isfinite(p) else float("nan")


def site_statistics(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (policy, site, restitution) of the episodes in ``df`` (a campaign dataset)."""
    d = df.copy()
    d["settled"] = d["status"] == "settled"
    d["escaped"] = d["status"] == "escaped"
    d["timed_out"] = d["status"] == "timeout"
    d["budget_cut"] = d["status"] == "budget"
    d["invalid"] = d["status"] == "invalid"
    d["miss_or_inf"] = np.where(d["settled"], d["miss_distance"], np.inf)
    g = d.groupby(KEYS, sort=True)
    out = g.agg(lat=("lat", "first"), lon=("lon", "first"), episodes=("cost", "size"), mean_cost=("cost", "mean"),
                std_cost=("cost", "std"), escape_rate=("escaped", "mean"), timeout_rate=("timed_out", "mean"),
                budget_rate=("budget_cut", "mean"),
                invalid_rate=("invalid", "mean"), settled_rate=("settled", "mean"))
    out["sem_cost"] = out.pop("std_cost") / np.sqrt(out["episodes"])
    s = d[d["settled"]].groupby(KEYS, sort=True)
    out["mean_settling_time"] = s["settling_time"].mean()
    out["median_settling_time"] = s["settling_time"].median()
    out["p95_settling_time"] = s["settling_time"].quantile(0.95)
    out["mean_miss"] = s["miss_distance"].mean()
    out["mean_travel_from_first_impact"] = s["travel_from_first_impact"].mean()
    out["cep90_miss"] = g["miss_or_inf"].agg(lambda v: _p90_with_inf(v.to_numpy()))
    return out.reset_index()


def policy_gain(df: pd.DataFrame, baseline: str = "analytic") -> pd.DataFrame:
    """Per (policy, site, restitution) of the other policies: ``gain`` = mean(cost_baseline - cost_policy)
    over releases paired by index (positive: better than the baseline), its ``sem_gain`` and the
    ``relative_gain`` (gain / the baseline's mean cost)."""
    if baseline not in set(df["policy"]):
        raise ValueError(f"policy gain: the dataset has no {baseline!r} policy to compare with")
    cols = ["site", "restitution", "release", "cost"]
    base = df.loc[df["policy"] == baseline, cols].rename(columns={"cost": "base_cost"})
    other = df.loc[df["policy"] != baseline, ["policy", *cols]]
    m = other.merge(base, on=["site", "restitution", "release"], how="inner", validate="many_to_one")
    m["diff"] = m["base_cost"] - m["cost"]
    g = m.groupby(KEYS, sort=True)
    out = g.agg(pairs=("diff", "size"), gain=("diff", "mean"), std=("diff", "std"), base_mean=("base_cost", "mean"))
    out["sem_gain"] = out.pop("std") / np.sqrt(out["pairs"])
    out["relative_gain"] = out["gain"] / out.pop("base_mean")
    return out.reset_index()


def feature_correlations(stats: pd.DataFrame, sites: pd.DataFrame, value: str = "mean_cost") -> pd.DataFrame:
    """Spearman rank correlation of each site feature with ``value``, per policy and restitution."""
    m = stats.merge(sites[["site", *FEATURES]], on="site")
    rows = []
    for (pol, e), grp in m.groupby(["policy", "restitution"], sort=True):
        ranks = grp[[value, *FEATURES]].rank()
        for f in FEATURES:
            rho = ranks[value].corr(ranks[f]) if ranks[f].nunique() > 1 and ranks[value].nunique() > 1 else np.nan
            rows.append({"policy": pol, "restitution": e, "feature": f, "spearman_rho": rho})
    return pd.DataFrame(rows)


def _reasons(row: pd.Series, pct: pd.Series, rho: dict[str, float], bad: bool) -> str:
    """Features of one site that lie in the tail that goes with a high (``bad``) or low cost."""
    out = []
    for f, (label, scale, unit) in FEATURES.items():
        r = rho.get(f, np.nan)
        if not np.isfinite(r) or abs(r) < 0.3:
            continue
        harmful_high = r > 0  # a high value of f goes with a high cost
        p = pct[f]
        tail = p if harmful_high == bad else 1.0 - p
        if tail >= 0.8:
            word = "high" if (harmful_high == bad) else "low"
            share = round(100 * (1.0 - tail)) or 1
            side = "top" if word == "high" else "bottom"
            out.append(f"{word} {label} ({row[f] * scale:.3g} {unit}; {side} {share}%)")
    if bad:
        if row.get("escape_rate", 0) > 0:
            out.append(f"escapes {100 * row['escape_rate']:.0f}%")
        if row.get("timeout_rate", 0) > 0:
            out.append(f"time-outs {100 * row['timeout_rate']:.0f}%")
        if row.get("budget_rate", 0) > 0:
            out.append(f"budget cuts {100 * row['budget_rate']:.0f}%")
    return "; ".join(out) if out else "no feature in its tail"


def rank_sites(stats: pd.DataFrame, sites: pd.DataFrame, policy: str, restitution: float,
               n: int = 10) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The ``n`` best and worst sites by mean cost of ``policy`` at ``restitution``, with their features
    and the reasons: the features (among those whose rank correlation with the cost over all sites is
    at least 0.3 in size) in which the site lies in the worst (or best) 20%."""
    sel = stats[(stats["policy"] == policy) & np.isclose(stats["restitution"], restitution)]
    if sel.empty:
        raise ValueError(f"no statistics for policy {policy!r} at restitution {restitution}")
    m = sel.merge(sites[["site", *FEATURES]], on="site").sort_values(["mean_cost", "site"]).reset_index(drop=True)
    pct = m[list(FEATURES)].rank(pct=True, method="average")
    corr = feature_correlations(sel, sites)
    rho = dict(zip(corr["feature"], corr["spearman_rho"]))
    m["reasons_good"] = [_reasons(m.loc[i], pct.loc[i], rho, bad=False) for i in m.index]
    m["reasons_bad"] = [_reasons(m.loc[i], pct.loc[i], rho, bad=True) for i in m.index]
    best = m.head(n).assign(rank=np.arange(1, min(n, len(m)) + 1))
    worst = m.iloc[::-1].head(n).assign(rank=np.arange(len(m), len(m) - min(n, len(m)), -1))
    return (best.rename(columns={"reasons_good": "reasons"}).drop(columns="reasons_bad"),
            worst.rename(columns={"reasons_bad": "reasons"}).drop(columns="reasons_good"))
