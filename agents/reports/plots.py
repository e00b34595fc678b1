"""Pictures of evaluation results (matplotlib, Agg): what people would rather look at than read.

All take the per-episode table of :func:`agents.evaluation.run_site_episodes` (several policies,
sites and restitutions concatenated) or the per-site summary, and write one PNG.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

#: A fixed colour per well-known policy, so every figure agrees.
POLICY_COLOURS = {"nominal": "tab:gray", "analytic": "tab:blue", "ppo": "tab:red", "oracle": "tab:green"}
_OTHER = ["tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]


def policy_colours(policies) -> dict[str, str]:
    out, k = {}, 0
    for p in policies:
        if p in POLICY_COLOURS:
            out[p] = POLICY_COLOURS[p]
        else:
            out[p] = _OTHER[k % len(_OTHER)]
            k += 1
    return out


def _site_label(lat: float, lon: float) -> str:
    return f"({lat:.0f}, {lon:.0f})"


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig6_settling_vs_travel(episodes: pd.DataFrame, path: Path, restitution: float | None = None) -> Path:
    """The paper's Fig. 6 per policy: settling time against the distance from first impact to rest."""
    df = episodes if restitution is None else episodes[np.isclose(episodes["restitution"], restitution)]
    df = df[df["status"] == "settled"]
    policies = list(dict.fromkeys(df["policy"]))
    fig, axes = plt.subplots(1, len(policies), figsize=(4.2 * len(policies), 4.0), sharex=True, sharey=True,
                             squeeze=False, constrained_layout=True)
    sites = df[["lat", "lon"]].drop_duplicates().to_numpy()
    cmap = plt.get_cmap("tab20", max(len(sites), 1))
    for ax, pol in zip(axes[0], policies):
        d = df[df["policy"] == pol]
        for j, (lat, lon) in enumerate(sites):
            s = d[(d["lat"] == lat) & (d["lon"] == lon)]
            ax.scatter(s["travel_from_first_impact"], s["settling_time"] / 60.0, s=3, alpha=0.4, color=cmap(j),
                       label=_site_label(lat, lon), rasterized=True)
        ax.set_title(f"{pol}: mean {d['settling_time'].mean() / 60:.1f} min, {d['travel_from_first_impact'].mean():.1f} m")
        ax.set_xlabel("distance from first impact to rest (m)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("settling time (min)")
    if len(sites) <= 20:
        axes[0][-1].legend(title="site (lat, lon)", fontsize=6, markerscale=3, loc="upper right")
    title = "Settling time vs lateral travel (cf. paper Fig. 6)"
    if restitution is not None:
        title += f", e = {restitution:g}"
    fig.suptitle(title)
    return _save(fig, path)


def impact_maps(episodes: pd.DataFrame, path: Path, restitution: float | None = None) -> Path:
    """Fig. 4-style latitude/longitude maps per policy: first impacts (dots) and rest points (crosses)."""
    df = episodes if restitution is None else episodes[np.isclose(episodes["restitution"], restitution)]
    policies = list(dict.fromkeys(df["policy"]))
    fig, axes = plt.subplots(1, len(policies), figsize=(4.6 * len(policies), 3.6), sharex=True, sharey=True,
                             squeeze=False, constrained_layout=True)
    sites = df[["lat", "lon"]].drop_duplicates().to_numpy()
    for ax, pol in zip(axes[0], policies):
        d = df[df["policy"] == pol]
        ax.scatter(d["first_impact_lon"], d["first_impact_lat"], s=1, color="tab:blue", alpha=0.3,
                   label="first impact", rasterized=True)
        ax.scatter(d["rest_lon"], d["rest_lat"], s=2, marker="x", linewidths=0.5, color="tab:red", alpha=0.3,
                   label="rest", rasterized=True)
        ax.scatter(sites[:, 1], sites[:, 0], s=25, facecolors="none", edgecolors="k", linewidths=0.8,
                   label="target site")
        ax.set_title(pol)
        ax.set_xlabel("longitude (deg)")
        ax.grid(alpha=0.3)
    lat = np.concatenate([df["first_impact_lat"].dropna(), df["rest_lat"].dropna(), sites[:, 0]])
    lon = np.concatenate([df["first_impact_lon"].dropna(), df["rest_lon"].dropna(), sites[:, 1]])
    axes[0][0].set_xlim(max(-180.0, lon.min() - 5.0), min(180.0, lon.max() + 5.0))
    axes[0][0].set_ylim(max(-90.0, lat.min() - 5.0), min(90.0, lat.max() + 5.0))
    axes[0][0].set_ylabel("latitude (deg)")
    handles = [Line2D([], [], ls="", marker="o", ms=4, color="tab:blue", label="first impact"),
               Line2D([], [], ls="", marker="x", ms=5, color="tab:red", label="rest point"),
               Line2D([], [], ls="", marker="o", ms=6, mfc="none", mec="k", label="target site")]
    axes[0][0].legend(handles=handles, fontsize=7, loc="best")
    title = "First impacts and rest points (cf. paper Fig. 4)"
    if restitution is not None:
        title += f", e = {restitution:g}"
    fig.suptitle(title)
    return _save(fig, path)


def site_zoom(episodes: pd.DataFrame, path: Path, lat: float, lon: float, restitution: float) -> Path:
    """Rest points around one site per policy, in metres east/north of the target (local tangent plane)."""
    d = episodes[(episodes["lat"] == lat) & (episodes["lon"] == lon) & np.isclose(episodes["restitution"], restitution)]
    d = d[d["status"] == "settled"]
    policies = list(dict.fromkeys(d["policy"]))
    colours = policy_colours(policies)
    fig, ax = plt.subplots(figsize=(5.5, 5.0), constrained_layout=True)
    for pol in policies:
        s = d[d["policy"] == pol]
        east, north = s["rest_east_m"], s["rest_north_m"]
        ax.scatter(east, north, s=3, alpha=0.35, color=colours[pol],
                   label=f"{pol}: mean miss {s['miss_distance'].mean():.1f} m")
        ax.scatter([east.mean()], [north.mean()], s=80, marker="*", color=colours[pol], edgecolors="k")
    ax.scatter([0], [0], s=60, marker="+", color="k", label="target")
    ax.set_aspect("equal")
    ax.set_xlabel("east of target (m)")
    ax.set_ylabel("north of target (m)")
    ax.set_title(f"Rest points at site {_site_label(lat, lon)}, e = {restitution:g} (stars: means)")
    ax.grid(alpha=0.3)
    leg = ax.legend(fontsize=7)
    for h in leg.legend_handles[:-1]:
        h.set_sizes([20])
        h.set_alpha(1.0)
    return _save(fig, path)


def cost_by_site(summary: pd.DataFrame, path: Path) -> Path:
    """Mean cost per site and policy with 95% confidence intervals (1.96 standard errors), a row per restitution."""
    s = summary.copy()
    policies = list(dict.fromkeys(s["policy"]))
    colours = policy_colours(policies)
    rests = list(dict.fromkeys(s["restitution"]))
    n_max = max(len(s[s["restitution"] == e][["lat", "lon"]].drop_duplicates()) for e in rests)
    width = 0.8 / len(policies)
    fig, axes = plt.subplots(len(rests), 1, figsize=(max(6.0, 0.62 * n_max + 1.5), 2.9 * len(rests)), squeeze=False,
                             constrained_layout=True)
    for ax, e in zip(axes[:, 0], rests):
        d_e = s[s["restitution"] == e]
        sites = list(dict.fromkeys(zip(d_e["lat"], d_e["lon"])))
        x = np.arange(len(sites))
        for k, pol in enumerate(policies):
            d = d_e[d_e["policy"] == pol].set_index(["lat", "lon"]).reindex(sites)
            ax.errorbar(x + (k - (len(policies) - 1) / 2) * width, d["mean_cost"], yerr=1.96 * d["sem_cost"], fmt="o",
                        ms=4, capsize=2, color=colours[pol], label=pol)
        ax.set_xticks(x)
        ax.set_xticklabels([_site_label(a, b) for a, b in sites], fontsize=7)
        ax.set_xlim(-0.6, max(len(sites), n_max) - 0.4)
        ax.set_ylabel("mean cost, 95% CI")
        ax.set_title(f"e = {e:g}", fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    axes[0, 0].legend(fontsize=7, ncol=len(policies))
    axes[-1, 0].set_xlabel("site (lat, lon), deg")
    fig.suptitle("Mean cost (= -reward) per site and policy")
    return _save(fig, path)
