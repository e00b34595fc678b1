"""What the benchmark runs and measures: the policies on held-out sites, and why eq. (11) falls short.

On well-spread sites of the evaluation environment's held-out split it evaluates the trained PPO agent,
the paper's eq. (11), the mission's nominal release and the per-site oracle side by side, with the same
release noise for every policy (common random numbers), and the issue's goals on them: PPO beats
eq. (11), is nowhere worse by more than two standard errors of the paired difference, and closes a share
of the gap to the oracle. It then takes eq. (11) apart (its own objective, the falling-off gravity, the
rotation, the slope), maps what the agent learnt over the body, measures the oracle against its search
budget, and checks what the model's recorded training config says about the evaluation sites.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from tmgym import analytic
from tmgym.bodies import Ellipsoid
from tmgym.bodies.base import direction_of
from tmgym.envs.config import TMReleaseConfig, load_config
from tmgym.envs.core import ReleaseCore, make_body
from tmgym.envs.release import release_for_action
from tmgym.envs.site_pool import checked_layout

from ..evaluate import evaluate
from ..evaluation import heldout_sites, run_site_episodes
from ..policies import AnalyticPolicy, NominalPolicy, OraclePolicy, OracleSettings
from ..policies.ppo import RUN_CONFIG_FILE, PPOPolicy, run_folder
from ..train_config import TrainConfig, load_train_config
from .config import POLICY_ORDER, BenchmarkConfig

#: two sites closer than this (rad, between directions from the centre of mass) are the same site; the
#: lattices' neighbours lie degrees apart, so this only absorbs rounding of the same direction
SAME_SITE_RAD = 1e-6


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
        "sites_ppo_beyond_oracle": int((gain > gap).sum()),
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
    and Coriolis accelerations. Only an ellipsoid has a variant at rest here.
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
                "t_sim_eq11": float(out.info["settling_time_s"][0]),
                "t_sim_optimal": sol.sample_cost * cfg.reward.time_scale_s,
                "first_east_m": float(first @ ep.sites.east[0]), "first_north_m": float(first @ ep.sites.north[0]),
                "rest_east_m": float(rest @ ep.sites.east[0]), "rest_north_m": float(rest @ ep.sites.north[0]),
                "downhill_east": float(ep.sites.gravity_enu[0, 0]), "downhill_north": float(ep.sites.gravity_enu[0, 1]),
            })
    return pd.DataFrame(rows)


def learned_policy_grid(policy: Any, env_config: TMReleaseConfig, restitution: float, n_lat: int = 17,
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


def eval_curve_baselines(train_cfg: TrainConfig, policies: dict[str, Any]) -> dict[str, float]:
    """Mean reward of baseline policies on exactly the held-out episodes of the training's EvalCallback."""
    from tmgym.envs.sb3 import TMReleaseSB3VecEnv

    ev = train_cfg.eval
    env = TMReleaseSB3VecEnv(num_envs=ev.n_envs, config=train_cfg.env_config(split=ev.split))
    steps = eval_curve_steps(train_cfg)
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


