"""The benchmark's own figures: the training curve, what PPO learnt, eq. (11) taken apart, the oracle's budget.

The figures it shares with ``tmgym-evaluate`` (cost per site, the paper's Fig. 4 and Fig. 6, a site's
close-up) come from :mod:`agents.reports.plots`.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ..reports.plots import policy_colours  # noqa: E402


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_training(metrics: pd.DataFrame, baselines: dict[str, float], path: Path, eval_sites: str) -> Path:
    """The training curve (exploring episodes, deterministic evaluations) against the baselines' reward on the
    training's own evaluation episodes."""
    fig, ax = plt.subplots(figsize=(7.0, 4.0), constrained_layout=True)
    m = metrics.dropna(subset=["rollout/ep_rew_mean"])
    ax.plot(m["timesteps"], m["rollout/ep_rew_mean"], color="tab:red", alpha=0.35, lw=1,
            label="PPO training episodes (exploring)")
    e = metrics.dropna(subset=["eval/mean_reward"]) if "eval/mean_reward" in metrics else metrics.iloc[:0]
    ax.plot(e["timesteps"], e["eval/mean_reward"], "o-", color="tab:red", label=f"PPO deterministic, {eval_sites}")
    colours = policy_colours(baselines)
    for name, value in baselines.items():
        ax.axhline(value, color=colours[name], ls="--", lw=1.2, label=f"{name} on the same held-out episodes")
    values = [*baselines.values(), *e["eval/mean_reward"], float(np.percentile(m["rollout/ep_rew_mean"], 10))]
    ax.set_ylim(min(values) - 0.3, max(values) + 0.3)
    ax.set_xlabel("environment steps (releases)")
    ax.set_ylabel("mean reward (= -cost)")
    ax.set_title(f"Training: reward on {eval_sites}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    return _save(fig, path)


def plot_learnt(summary: pd.DataFrame, episodes: pd.DataFrame, grid: pd.DataFrame, restitution: float,
                path: Path) -> Path:
    """What the agent learnt: its speed against eq. (11) and its aim over the body, and per held-out site
    where the first impact and the rest point fall for eq. (11) and for PPO."""
    fig = plt.figure(figsize=(13.0, 8.2), constrained_layout=True)
    gs = fig.add_gridspec(2, 3)
    ax0 = fig.add_subplot(gs[0, :2])
    ratio = (grid["speed_down_mps"] / grid["v_eq11"]).to_numpy()
    lat_u, lon_u = np.unique(grid["lat"]), np.unique(grid["lon"])
    img = ax0.pcolormesh(lon_u, lat_u, ratio.reshape(lat_u.size, lon_u.size), cmap="viridis", shading="nearest")
    fig.colorbar(img, ax=ax0, label="speed / eq. (11)", pad=0.01)
    step = 2
    g2 = grid[(np.isin(grid["lat"], lat_u[::step])) & (np.isin(grid["lon"], lon_u[::step]))]
    q = ax0.quiver(g2["lon"], g2["lat"], 100 * g2["velocity_east_mps"], 100 * g2["velocity_north_mps"], color="w",
                   scale=40, width=0.003)
    ax0.quiverkey(q, 0.97, 0.04, 2, "2 cm/s", labelpos="W", coordinates="axes", color="w", labelcolor="w",
                  fontproperties={"size": 8})
    held = summary[["lat", "lon"]].drop_duplicates()
    ax0.scatter(held["lon"], held["lat"], s=30, facecolors="none", edgecolors="r", label="held-out sites")
    ax0.set_xlabel("longitude (deg)")
    ax0.set_ylabel("latitude (deg)")
    ax0.set_title(f"PPO's release over the body (e = {restitution:g}): speed (colour) and lateral velocity (arrows)")
    ax0.legend(fontsize=7, loc="lower left")

    ax1 = fig.add_subplot(gs[0, 2])
    s = summary[summary["policy"].isin(["analytic", "ppo", "oracle"])]
    an = s[s["policy"] == "analytic"].set_index(["lat", "lon", "restitution"])["speed_down_mps"]
    colours = policy_colours(["analytic", "ppo", "oracle"])
    for pol in ("ppo", "oracle"):
        d = s[s["policy"] == pol].set_index(["lat", "lon", "restitution"])
        r = (d["speed_down_mps"] / an.reindex(d.index)).rename("ratio").reset_index()
        ax1.scatter(r["restitution"], r["ratio"], color=colours[pol], s=18, alpha=0.8, label=pol)
    ax1.axhline(1.0, color=colours["analytic"], ls="--", label="eq. (11)")
    ax1.set_xlabel("restitution e")
    ax1.set_ylabel("release speed / eq. (11) speed")
    ax1.set_title("Speed at the held-out sites")
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=7)

    e = episodes[np.isclose(episodes["restitution"], restitution) & (episodes["status"] == "settled")]
    means = e.groupby(["policy", "lat", "lon"])[["first_impact_east_m", "first_impact_north_m", "rest_east_m",
                                                 "rest_north_m"]].mean().reset_index()
    lim = 1.15 * max(np.abs(means[["first_impact_east_m", "first_impact_north_m", "rest_east_m",
                                   "rest_north_m"]].to_numpy()).max(), 5.0)
    for k, pol in enumerate(("analytic", "ppo", "oracle")):
        ax = fig.add_subplot(gs[1, k])
        d = means[means["policy"] == pol]
        for r in d.itertuples(index=False):
            ax.annotate("", xy=(r.rest_east_m, r.rest_north_m), xytext=(r.first_impact_east_m, r.first_impact_north_m),
                        arrowprops=dict(arrowstyle="->", color=colours[pol], lw=1.2))
        ax.scatter(d["first_impact_east_m"], d["first_impact_north_m"], s=12, color="k", zorder=3,
                   label="mean first impact")
        ax.scatter(d["rest_east_m"], d["rest_north_m"], s=25, marker="x", color=colours[pol], zorder=3,
                   label="mean rest point")
        ax.scatter([0], [0], marker="+", s=120, color="k")
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_xlabel("east of target (m)")
        if k == 0:
            ax.set_ylabel("north of target (m)")
        ax.set_title(f"{pol}: bounce drift per held-out site")
        ax.legend(fontsize=7, loc="lower left")
    return _save(fig, path)


