"""The benchmark against the analytic optimum: ``reports/benchmark.md`` and its PNGs.

On well-spread held-out sites of the nominal ellipsoid (never seen in training) it evaluates the
trained PPO agent, the paper's eq. (11), the mission's nominal release and the per-site oracle
side by side, with the same release noise for every policy (common random numbers), and checks
the issue's goals: PPO beats eq. (11) over the held-out sites, is nowhere worse by more than two
standard errors (of the paired difference), and closes a share of the gap to the oracle. It then
takes eq. (11) apart: which part of its loss comes from the objective (it minimises the settling
time only, the environment also charges the miss), from gravity that falls off over the 100 m
drop, from the rotation (Coriolis drift) and from the slope, and shows what the agent learnt.
Run by the main job (scripts/main.py); ``python -m agents.reports.benchmark --model ...`` redoes
the report for a trained model.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any, Literal, Union

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator  # noqa: E402

from tmgym import analytic  # noqa: E402
from tmgym.config_types import describe_validation_error  # noqa: E402
from tmgym.bodies import Ellipsoid  # noqa: E402
from tmgym.envs.config import PROJECT_ROOT, TMReleaseConfig, load_config, resolve_path  # noqa: E402
from tmgym.envs.core import ReleaseCore, make_body  # noqa: E402
from tmgym.envs.release import release_for_action  # noqa: E402
from tmgym.yaml_io import read_yaml  # noqa: E402

from ..evaluate import evaluate, markdown_table  # noqa: E402
from ..evaluation import heldout_sites, run_site_episodes  # noqa: E402
from ..policies import AnalyticPolicy, NominalPolicy, OraclePolicy, OracleSettings  # noqa: E402
from ..policies.ppo import PPOPolicy  # noqa: E402
from ..train_config import load_train_config  # noqa: E402
from . import plots  # noqa: E402

BENCHMARK_CONFIG_DIR = PROJECT_ROOT / "configs" / "benchmark"
POLICY_ORDER = ("nominal", "analytic", "ppo", "oracle")
MACHINE = "2-core, 24 GiB, no GPU (shared with other engineers working in parallel: timings are noisy)"


class BenchmarkConfig(BaseModel):
    """What the benchmark evaluates (configs/benchmark/*.yaml)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    train_config: str = "ppo_short"
    env_config: str = "nominal"
    n_sites: int = Field(12, ge=1, le=200)
    restitution: float = Field(0.1, ge=0.0, lt=1.0)
    spread: list[float] = Field(default_factory=lambda: [0.05, 0.2, 0.3])
    n_spread_sites: int = Field(6, ge=0)
    episodes: int = Field(500, ge=2)
    seed: int = Field(0, ge=0)
    oracle: dict[str, Any] = Field(default_factory=dict)
    convergence_site: Union[int, Literal["auto"]] = Field(
        "auto", description="index of the site of the oracle budget study and the rest-point close-up; auto: the "
                            "site where eq. (11) loses most to the oracle")
    convergence_budgets: list[tuple[int, int]] = Field(default_factory=lambda: [(32, 10), (64, 20), (128, 30)])

    @field_validator("spread")
    @classmethod
    def _spread(cls, v: list[float]) -> list[float]:
        for e in v:
            if not 0.0 <= e < 1.0:
                raise ValueError(f"spread: every restitution must lie in [0, 1), got {e}")
        return v

    @field_validator("oracle")
    @classmethod
    def _oracle(cls, v: dict[str, Any]) -> dict[str, Any]:
        try:
            OracleSettings(**v)
        except TypeError as exc:
            raise ValueError(f"oracle: {exc}") from None
        return v

    def oracle_settings(self) -> OracleSettings:
        return OracleSettings(**self.oracle)


def load_benchmark_config(name: str | Path = "nominal", **overrides: Any) -> BenchmarkConfig:
    """A validated BenchmarkConfig from a configs/benchmark name or a YAML path (ValueError naming the key)."""
    text = str(name)
    path = BENCHMARK_CONFIG_DIR / f"{text}.yaml" if not text.endswith((".yaml", ".yml")) else resolve_path(text)
    if not path.exists():
        raise ValueError(f"benchmark config {text!r}: {path} does not exist")
    data = read_yaml(path, mapping=True, what="benchmark-config keys")
    data.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return BenchmarkConfig.model_validate(data)
    except ValidationError as exc:
        raise ValueError(f"invalid benchmark config ({path}): {describe_validation_error(exc)}") from None


# --- statistics ---------------------------------------------------------------------------------

def paired_differences(episodes: pd.DataFrame, policy: str, baseline: str) -> pd.DataFrame:
    """Per (lat, lon, restitution): mean and standard error of cost[policy] - cost[baseline], paired by seed."""
    keys = ["lat", "lon", "restitution", "seed"]
    a = episodes[episodes["policy"] == policy].set_index(keys)["cost"]
    b = episodes[episodes["policy"] == baseline].set_index(keys)["cost"]
    d = (a - b).dropna().reset_index()
    g = d.groupby(["lat", "lon", "restitution"], sort=False)["cost"]
    out = g.agg(["mean", "std", "size"]).reset_index()
    out["sem"] = out["std"] / np.sqrt(out["size"])
    return out.rename(columns={"mean": "diff", "size": "episodes"}).drop(columns="std")


def goals(episodes: pd.DataFrame, summary: pd.DataFrame, pairs: pd.DataFrame) -> dict[str, Any]:
    """The issue's three goals on the (site, restitution) pairs of ``pairs`` (columns lat, lon, restitution)."""
    key = ["lat", "lon", "restitution"]
    sel = summary.merge(pairs[key], on=key)
    cost = sel.pivot_table(index=key, columns="policy", values="mean_cost")
    d = paired_differences(episodes.merge(pairs[key], on=key), "ppo", "analytic").set_index(key)
    d = d.reindex(cost.index)
    gap = cost["analytic"] - cost["oracle"]
    gain = cost["analytic"] - cost["ppo"]
    # the mean over sites of the paired differences; its standard error from the per-site ones
    mean_diff = float(d["diff"].mean())
    sem_diff = float(np.sqrt((d["sem"] ** 2).sum()) / len(d))
    worse = d[d["diff"] > 2.0 * d["sem"]]
    return {
        "pairs": int(len(cost)),
        "mean_cost": {p: float(cost[p].mean()) for p in POLICY_ORDER if p in cost},
        "ppo_minus_analytic": mean_diff,
        "ppo_minus_analytic_sem": sem_diff,
        "beats_analytic": bool(mean_diff + 2.0 * sem_diff < 0.0),
        "sites_worse_than_analytic_by_2se": int(len(worse)),
        "gap_closure": float(gain.mean() / gap.mean()) if gap.mean() > 0 else float("nan"),
        "median_site_closure": float(np.median(gain / gap)),
        "mean_gap": float(gap.mean()),
    }


# --- what goes wrong with eq. (11) --------------------------------------------------------------

def _pinned_straight_down(config: TMReleaseConfig, **extra: Any) -> TMReleaseConfig:
    """The config with offsets and lateral velocities pinned at 0: only the speed is free."""
    release = {**config.release.model_dump(), "offset_east_m": 0.0, "offset_north_m": 0.0,
               "velocity_east_mps": 0.0, "velocity_north_mps": 0.0}
    return load_config(config, release=release, **extra)


def analytic_anatomy(env_config: TMReleaseConfig, sites: list[tuple[float, float]], restitution: float) -> pd.DataFrame:
    """Per site, noise-free: eq. (11)'s speed against the simulated time-optimal speed, on the rotating
    body and on the same ellipsoid at rest, and where the analytic release comes to rest.

    The time-optimal speed minimises the simulated settling time alone (the formula's own
    objective), found by a bounded Brent search on the noise-free release. On the body at rest
    only the falling-off gravity and the slope are left; the rotating body adds the centrifugal
    and Coriolis accelerations.
    """
    body = make_body(env_config.body)
    rows = []
    variants = {"rotating": body}
    if isinstance(body, Ellipsoid):
        variants["at rest"] = Ellipsoid(body.semi_axes, density=body.density, rotation_period=None)
    for label, b in variants.items():
        cfg = _pinned_straight_down(env_config, body=b, noise="none", reward={"miss_weight": 0.0},
                                    sites={"kind": "list", "sites": [list(s) for s in sites]}, split="all")
        oracle = OraclePolicy(cfg, settings=OracleSettings(samples=1), progress=False)
        core = oracle.core
        an = AnalyticPolicy(cfg)
        for lat, lon in sites:
            ep = core.new_episodes([np.random.default_rng(0)], {"lat_deg": lat, "lon_deg": lon,
                                                                "restitution": restitution})
            obs = core.observe(ep)
            a_an = an.act(obs)
            sol = oracle.solve(lat, lon, restitution)
            out = core.step(ep, np.vstack([a_an]), [np.random.default_rng(0)])
            g_n = float(ep.sites.normal_gravity[0])
            rest = out.info["rest_point_m"][0] - ep.sites.point[0]
            first = out.info["first_impact_point_m"][0] - ep.sites.point[0]
            rows.append({
                "body": label, "lat": lat, "lon": lon, "restitution": restitution, "g_n": g_n,
                "slope_deg": float(ep.sites.slope_deg[0]),
                "v_eq11": float(an.release_speed(obs)[0]), "v_time_optimal": sol.release["speed_down_mps"],
                "t_eq12": float(analytic.optimal_settling_time(an.altitude_m, g_n, restitution)),
                "t_sim_eq11": float(out.info["settling_time_s"][0]), "t_sim_optimal": sol.sample_cost * cfg.reward.time_scale_s,
                "first_east_m": float(first @ ep.sites.east[0]), "first_north_m": float(first @ ep.sites.north[0]),
                "rest_east_m": float(rest @ ep.sites.east[0]), "rest_north_m": float(rest @ ep.sites.north[0]),
                "downhill_east": float(ep.sites.gravity_enu[0, 0]), "downhill_north": float(ep.sites.gravity_enu[0, 1]),
            })
    return pd.DataFrame(rows)


def learned_policy_grid(policy, env_config: TMReleaseConfig, restitution: float, n_lat: int = 17,
                        n_lon: int = 36) -> pd.DataFrame:
    """The policy's release on a latitude/longitude grid, without noise: its speed against eq. (11), its
    offsets and lateral velocity, where its first impact and rest point fall relative to the target, and
    where the eq. (11) release comes to rest (m east/north of the target)."""
    cfg = load_config(env_config, noise="none")
    core = ReleaseCore(cfg)
    lat, lon = np.meshgrid(np.linspace(-80, 80, n_lat), np.linspace(-175, 175, n_lon), indexing="ij")
    lat, lon = lat.ravel(), lon.ravel()
    rngs = [np.random.default_rng(0) for _ in lat]
    ep = core.new_episodes(rngs, {"lat_deg": lat, "lon_deg": lon, "restitution": np.full(lat.size, restitution)})
    obs = core.observe(ep)
    actions = policy.act(obs)
    rel = release_for_action(actions, cfg)
    an = AnalyticPolicy(cfg)
    out = core.step(ep, actions, rngs)
    ref = core.step(ep, an.act(obs), rngs)

    def enu(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = points - ep.sites.point
        return np.einsum("ij,ij->i", d, ep.sites.east), np.einsum("ij,ij->i", d, ep.sites.north)

    aim_e, aim_n = enu(out.info["first_impact_point_m"])
    rest_e, rest_n = enu(out.info["rest_point_m"])
    drift_e, drift_n = enu(ref.info["rest_point_m"])
    return pd.DataFrame({
        "lat": lat, "lon": lon, "speed_down_mps": rel.speed_down_mps, "v_eq11": an.release_speed(obs),
        "offset_east_m": rel.offset_east_m, "offset_north_m": rel.offset_north_m,
        "velocity_east_mps": rel.velocity_east_mps, "velocity_north_mps": rel.velocity_north_mps,
        "aim_east_m": aim_e, "aim_north_m": aim_n, "rest_east_m": rest_e, "rest_north_m": rest_n,
        "analytic_rest_east_m": drift_e, "analytic_rest_north_m": drift_n,
    })


def oracle_convergence(env_config: TMReleaseConfig, site: tuple[float, float], restitution: float,
                       budgets: list[tuple[int, int]], episodes: int, seed: int, base: OracleSettings) -> pd.DataFrame:
    """The oracle's cost on fresh releases against its search budget (samples, CMA-ES generations)."""
    rows = []
    ref = run_site_episodes(AnalyticPolicy(env_config), env_config, site[0], site[1], restitution, episodes, seed)
    for samples, iterations in budgets:
        settings = OracleSettings(**{**asdict(base), "samples": int(samples), "iterations": int(iterations)})
        oracle = OraclePolicy(env_config, settings=settings, progress=False)
        t0 = time.perf_counter()
        df = run_site_episodes(oracle, env_config, site[0], site[1], restitution, episodes, seed)
        wall = time.perf_counter() - t0  # the search; the evaluation itself takes a fraction of a second
        sol = next(iter(oracle.solutions.values()))
        diff = df["cost"].to_numpy() - ref["cost"].to_numpy()
        rows.append({"samples": samples, "iterations": iterations, "simulated": sol.simulated, "wall_s": wall,
                     "sample_cost": sol.sample_cost, "fresh_cost": float(df["cost"].mean()),
                     "fresh_sem": float(df["cost"].std(ddof=1) / math.sqrt(len(df))),
                     "gain_over_analytic": float(-diff.mean()),
                     "gain_sem": float(diff.std(ddof=1) / math.sqrt(len(diff)))})
    return pd.DataFrame(rows)


def eval_curve_baselines(train_cfg, policies: dict[str, Any]) -> dict[str, float]:
    """Mean reward of baseline policies on exactly the held-out episodes of the training's EvalCallback."""
    from tmgym.envs.sb3 import TMReleaseSB3VecEnv

    ev = train_cfg.eval
    env = TMReleaseSB3VecEnv(num_envs=ev.n_envs, config=train_cfg.env_config(split=ev.split))
    steps = -(-ev.n_eval_episodes // ev.n_envs)
    out = {}
    for name, pol in policies.items():
        env.seed(ev.seed)
        obs = env.reset()
        rewards = []
        for _ in range(steps):
            obs, r, _, _ = env.step(pol.act(obs))
            rewards.append(r)
        out[name] = float(np.concatenate(rewards)[: ev.n_envs * steps].mean())
    env.close()
    return out


# --- figures ------------------------------------------------------------------------------------

def plot_training(metrics: pd.DataFrame, baselines: dict[str, float], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7.0, 4.0), constrained_layout=True)
    m = metrics.dropna(subset=["rollout/ep_rew_mean"])
    ax.plot(m["timesteps"], m["rollout/ep_rew_mean"], color="tab:red", alpha=0.35, lw=1,
            label="PPO training episodes (exploring)")
    e = metrics.dropna(subset=["eval/mean_reward"]) if "eval/mean_reward" in metrics else metrics.iloc[:0]
    ax.plot(e["timesteps"], e["eval/mean_reward"], "o-", color="tab:red", label="PPO deterministic, held-out sites")
    colours = plots.policy_colours(baselines)
    for name, value in baselines.items():
        ax.axhline(value, color=colours[name], ls="--", lw=1.2, label=f"{name} on the same held-out episodes")
    values = [*baselines.values(), *e["eval/mean_reward"], float(np.percentile(m["rollout/ep_rew_mean"], 10))]
    ax.set_ylim(min(values) - 0.3, max(values) + 0.3)
    ax.set_xlabel("environment steps (releases)")
    ax.set_ylabel("mean reward (= -cost)")
    ax.set_title("Training: reward on held-out sites, e drawn in the training range")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    return plots._save(fig, path)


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
    colours = plots.policy_colours(["analytic", "ppo", "oracle"])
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
    return plots._save(fig, path)


def plot_anatomy(anatomy: pd.DataFrame, path: Path) -> Path:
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
    return plots._save(fig, path)


def plot_convergence(conv: pd.DataFrame, path: Path) -> Path:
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
    return plots._save(fig, path)


# --- the report ---------------------------------------------------------------------------------

def _fmt_goal(g: dict[str, Any]) -> str:
    mc = g["mean_cost"]
    return (f"| {g['label']} | {g['pairs']} | {mc.get('nominal', math.nan):.3f} | {mc['analytic']:.3f} | "
            f"{mc['ppo']:.3f} | {mc['oracle']:.3f} | {g['ppo_minus_analytic']:+.3f} ± {g['ppo_minus_analytic_sem']:.3f} | "
            f"{'yes' if g['beats_analytic'] else 'NO'} | {g['sites_worse_than_analytic_by_2se']} | "
            f"{100 * g['gap_closure']:.0f}% (median site {100 * g['median_site_closure']:.0f}%) |")


def run_benchmark(model_path: str | Path, out_md: Path, config: BenchmarkConfig | None = None,
                  work_dir: Path | None = None, progress: bool = True, timings: dict[str, float] | None = None,
                  command: str = "make demo", started_at: float | None = None) -> dict[str, Any]:
    """Evaluate and write the benchmark report (``out_md`` and PNGs in ``out_md``'s stem folder).

    ``work_dir`` keeps the finished evaluation batches and the oracle's cache (default: beside the
    model), so a rerun or an interrupted run picks up where it stopped; ``started_at`` (a
    ``time.perf_counter()`` value) lets the report state the main job's time end to end.
    """
    cfg = config or load_benchmark_config()
    t_start = time.perf_counter()
    model_path = Path(model_path)
    work_dir = Path(work_dir) if work_dir is not None else model_path.parent / "benchmark"
    fig_dir = out_md.parent / out_md.stem
    fig_dir.mkdir(parents=True, exist_ok=True)
    env_config = load_config(cfg.env_config)
    sites = heldout_sites(env_config, cfg.n_sites)
    pairs = [(lat, lon, cfg.restitution) for lat, lon in sites]
    pairs += [(lat, lon, e) for e in cfg.spread for lat, lon in sites[: cfg.n_spread_sites] if e != cfg.restitution]
    pairs_df = pd.DataFrame(pairs, columns=["lat", "lon", "restitution"])

    ppo = PPOPolicy(model_path, env_config, name="ppo")
    train_cfg = ppo.train_env_config
    oracle = OraclePolicy(env_config, settings=cfg.oracle_settings(), cache_path=work_dir / "oracle_cache.json",
                          progress=progress)
    policies = [NominalPolicy(env_config), AnalyticPolicy(env_config), ppo, oracle]
    frames, summaries = [], []
    for e in dict.fromkeys(p[2] for p in pairs):
        s_e = [(lat, lon) for lat, lon, ee in pairs if ee == e]
        ep, su = evaluate(policies, env_config, s_e, [e], cfg.episodes, cfg.seed, out=work_dir, progress=progress)
        frames.append(ep)
        summaries.append(su)
    episodes = pd.concat(frames, ignore_index=True)
    summary = pd.concat(summaries, ignore_index=True)
    t_eval = time.perf_counter() - t_start

    main_pairs = pairs_df[np.isclose(pairs_df["restitution"], cfg.restitution)]
    spread_pairs = pairs_df[~np.isclose(pairs_df["restitution"], cfg.restitution)]
    g_main = {**goals(episodes, summary, main_pairs), "label": f"e = {cfg.restitution:g}, {len(main_pairs)} sites"}
    g_spread = ({**goals(episodes, summary, spread_pairs),
                 "label": f"e in {{{', '.join(f'{e:g}' for e in cfg.spread if e != cfg.restitution)}}}, "
                          f"{cfg.n_spread_sites} sites"} if len(spread_pairs) else None)
    g_all = {**goals(episodes, summary, pairs_df), "label": "all held-out (site, e)"}
    per_pair = paired_differences(episodes, "ppo", "analytic")

    if cfg.convergence_site == "auto":
        m = summary[np.isclose(summary["restitution"], cfg.restitution)].pivot_table(
            index=["lat", "lon"], columns="policy", values="mean_cost")
        worst = (m["analytic"] - m["oracle"]).idxmax()
        focus = next(i for i, site in enumerate(sites) if site == worst)
    else:
        if not 0 <= cfg.convergence_site < len(sites):
            raise ValueError(f"convergence_site must be 'auto' or in [0, {len(sites)}), got {cfg.convergence_site}")
        focus = cfg.convergence_site
    anatomy = analytic_anatomy(env_config, sites, cfg.restitution)
    grid = learned_policy_grid(ppo, env_config, cfg.restitution)
    conv = oracle_convergence(env_config, sites[focus], cfg.restitution, cfg.convergence_budgets,
                              cfg.episodes, cfg.seed, cfg.oracle_settings())
    run_dir = model_path.parent
    metrics = pd.read_csv(run_dir / "metrics.csv") if (run_dir / "metrics.csv").exists() else pd.DataFrame()
    train_summary = json.loads((run_dir / "training.json").read_text()) if (run_dir / "training.json").exists() else {}
    tcfg = load_train_config(run_dir / "config.yaml") if (run_dir / "config.yaml").exists() else None
    curve_baselines = (eval_curve_baselines(tcfg, {"analytic": AnalyticPolicy(train_cfg), "nominal": NominalPolicy(train_cfg)})
                       if tcfg is not None else {})

    figs = {
        "cost": plots.cost_by_site(summary, fig_dir / "cost_by_site.png"),
        "fig6": plots.fig6_settling_vs_travel(episodes, fig_dir / "fig6_settling_vs_travel.png", cfg.restitution),
        "map": plots.impact_maps(episodes, fig_dir / "impact_map.png", cfg.restitution),
        "zoom": plots.site_zoom(episodes, fig_dir / "site_zoom.png", *sites[focus], cfg.restitution),
        "learnt": plot_learnt(summary, episodes, grid, cfg.restitution, fig_dir / "what_ppo_learnt.png"),
        "anatomy": plot_anatomy(anatomy, fig_dir / "analytic_anatomy.png"),
        "convergence": plot_convergence(conv, fig_dir / "oracle_convergence.png"),
    }
    if len(metrics):
        figs["training"] = plot_training(metrics, curve_baselines, fig_dir / "training.png")
    summary.to_csv(fig_dir / "per_site.csv", index=False)
    anatomy.to_csv(fig_dir / "analytic_anatomy.csv", index=False)
    t_total = time.perf_counter() - t_start
    timings = dict(timings or {})
    if started_at is not None:
        timings["main_total"] = time.perf_counter() - started_at

    result = {"goals": {"main": g_main, "spread": g_spread, "all": g_all}, "training": train_summary,
              "timings_s": {**timings, "benchmark_evaluation": t_eval, "benchmark_total": t_total},
              "config": cfg.model_dump(), "model": str(model_path), "sites": sites, "focus_site": focus}
    (fig_dir / "summary.json").write_text(json.dumps(result, indent=1, default=float))
    out_md.write_text(_report_text(cfg, result, summary, per_pair, anatomy, grid, conv, tcfg, curve_baselines,
                                   metrics, figs, out_md, command, episodes))
    return result


def _rel(path: Path, base: Path) -> str:
    return str(path.relative_to(base)) if path.is_relative_to(base) else str(path)


def _report_text(cfg, result, summary, per_pair, anatomy, grid, conv, tcfg, curve_baselines, metrics, figs,
                 out_md: Path, command: str, episodes: pd.DataFrame) -> str:
    base = out_md.parent
    sites = result["sites"]
    g = result["goals"]
    gm, gs = g["main"], g["spread"]
    tr = result["training"]
    tim = result["timings_s"]
    rot = anatomy[anatomy["body"] == "rotating"]
    rest = anatomy[anatomy["body"] == "at rest"]
    an = summary[summary["policy"] == "analytic"]
    an_main = an[np.isclose(an["restitution"], cfg.restitution)]
    ppo_main = summary[(summary["policy"] == "ppo") & np.isclose(summary["restitution"], cfg.restitution)]
    orc_main = summary[(summary["policy"] == "oracle") & np.isclose(summary["restitution"], cfg.restitution)]
    ratio_ppo = (ppo_main["speed_down_mps"].to_numpy() / an_main["speed_down_mps"].to_numpy())
    ratio_orc = (orc_main["speed_down_mps"].to_numpy() / an_main["speed_down_mps"].to_numpy())
    omega = 2 * math.pi / (19 * 3600)
    g_mean = float(rot["g_n"].mean())
    t_fall = float(np.mean([(-v + math.sqrt(v * v + 2 * 100 * g)) / g for v, g in zip(rot["v_eq11"], rot["g_n"])]))
    lines = []
    w = lines.append
    w("# Benchmark: PPO against the paper's analytic optimum\n")
    w(f"Generated by the main job (`{command}`: `scripts/main.py`, which trains PPO with "
      f"`configs/train/{cfg.train_config}.yaml` and then runs `agents/reports/benchmark.py` with "
      f"`configs/benchmark/nominal.yaml`). Machine: {MACHINE}.\n")
    w("## Set-up\n")
    w(f"* Body: the nominal ellipsoid (1998 SF36 as in the paper: 2:1:1, mean radius 265 m, 3 g/cm^3, 19 h). "
      f"Release from 100 m with the paper's dispersion (10 m and 1 cm/s, 1 sigma per axis); "
      f"reward = -(settling time / 10 min + miss / 10 m), escapes and time-outs -20.")
    w(f"* Held-out sites: {cfg.n_sites} well-spread sites of the environment's held-out split (20% of the 1000 "
      f"lattice sites, never drawn in training), all at e = {cfg.restitution:g}; the first {cfg.n_spread_sites} "
      f"also at e = {', '.join(f'{e:g}' for e in cfg.spread if e != cfg.restitution)}.")
    w(f"* {cfg.episodes} releases per (policy, site, e), seeds {cfg.seed}..{cfg.seed + cfg.episodes - 1}: every "
      f"policy gets the same release errors, so differences are paired (their standard errors are the paired ones).")
    w("* Policies: **nominal** (the mission's 20 cm/s straight down), **analytic** (eq. (11) with the site's local "
      "effective normal gravity, straight down, no offset), **ppo** (this run), **oracle** (per (site, e): CMA-ES "
      f"over the five release parameters on {cfg.oracle_settings().samples} common-random-number releases, "
      f"population {cfg.oracle_settings().population}, {cfg.oracle_settings().iterations} generations, started at "
      "eq. (11); then evaluated on the same fresh releases as the others).")
    if tcfg is not None:
        w(f"* Training: PPO ({tcfg.policy}, net {tcfg.policy_kwargs.net_arch}, {tcfg.n_envs} envs x {tcfg.n_steps} steps "
          f"per update, lr {tcfg.learning_rate}), {tr.get('timesteps', tcfg.n_timesteps):,} releases on the training "
          f"sites with e drawn uniformly in {list(tcfg.env_config().restitution)}, seed {tcfg.seed}; "
          f"{tr.get('wall_time_s', float('nan')) / 60:.1f} min of training "
          f"({tr.get('steps_per_s', float('nan')):.0f} releases/s).")
    w("")
    w("## Goals\n")
    w("| held-out set | (site, e) | nominal | analytic | PPO | oracle | PPO - analytic (paired, ± se) | PPO beats "
      "analytic | sites where PPO is worse by > 2 se | gap closed |")
    w("|---|---|---|---|---|---|---|---|---|---|")
    for gg in (gm, gs, g["all"]):
        if gg is not None:
            w(_fmt_goal(gg))
    w("")
    w("Mean costs are means over the sites of each site's mean cost. *Gap closed* = mean over sites of "
      "(analytic - PPO) / mean over sites of (analytic - oracle); the median of the per-site ratios is given too "
      "(per-site ratios are noisy where the gap is small). The oracle is the optimum of a 128-release sample, "
      "so it is a strong yardstick but not an exact bound: PPO can come out ahead of it at some sites "
      "(closure over 100%).\n")
    if "training" in tim:
        timing = [f"training {tim['training'] / 60:.1f} min (this run)"]
    else:
        timing = [f"training {tr.get('wall_time_s', float('nan')) / 60:.1f} min (an earlier run, reused)"]
    timing.append(f"benchmark evaluation {tim['benchmark_evaluation'] / 60:.1f} min")
    timing.append(f"whole report {tim['benchmark_total'] / 60:.1f} min")
    if "main_total" in tim:
        timing.append(f"**main job end to end {tim['main_total'] / 60:.1f} min**")
    w("Time on this machine: " + ", ".join(timing) + ".\n")
    w(f"![mean cost per site]({_rel(figs['cost'], base)})\n")
    if "training" in figs:
        w("Training curve: the deterministic policy on the held-out sites every evaluation (1024 releases, the same "
          "every time), and the baselines on exactly those releases:\n")
        w(f"![training]({_rel(figs['training'], base)})\n")
    w("## Where eq. (11) goes wrong\n")
    w("Eq. (11) is the speed that minimises the settling time of a marker dropped straight down in constant "
      "gravity normal to a flat, non-rotating surface. Four things separate it from the best release here:\n")
    w(f"1. **The objective.** The formula minimises the settling time alone; the environment charges the miss "
      f"too (10 m cost as much as 10 min). A faster drop hits harder, and with e = {cfg.restitution:g} the "
      "rebounds carry the marker further: at the held-out sites the analytic releases settle in "
      f"{an_main['mean_settling_time'].mean() / 60:.1f} min but rest {an_main['mean_miss'].mean():.1f} m from the "
      f"target on average, {an_main['mean_travel_from_first_impact'].mean():.1f} m of it travelled after the first "
      f"impact. The agent and the oracle drop slower: {np.mean(ratio_ppo):.2f} and {np.mean(ratio_orc):.2f} times "
      "eq. (11)'s speed (mean over the e = "
      f"{cfg.restitution:g} sites) — a little more settling time for much less bouncing travel.")
    r_rest = (rest["v_time_optimal"] / rest["v_eq11"]) if len(rest) else rot["v_time_optimal"] * np.nan
    r_rot = rot["v_time_optimal"] / rot["v_eq11"]
    dev = float(max(np.abs(r_rest - 1).max() if len(rest) else 0.0, np.abs(r_rot - 1).max()))
    t_gain = float((rot["t_sim_eq11"] - rot["t_sim_optimal"]).max())
    verdict = ("so on its own objective the formula is as good as exact here" if dev < 0.02 else
               "so even on its own objective the formula is off")
    w(f"2. **Gravity falls off over the drop.** The release point is 100 m above a body of mean radius 265 m, "
      "where gravity is roughly (265/365)^2 = 0.53 of its surface value. Yet for the settling time alone "
      "(noise-free, the formula's own objective) the simulated optimum speed is within "
      f"{100 * dev:.1f}% of eq. (11) at every held-out site (mean ratio {r_rest.mean():.3f} on the ellipsoid "
      f"at rest, {r_rot.mean():.3f} on the rotating body), and using it instead of eq. (11) saves at most "
      f"{t_gain:.2g} s of the {rot['t_sim_eq11'].mean():.0f} s settling time; eq. (12) predicts {rot['t_eq12'].mean() / 60:.2f} min where "
      f"the simulation gives {rot['t_sim_eq11'].mean() / 60:.2f} min — {verdict}. The slower fall high up and "
      "the minimum's flatness (the settling time changes to second order with the speed) leave little to gain "
      "from the speed alone on this count; the objective (1.) is what moves the optimum.")
    w(f"3. **Rotation.** In the body frame the falling marker feels the Coriolis acceleration -2 omega x v "
      f"(omega = 2 pi / 19 h = {omega:.2e} rad/s) besides the centrifugal one. Falling for ~{t_fall:.0f} s it "
      f"gains an eastward (downstream) velocity of about 2 omega h = {200 * omega * 100:.1f} cm/s at the equator "
      f"and drifts about omega h T = {omega * 100 * t_fall:.1f} m east before the first impact (less at high "
      "latitudes). The model's impacts are frictionless, so that tangential velocity survives every bounce: "
      "the noise-free eq. (11) release on the rotating body first lands "
      f"{np.hypot(rot['first_east_m'], rot['first_north_m']).mean():.1f} m from the target and comes to rest "
      f"{np.hypot(rot['rest_east_m'], rot['rest_north_m']).mean():.1f} m away on average (mean east component of "
      f"the rest point {rot['rest_east_m'].mean():+.1f} m); on the same ellipsoid at rest it lands "
      f"{np.hypot(rest['first_east_m'], rest['first_north_m']).mean():.2f} m and rests "
      f"{np.hypot(rest['rest_east_m'], rest['rest_north_m']).mean():.1f} m away (mean east component "
      f"{rest['rest_east_m'].mean():+.1f} m). With the release noise the eq. (11) markers come to rest "
      f"{an_main['mean_miss'].mean():.1f} m from the target on average (the 10 m position errors alone would "
      "give about 12.5 m).")
    tilted = rest[rest["slope_deg"] > 2.0]
    cosines = ((tilted["rest_east_m"] * tilted["downhill_east"] + tilted["rest_north_m"] * tilted["downhill_north"])
               / (np.hypot(tilted["rest_east_m"], tilted["rest_north_m"])
                  * np.hypot(tilted["downhill_east"], tilted["downhill_north"]) + 1e-300))
    w(f"4. **Slope.** Where the normal is tilted from the local vertical (up to {rot['slope_deg'].max():.0f} deg at "
      "these sites), a drop along the normal rebounds downhill — on an ellipsoid away from the ends of the long axis "
      "toward its waist, as the paper notes. On the body at rest that is all the drift there is: at the "
      f"{len(tilted)} sites steeper than 2 deg the rest point lies downhill of the target (mean cosine between "
      f"its direction and the downhill direction {cosines.mean():+.2f}).\n")
    w(f"![anatomy of the analytic release]({_rel(figs['anatomy'], base)})\n")
    w("## What the agent learnt\n")
    g_speed = grid["speed_down_mps"] / grid["v_eq11"]
    first = episodes[np.isclose(episodes["restitution"], cfg.restitution)].groupby("policy")["first_impact_east_m"]
    orc_first, ppo_first = first.get_group("oracle"), first.get_group("ppo")
    ppo_rest = np.hypot(grid["rest_east_m"], grid["rest_north_m"])
    an_rest = np.hypot(grid["analytic_rest_east_m"], grid["analytic_rest_north_m"])
    equator = grid["lat"].abs() <= 20
    w(f"* **Slower drops.** Over the whole body at e = {cfg.restitution:g} PPO releases at {g_speed.min():.2f}-"
      f"{g_speed.max():.2f} times eq. (11)'s speed (median {g_speed.median():.2f}); across e (right panel) "
      "its ratio follows the oracle's: the lower e, the further below eq. (11), where the formula's speed is "
      "largest.")
    w(f"* **An upstream velocity against the rotation's drift.** At {100 * (grid['velocity_east_mps'] < 0).mean():.0f}% "
      "of the grid sites it releases with a westward (upstream) lateral velocity — "
      f"{-100 * grid.loc[equator, 'velocity_east_mps'].mean():.1f} cm/s on average within 20 deg of the equator, "
      f"against the ~{200 * omega * 100:.1f} cm/s eastward velocity the fall adds there — and offsets the release "
      f"point (median |offset| {np.hypot(grid['offset_east_m'], grid['offset_north_m']).median():.1f} m) so that "
      "the first impact still falls near the target. Without noise its markers come to rest a median "
      f"{ppo_rest.median():.1f} m from the target, the eq. (11) markers {an_rest.median():.1f} m. The bottom "
      "panels show the same with noise, per held-out site (means of 500 releases): eq. (11)'s marker lands a "
      "little east of the target and keeps bouncing east; PPO's and the oracle's come to rest near the "
      f"target. The oracle gets there another way at some sites — its mean first impact is "
      f"{orc_first.mean():+.1f} m east of the target (PPO's {ppo_first.mean():+.1f} m), with a mean westward "
      f"release velocity of {-100 * orc_main['velocity_east_mps'].mean():.1f} cm/s (PPO's "
      f"{-100 * ppo_main['velocity_east_mps'].mean():.1f} cm/s) that carries it back: offset and lateral velocity "
      "trade against each other, so the optimum is a valley rather than a point.\n")
    w(f"![what PPO learnt]({_rel(figs['learnt'], base)})\n")
    w(f"![rest points at one site]({_rel(figs['zoom'], base)})\n")
    w(f"The paper's Fig. 6 and Fig. 4 for the same releases (e = {cfg.restitution:g}):\n")
    w(f"![Fig. 6]({_rel(figs['fig6'], base)})\n")
    w(f"![Fig. 4]({_rel(figs['map'], base)})\n")
    w("## How good is the oracle?\n")
    o = cfg.oracle_settings()
    w(f"The oracle's cost on fresh releases against its search budget at one site, "
      f"({sites[result['focus_site']][0]:.1f}, {sites[result['focus_site']][1]:.1f}) at e = {cfg.restitution:g}"
      f"{', the held-out site where eq. (11) loses most' if cfg.convergence_site == 'auto' else ''} "
      f"(gain over eq. (11), paired; the benchmark uses {o.samples} x {o.iterations}):\n")
    w("| samples x generations | releases simulated | search time (s) | cost on its sample | cost on fresh releases | gain over eq. (11) |")
    w("|---|---|---|---|---|---|")
    for r in conv.itertuples(index=False):
        w(f"| {r.samples} x {r.iterations} | {r.simulated:,} | {r.wall_s:.1f} | {r.sample_cost:.3f} | "
          f"{r.fresh_cost:.3f} ± {r.fresh_sem:.3f} | {r.gain_over_analytic:.3f} ± {r.gain_sem:.3f} |")
    w("")
    w(f"![oracle convergence]({_rel(figs['convergence'], base)})\n")
    w("## Per site\n")
    w("PPO - analytic, paired by release (negative: PPO better):\n")
    w("| lat | lon | e | PPO - analytic | se |")
    w("|---|---|---|---|---|")
    for r in per_pair.itertuples(index=False):
        w(f"| {r.lat:.1f} | {r.lon:.1f} | {r.restitution:g} | {r.diff:+.3f} | {r.sem:.3f} |")
    w("")
    order = {p: i for i, p in enumerate(POLICY_ORDER)}
    s = summary.assign(_o=summary["policy"].map(order)).sort_values(["restitution", "lat", "lon", "_o"])
    w(markdown_table(s.drop(columns="_o")))
    w(f"The same as CSV: [{_rel(Path(figs['cost']).parent / 'per_site.csv', base)}]"
      f"({_rel(Path(figs['cost']).parent / 'per_site.csv', base)}); all numbers of this report: "
      f"[summary.json]({_rel(Path(figs['cost']).parent / 'summary.json', base)}).\n")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Write reports/benchmark.md for a trained PPO model")
    ap.add_argument("--model", type=Path, required=True, help="PPO model .zip (from tmgym-train)")
    ap.add_argument("--config", default="nominal", help="configs/benchmark name or YAML")
    ap.add_argument("--out", type=Path, default=Path("reports/benchmark.md"))
    ap.add_argument("--work-dir", type=Path, default=None,
                    help="where finished batches and the oracle cache are kept (default: beside the model)")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    try:
        cfg = load_benchmark_config(args.config)
        result = run_benchmark(args.model, args.out, cfg, work_dir=args.work_dir, progress=not args.no_progress,
                               command=f"python -m agents.reports.benchmark --model {args.model}")
    except (ValueError, FileNotFoundError) as exc:
        print(f"benchmark: error: {exc}")
        return 2
    print(json.dumps(result["goals"], indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