def eval_curve_steps(train_cfg: TrainConfig) -> int:
    """Vector steps of one training evaluation: n_eval_episodes rounded up to whole batches of n_envs."""
    return -(-train_cfg.eval.n_eval_episodes // train_cfg.eval.n_envs)


# --- the model's training against the evaluation ------------------------------------------------

@dataclass(frozen=True)
class TrainingProvenance:
    """What the model's recorded training config says about the evaluation's body, sites and restitutions.

    ``known`` is False when no training config lies beside the model: then nothing else is known.
    """

    known: bool
    same_body: bool | None = None
    train_body: str = ""
    split: str | None = None
    n_training_sites: int = 0
    eval_sites_in_training: int = 0
    nearest_training_site_deg: float = math.nan
    restitution_range: tuple[float, float] | None = None


def training_provenance(model_path: Path, eval_config: TMReleaseConfig,
                        sites: list[tuple[float, float]]) -> TrainingProvenance:
    """Compare the training config recorded beside ``model_path`` with the evaluation's body and sites.

    The training sites are those of the recorded config's site pool and split (directions from the
    centre of mass, body-free); an evaluation site counts as drawn in training when one lies within
    :data:`SAME_SITE_RAD` of it, and only when the bodies are the same.
    """
    folder = run_folder(Path(model_path))
    if folder is None:
        return TrainingProvenance(known=False)
    train_cfg = load_train_config(folder / RUN_CONFIG_FILE).env_config()
    train_body, eval_body = make_body(train_cfg.body), make_body(eval_config.body)
    same_body = repr(train_body) == repr(eval_body)
    layout, _, _, active = checked_layout(train_cfg)
    trained = direction_of(layout.lat_deg[active], layout.lon_deg[active]).reshape(-1, 3)
    lat, lon = np.array(sites, dtype=float).reshape(-1, 2).T
    evaluated = direction_of(lat, lon).reshape(-1, 3)
    chords = cKDTree(trained).query(evaluated)[0]
    angles = 2.0 * np.arcsin(np.minimum(chords / 2.0, 1.0))  # exact near 0, unlike arccos of a dot product
    return TrainingProvenance(
        known=True, same_body=same_body, train_body=repr(train_body), split=train_cfg.split,
        n_training_sites=int(active.size),
        eval_sites_in_training=int((angles < SAME_SITE_RAD).sum()) if same_body else 0,
        nearest_training_site_deg=float(np.degrees(angles.min())), restitution_range=tuple(train_cfg.restitution))


# --- the whole measurement ----------------------------------------------------------------------

@dataclass
class TrainingRecord:
    """What the training run beside the model recorded (each part empty when the file is missing)."""

    summary: dict[str, Any] = field(default_factory=dict)  # training.json
    config: TrainConfig | None = None  # config.yaml
    metrics: pd.DataFrame = field(default_factory=pd.DataFrame)  # metrics.csv
    curve_baselines: dict[str, float] = field(default_factory=dict)  # baselines on the training's eval episodes


@dataclass
class Measurements:
    """Everything the benchmark measured; the figures and the text are drawn from this alone."""

    config: BenchmarkConfig
    env_config: TMReleaseConfig
    sites: list[tuple[float, float]]
    pairs: pd.DataFrame  # (lat, lon, restitution) evaluated
    episodes: pd.DataFrame  # one row per release
    summary: pd.DataFrame  # one row per (policy, site, restitution)
    goals: dict[str, dict[str, Any] | None]  # "main", "spread", "all"
    per_pair: pd.DataFrame  # PPO - analytic per (site, e), paired
    focus: int  # index into sites of the oracle study and the close-up
    anatomy: pd.DataFrame
    grid: pd.DataFrame
    convergence: pd.DataFrame
    training: TrainingRecord
    provenance: TrainingProvenance
    nominal_speed_mps: float  # the mission's nominal release, straight down ...
    nominal_altitude_m: float  # ... from this altitude
    altitude_m: float  # the release altitude eq. (11) is evaluated for
    n_free_parameters: int  # release parameters the environment leaves free (what the oracle searches)
    evaluation_wall_s: float


def _sites(n: int) -> str:
    return f"{n} site{'s' if n != 1 else ''}"


def _focus_site(cfg: BenchmarkConfig, summary: pd.DataFrame, sites: list[tuple[float, float]]) -> int:
    if cfg.convergence_site != "auto":
        if not 0 <= cfg.convergence_site < len(sites):
            raise ValueError(f"convergence_site must be 'auto' or in [0, {len(sites)}), got {cfg.convergence_site}")
        return cfg.convergence_site
    m = summary[np.isclose(summary["restitution"], cfg.restitution)].pivot_table(
        index=["lat", "lon"], columns="policy", values="mean_cost")
    worst = (m["analytic"] - m["oracle"]).idxmax()
    return next(i for i, site in enumerate(sites) if site == worst)


def _training_record(run_dir: Path, train_env: TMReleaseConfig) -> TrainingRecord:
    rec = TrainingRecord()
    if (run_dir / "metrics.csv").exists():
        rec.metrics = pd.read_csv(run_dir / "metrics.csv")
    if (run_dir / "training.json").exists():
        rec.summary = json.loads((run_dir / "training.json").read_text())
    if (run_dir / RUN_CONFIG_FILE).exists():
        rec.config = load_train_config(run_dir / RUN_CONFIG_FILE)
        rec.curve_baselines = eval_curve_baselines(
            rec.config, {"analytic": AnalyticPolicy(train_env), "nominal": NominalPolicy(train_env)})
    return rec


def measure(model_path: str | Path, cfg: BenchmarkConfig, work_dir: Path, progress: bool = True) -> Measurements:
    """Run every experiment of the benchmark for the PPO model at ``model_path``.

    ``work_dir`` keeps the finished evaluation batches and the oracle's cache, so a rerun or an
    interrupted run picks up where it stopped.
    """
    t_start = time.perf_counter()
    model_path = Path(model_path)
    env_config = load_config(cfg.env_config)
    sites = heldout_sites(env_config, cfg.n_sites)
    pairs = [(lat, lon, cfg.restitution) for lat, lon in sites]
    pairs += [(lat, lon, e) for e in cfg.spread_restitutions for lat, lon in sites[: cfg.n_spread_sites]]
    pairs_df = pd.DataFrame(pairs, columns=["lat", "lon", "restitution"])

    ppo = PPOPolicy(model_path, env_config, name="ppo")
    oracle = OraclePolicy(env_config, settings=cfg.oracle_settings(), cache_path=work_dir / "oracle_cache.json",
                          progress=progress)
    nominal, analytic_policy = NominalPolicy(env_config), AnalyticPolicy(env_config)
    policies = [nominal, analytic_policy, ppo, oracle]
    frames, summaries = [], []
    for e in dict.fromkeys(p[2] for p in pairs):
        s_e = [(lat, lon) for lat, lon, ee in pairs if ee == e]
        ep, su = evaluate(policies, env_config, s_e, [e], cfg.episodes, cfg.seed, out=work_dir, progress=progress)
        frames.append(ep)
        summaries.append(su)
    episodes = pd.concat(frames, ignore_index=True)
    summary = pd.concat(summaries, ignore_index=True)
    wall = time.perf_counter() - t_start

    main = pairs_df[np.isclose(pairs_df["restitution"], cfg.restitution)]
    spread = pairs_df[~np.isclose(pairs_df["restitution"], cfg.restitution)]
    n_spread_sites = len(spread[["lat", "lon"]].drop_duplicates())
    spread_es = ", ".join(f"{e:g}" for e in cfg.spread_restitutions)
    g = {"main": {**goals(episodes, summary, main), "label": f"e = {cfg.restitution:g}, {_sites(len(main))}"},
         "spread": ({**goals(episodes, summary, spread), "label": f"e in {{{spread_es}}}, {_sites(n_spread_sites)}"}
                    if len(spread) else None),
         "all": {**goals(episodes, summary, pairs_df), "label": "all held-out (site, e)"}}
    focus = _focus_site(cfg, summary, sites)
    return Measurements(
        config=cfg, env_config=env_config, sites=sites, pairs=pairs_df, episodes=episodes, summary=summary,
        goals=g, per_pair=paired_differences(episodes, "ppo", "analytic"), focus=focus,
        anatomy=analytic_anatomy(env_config, sites, cfg.restitution),
        grid=learned_policy_grid(ppo, env_config, cfg.restitution),
        convergence=oracle_convergence(env_config, sites[focus], cfg.restitution, cfg.convergence_budgets,
                                       cfg.episodes, cfg.seed, cfg.oracle_settings()),
        training=_training_record(model_path.parent, ppo.train_env_config),
        provenance=training_provenance(model_path, env_config, sites),
        nominal_speed_mps=float(nominal.speed_mps), nominal_altitude_m=float(nominal.altitude_m),
        altitude_m=float(analytic_policy.altitude_m), n_free_parameters=analytic_policy.action_dim,
        evaluation_wall_s=wall)