def plot_anatomy(anatomy: pd.DataFrame, path: Path) -> Path:
    """Eq. (11) against the simulated time-optimal speed per site, and where its noise-free release lands."""
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.2), constrained_layout=True)
    colours = {"rotating": "tab:blue", "at rest": "tab:orange"}
    for label, d in anatomy.groupby("body", sort=False):
        axes[0].scatter(d["slope_deg"], d["v_time_optimal"] / d["v_eq11"], color=colours.get(label), label=label)
        axes[1].scatter(d["rest_east_m"], d["rest_north_m"], color=colours.get(label), label=f"{label}: rest point")
        axes[1].scatter(d["first_east_m"], d["first_north_m"], color=colours.get(label), marker="^", s=15,
                        label=f"{label}: first impact")
    axes[0].axhline(1.0, color="k", ls="--", lw=1)
    axes[0].set_xlabel("site slope (deg)")
    axes[0].set_ylabel("simulated time-optimal speed / eq. (11)")
    axes[0].set_title("Eq. (11) against the simulated time optimum (no noise)")
    axes[0].grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].scatter([0], [0], marker="+", s=120, color="k")
    axes[1].set_aspect("equal")
    axes[1].set_xlabel("east of target (m)")
    axes[1].set_ylabel("north of target (m)")
    axes[1].set_title("Where the eq. (11) release lands and rests (no noise)")
    axes[1].grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    return _save(fig, path)


def plot_convergence(conv: pd.DataFrame, path: Path) -> Path:
    """The oracle's gain over eq. (11) on fresh releases against the releases its search simulated."""
    fig, ax = plt.subplots(figsize=(6.0, 4.0), constrained_layout=True)
    ax.errorbar(conv["simulated"], conv["gain_over_analytic"], yerr=2 * conv["gain_sem"], fmt="o-", capsize=3,
                color="tab:green", label="oracle: gain over eq. (11) on fresh releases (±2 se)")
    for r in conv.itertuples(index=False):
        ax.annotate(f"{r.samples}x{r.iterations}", (r.simulated, r.gain_over_analytic), fontsize=7,
                    textcoords="offset points", xytext=(4, -10))
    ax.set_xscale("log")
    ax.set_xlabel("releases simulated by the search")
    ax.set_ylabel("mean cost reduction vs eq. (11)")
    ax.set_title("Oracle budget study (samples x CMA-ES generations)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)
