"""The benchmark report's Markdown, written from the measurements and the configs alone.

Every number comes from the benchmark config, the environment config, the body or what was measured;
every conclusion is chosen by a rule on the measured numbers, written here before any is measured (the
``*_phrase`` functions and the tolerances below), and the rule is named beside the verdict where a
reader needs it. A sentence that cannot be checked from what was measured says what is known instead.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tmgym.bodies import Ellipsoid
from tmgym.bodies.base import Body
from tmgym.envs.config import NoiseConfig, TMReleaseConfig
from tmgym.envs.core import make_body
from tmgym.envs.site_pool import pool_layout
from tmgym.version_info import machine_description, version_line

from ..evaluate import markdown_table
from .config import POLICY_ORDER
from .experiments import Measurements, TrainingProvenance, eval_curve_steps

#: a speed ratio within this of 1 is "about eq. (11)'s speed"; also the bound under which the simulated
#: time-optimal speed counts as "as good as exact" (the settling time is flat to second order there)
SPEED_TOLERANCE = 0.02
#: sites steeper than this (deg) enter the slope check: flatter ones have no downhill direction to speak of
SLOPE_CHECK_DEG = 2.0
#: a mean cosine above this between the rest point's direction and the downhill direction is "downhill"
DOWNHILL_COSINE = 0.5
#: an east component of the mean rest point beyond this (m) is a drift; smaller ones are rounding
DRIFT_M = 0.5
#: seeded Monte Carlo sample of the miss from the position errors alone (a non-Gaussian dispersion)
_MISS_SAMPLE = 200_000


# --- the rules ----------------------------------------------------------------------------------

def speed_phrase(ratio: float) -> str:
    """How a release speed compares with eq. (11)'s, given their ratio (rule: :data:`SPEED_TOLERANCE`)."""
    if ratio < 1.0 - SPEED_TOLERANCE:
        return "slower than eq. (11)"
    if ratio > 1.0 + SPEED_TOLERANCE:
        return "faster than eq. (11)"
    return "at about eq. (11)'s speed"


def tradeoff_phrase(settling_s: float, settling_ref_s: float, travel_m: float, travel_ref_m: float) -> str:
    """What a policy trades against eq. (11): settling time against travel after the first impact."""
    dt, dx = settling_s - settling_ref_s, travel_m - travel_ref_m
    return (f"{abs(dt) / 60:.1f} min {'more' if dt > 0 else 'less'} settling time for {abs(dx):.1f} m "
            f"{'less' if dx < 0 else 'more'} travel after the first impact ({settling_s / 60:.1f} min and "
            f"{travel_m:.1f} m against {settling_ref_s / 60:.1f} min and {travel_ref_m:.1f} m)")


def formula_verdict(max_deviation: float) -> str:
    """Whether eq. (11) is exact on its own objective (rule: simulated optimum within :data:`SPEED_TOLERANCE`)."""
    if max_deviation < SPEED_TOLERANCE:
        return "so on its own objective the formula is as good as exact here"
    return "so even on its own objective the formula is off"


def optimum_mover_phrase(max_deviation: float, oracle_ratio: float) -> str:
    """What moves the best speed away from eq. (11): its own objective's optimum, or the environment's cost."""
    if max_deviation >= SPEED_TOLERANCE:
        return (f"the falling-off gravity and the slope move the time-optimal speed by up to "
                f"{100 * max_deviation:.1f}% on their own")
    if abs(oracle_ratio - 1.0) > SPEED_TOLERANCE:
        return (f"the speed's own optimum barely moves on this count; the objective (1.) is what moves it (the "
                f"oracle drops at {oracle_ratio:.2f} times eq. (11)'s speed)")
    return f"neither this nor the objective moves the best speed much (the oracle drops at {oracle_ratio:.2f} times)"


def drift_phrase(east_rotating_m: float, east_at_rest_m: float | None) -> str:
    """Which way the rotation moves the eq. (11) rest point (rule: more than :data:`DRIFT_M` east or west)."""
    shift = east_rotating_m - (0.0 if east_at_rest_m is None else east_at_rest_m)
    if shift > DRIFT_M:
        return f"the rotation moves the rest point {shift:.1f} m east"
    if shift < -DRIFT_M:
        return f"the rotation moves the rest point {-shift:.1f} m west"
    return f"the rotation moves the rest point less than {DRIFT_M:g} m east or west"


def downhill_phrase(mean_cosine: float, n_sites: int) -> str:
    """Whether rest points lie downhill of the target (rule: mean cosine above :data:`DOWNHILL_COSINE`)."""
    if n_sites == 0:
        return f"no site here is steeper than {SLOPE_CHECK_DEG:g} deg, so the slope's share cannot be seen"
    where = ("lies downhill of the target" if mean_cosine > DOWNHILL_COSINE else
             "tends downhill of the target" if mean_cosine > 0.0 else "does not lie downhill of the target")
    return (f"at the {n_sites} sites steeper than {SLOPE_CHECK_DEG:g} deg the rest point {where} (mean cosine "
            f"between its direction and the downhill direction {mean_cosine:+.2f})")


def trend_phrase(restitutions: list[float], ppo_ratio: list[float], oracle_ratio: list[float]) -> str:
    """How PPO's speed ratio to eq. (11) changes with e, against the oracle's (sign of a least-squares slope)."""
    if len(restitutions) < 2:
        return "only one e was evaluated, so no trend with e is measured"
    s_ppo = float(np.polyfit(restitutions, ppo_ratio, 1)[0])
    s_orc = float(np.polyfit(restitutions, oracle_ratio, 1)[0])
    values = ", ".join(f"e = {e:g}: {p:.2f} (oracle {o:.2f})" for e, p, o in zip(restitutions, ppo_ratio,
                                                                                 oracle_ratio))
    way = "the lower e, the lower its ratio" if s_ppo > 0 else "the lower e, the higher its ratio"
    follows = "as the oracle's does" if s_ppo * s_orc > 0 else "unlike the oracle's"
    return f"{way}, {follows} ({values})"


def lateral_phrase(share_upstream: float, upstream: str) -> str:
    """The heading of the lateral-velocity finding (rule: most grid sites release against the drift)."""
    if share_upstream > 0.5:
        article = "An" if upstream[0] in "aeiou" else "A"
        return f"**{article} {upstream} (upstream) velocity against the rotation's drift.**"
    return "**Lateral velocity.**"


def closer_phrase(policy_m: float, reference_m: float) -> str:
    """Whether a policy's markers rest nearer the target than eq. (11)'s (means of per-site mean rest points)."""
    return "nearer the target than" if policy_m < reference_m else "no nearer the target than"


def provenance_phrase(p: TrainingProvenance, restitutions: list[float]) -> str:
    """What the model's recorded training says about the evaluation sites and restitutions."""
    if not p.known:
        return ("whether the model was trained on them is not known: no training config lies beside the model")
    if not p.same_body:
        return f"the model was trained on another body ({p.train_body}), so on this body none was trained on"
    if p.eval_sites_in_training:
        sites = f"**{p.eval_sites_in_training} of them are among the model's {p.n_training_sites} training sites**"
    else:
        sites = (f"none of them among the {p.n_training_sites} sites of the model's recorded training split "
                 f"({p.split!r}; the nearest lies {p.nearest_training_site_deg:.1f} deg away)")
    lo, hi = p.restitution_range
    outside = [e for e in restitutions if not lo <= e <= hi]
    e_text = (f"every evaluated e inside its training range [{lo:g}, {hi:g}]" if not outside else
              f"e = {', '.join(f'{e:g}' for e in outside)} outside its training range [{lo:g}, {hi:g}]")
    return f"{sites}; {e_text}"


# --- facts from the configs ---------------------------------------------------------------------

def body_text(body: Body) -> str:
    """The body as a reader needs it: shape, mean radius, density, spin."""
    if isinstance(body, Ellipsoid):
        axes = np.asarray(body.semi_axes, dtype=float)
        ratio = ":".join(f"{r:.3g}" for r in axes / axes.min())
        shape = f"an ellipsoid of semi-axes {' x '.join(f'{a:.1f}' for a in axes)} m ({ratio})"
    else:
        shape = f"{type(body).__name__} {getattr(body, 'name', '')}".strip()
    spin = ("not rotating" if body.omega == 0.0 else
            f"rotation period {body.rotation_period / 3600:.3g} h" + (" (retrograde)" if body.retrograde else ""))
    return f"{shape}, mean radius {body.mean_radius:.0f} m, {body.density / 1000:.3g} g/cm^3, {spin}"


def position_miss_m(noise: NoiseConfig) -> float:
    """The mean miss the release's horizontal position errors alone give (a marker resting below its release)."""
    if not noise.enabled:
        return 0.0
    if noise.distribution == "gaussian":
        return noise.position_std_m * math.sqrt(math.pi / 2.0)  # the mean of a Rayleigh distribution
    half = math.sqrt(3.0) * noise.position_std_m  # uniform with the same standard deviation
    xy = np.random.default_rng(0).uniform(-half, half, size=(_MISS_SAMPLE, 2))
    return float(np.hypot(xy[:, 0], xy[:, 1]).mean())


def _sites_text(env_config: TMReleaseConfig) -> str:
    layout = pool_layout(env_config)
    s = env_config.sites
    return f"{100 * layout.holdout_fraction:.0f}% of the {len(layout)} {s.kind} sites"


def _noise_text(noise: NoiseConfig) -> str:
    if not noise.enabled:
        return "no release noise"
    return (f"{noise.distribution} release noise of {noise.position_std_m:g} m and "
            f"{100 * noise.velocity_std_mps:g} cm/s (1 sigma per axis)")


def _reward_text(env_config: TMReleaseConfig) -> str:
    r = env_config.reward
    return (f"reward = -({r.time_weight:g} x settling time / {r.time_scale_s / 60:g} min + {r.miss_weight:g} x miss / "
            f"{r.miss_scale_m:g} m); escapes -{r.escape_penalty:g}, time-outs -{r.timeout_penalty:g}")


# --- the sections -------------------------------------------------------------------------------

def _rel(path: Path, base: Path) -> str:
    return str(path.relative_to(base)) if path.is_relative_to(base) else str(path)


def _fmt_goal(g: dict[str, Any]) -> str:
    mc = g["mean_cost"]
    closed = (f"{100 * g['gap_closure']:.0f}% (median site {100 * g['median_site_closure']:.0f}%)"
              if math.isfinite(g["gap_closure"]) else "none to close: the oracle is no better than eq. (11) here")
    return (f"| {g['label']} | {g['pairs']} | {mc.get('nominal', math.nan):.3f} | {mc['analytic']:.3f} | "
            f"{mc['ppo']:.3f} | {mc['oracle']:.3f} | "
            f"{g['ppo_minus_analytic']:+.3f} ± {g['ppo_minus_analytic_sem']:.3f} | "
            f"{'yes' if g['beats_analytic'] else 'NO'} | {g['sites_worse_than_analytic_by_2se']} | {closed} |")


def _policy_rows(m: Measurements, policy: str) -> pd.DataFrame:
    s = m.summary
    return s[(s["policy"] == policy) & np.isclose(s["restitution"], m.config.restitution)].sort_values(["lat", "lon"])


def setup_section(m: Measurements, body: Body, command: str, config_name: str) -> list[str]:
    """Title, provenance and set-up: the body, release, reward, sites, policies and training."""
    cfg, env, t = m.config, m.env_config, m.training
    o = cfg.oracle_settings()
    restitutions = [cfg.restitution, *cfg.spread_restitutions]
    lines = ["# Benchmark: PPO against the paper's analytic optimum\n",
             f"Generated by `{command}` with benchmark config {config_name}. {version_line()} "
             f"Machine: {machine_description()}.\n", "## Set-up\n",
             f"* Body: `{env.body if isinstance(env.body, str) else 'given in the config'}`, {body_text(body)}. "
             f"Release from {m.altitude_m:g} m with {_noise_text(env.noise)}; {_reward_text(env)}.",
             f"* Held-out sites: {cfg.n_sites} well-spread sites of the environment's held-out split "
             f"({_sites_text(env)}); {provenance_phrase(m.provenance, restitutions)}. All at e = {cfg.restitution:g}"
             + (f"; the first {cfg.n_spread_sites} also at e = {', '.join(f'{e:g}' for e in cfg.spread_restitutions)}."
                if cfg.spread_restitutions and cfg.n_spread_sites else "."),
             f"* {cfg.episodes} releases per (policy, site, e), seeds {cfg.seed}..{cfg.seed + cfg.episodes - 1}: every "
             "policy gets the same release errors, so differences are paired (their standard errors are the paired "
             "ones).",
             f"* Policies: **nominal** ({100 * m.nominal_speed_mps:g} cm/s straight down from "
             f"{m.nominal_altitude_m:g} m), **analytic** (eq. (11) with the site's local effective normal gravity, "
             f"straight down, no offset), **ppo** (the model evaluated), **oracle** (per (site, e): CMA-ES over the "
             f"{m.n_free_parameters} free release parameters on {o.samples} common-random-number releases, population "
             f"{o.population}, {o.iterations} generations, started at eq. (11); then evaluated on the same fresh "
             "releases as the others)."]
    if t.config is not None:
        tc, tr = t.config, t.summary
        lines.append(
            f"* Training: PPO ({tc.policy}, net {tc.policy_kwargs.net_arch}, {tc.n_envs} envs x {tc.n_steps} steps "
            f"per update, lr {tc.learning_rate}), {tr.get('timesteps', tc.n_timesteps):,} releases on the "
            f"{tc.env_config().split!r} split with e drawn uniformly in {list(tc.env_config().restitution)}, seed "
            f"{tc.seed}; {tr.get('wall_time_s', math.nan) / 60:.1f} min of training "
            f"({tr.get('steps_per_s', math.nan):.0f} releases/s).")
    else:
        lines.append("* Training: no training config lies beside the model, so how it was trained is not known.")
    lines.append("")
    return lines


def goals_section(m: Measurements, figs: dict[str, Path], base: Path, timings: dict[str, float]) -> list[str]:
    """The goals table, its rules, the timing and the cost and training figures."""
    o = m.config.oracle_settings()
    lines = ["## Goals\n",
             "| held-out set | (site, e) | nominal | analytic | PPO | oracle | PPO - analytic (paired, ± se) | PPO "
             "beats analytic | sites where PPO is worse by > 2 se | gap closed |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    lines += [_fmt_goal(g) for g in (m.goals["main"], m.goals["spread"], m.goals["all"]) if g is not None]
    beyond = m.goals["all"]["sites_ppo_beyond_oracle"]
    lines += ["",
              "Mean costs are means over the sites of each site's mean cost. *PPO beats analytic*: yes when the mean "
              "paired difference plus two of its standard errors is below 0. *Gap closed* = mean over sites of "
              "(analytic - PPO) / mean over sites of (analytic - oracle); the median of the per-site ratios is given "
              "too (per-site ratios are noisy where the gap is small). The oracle is the optimum of a "
              f"{o.samples}-release sample, so it is a strong yardstick but not an exact bound: "
              + (f"PPO comes out ahead of it at {beyond} of the {m.goals['all']['pairs']} (site, e) here.\n" if beyond
                 else "PPO could come out ahead of it, and does at none of the (site, e) here.\n")]
    if "training" in timings:
        timing = [f"training {timings['training'] / 60:.1f} min (this run)"]
    else:
        timing = [f"training {m.training.summary.get('wall_time_s', math.nan) / 60:.1f} min (an earlier run, reused)"]
    timing.append(f"benchmark evaluation {timings['benchmark_evaluation'] / 60:.1f} min")
    timing.append(f"whole report {timings['benchmark_total'] / 60:.1f} min")
    if "main_total" in timings:
        timing.append(f"**main job end to end {timings['main_total'] / 60:.1f} min**")
    lines += ["Time on this machine: " + ", ".join(timing) + ".\n",
              f"![mean cost per site]({_rel(figs['cost'], base)})\n"]
    if "training" in figs and m.training.config is not None:
        ev = m.training.config.eval
        lines += [f"Training curve: the deterministic policy on the {ev.split!r} split every evaluation "
                  f"({eval_curve_steps(m.training.config) * ev.n_envs} releases, the same every time), and the "
                  "baselines on exactly those releases:\n", f"![training]({_rel(figs['training'], base)})\n"]
    return lines


def anatomy_section(m: Measurements, body: Body, figs: dict[str, Path], base: Path) -> list[str]:
    """Where eq. (11) goes wrong: its objective, the falling-off gravity, the rotation, the slope."""
    rot = m.anatomy[m.anatomy["body"] == "rotating"]
    rest = m.anatomy[m.anatomy["body"] == "at rest"]
    an, ppo, orc = (_policy_rows(m, p) for p in ("analytic", "ppo", "oracle"))
    v_an = an["speed_down_mps"].to_numpy()
    ratio_ppo = float(np.mean(ppo["speed_down_mps"].to_numpy() / v_an))
    ratio_orc = float(np.mean(orc["speed_down_mps"].to_numpy() / v_an))
    h, radius, omega = m.altitude_m, body.mean_radius, abs(body.omega)
    lines = ["## Where eq. (11) goes wrong\n",
             "Eq. (11) is the speed that minimises the settling time of a marker dropped straight down in constant "
             "gravity normal to a flat, non-rotating surface. Four things separate it from the best release here:\n"]
    lines.append(_objective_item(m, an, ratio_ppo, ratio_orc))
    lines.append(_gravity_item(rot, rest, h, radius, ratio_orc))
    lines.append(_rotation_item(m, rot, rest, an, h, omega, body.retrograde))
    lines.append(_slope_item(rot, rest) + "\n")
    lines.append(f"![anatomy of the analytic release]({_rel(figs['anatomy'], base)})\n")
    return lines


def _objective_item(m: Measurements, an: pd.DataFrame, ratio_ppo: float, ratio_orc: float) -> str:
    r, ppo = m.env_config.reward, _policy_rows(m, "ppo")
    travel = "mean_travel_from_first_impact"
    return (
        f"1. **The objective.** The formula minimises the settling time alone; the environment charges the miss too "
        f"({r.miss_scale_m / r.miss_weight:g} m cost as much as {r.time_scale_s / r.time_weight / 60:g} min). At the "
        f"held-out sites (e = {m.config.restitution:g}) the analytic releases settle in "
        f"{an['mean_settling_time'].mean() / 60:.1f} min and rest {an['mean_miss'].mean():.1f} m from the target on "
        f"average, {an[travel].mean():.1f} m of it travelled after the first impact. The agent drops "
        f"{speed_phrase(ratio_ppo)} ({ratio_ppo:.2f} times its speed, mean over these sites) and the oracle "
        f"{speed_phrase(ratio_orc)} ({ratio_orc:.2f} times); PPO's markers take "
        + tradeoff_phrase(ppo["mean_settling_time"].mean(), an["mean_settling_time"].mean(), ppo[travel].mean(),
                          an[travel].mean()) + ".")


def _gravity_item(rot: pd.DataFrame, rest: pd.DataFrame, h: float, radius: float, ratio_orc: float) -> str:
    ratios = [rot["v_time_optimal"] / rot["v_eq11"]] + ([rest["v_time_optimal"] / rest["v_eq11"]] if len(rest) else [])
    dev = float(max(np.abs(x - 1.0).max() for x in ratios))
    t_gain = float((rot["t_sim_eq11"] - rot["t_sim_optimal"]).max())
    at_rest = f"mean ratio {ratios[1].mean():.3f} on the body at rest, " if len(rest) else ""
    t_sim = rot["t_sim_eq11"].mean()
    return (
        f"2. **Gravity falls off over the drop.** The release point is {h:g} m above a body of mean radius "
        f"{radius:.0f} m, where gravity is roughly ({radius:.0f}/{radius + h:.0f})^2 = "
        f"{(radius / (radius + h)) ** 2:.2f} of its surface value. For the settling time alone (noise-free, the "
        f"formula's own objective) the simulated optimum speed is within {100 * dev:.1f}% of eq. (11) at every "
        f"held-out site ({at_rest}mean ratio {ratios[0].mean():.3f} on the body as it is), and using it instead of "
        f"eq. (11) saves at most {t_gain:.2g} s of the {t_sim:.0f} s settling time; eq. (12) predicts "
        f"{rot['t_eq12'].mean() / 60:.2f} min where the simulation gives {t_sim / 60:.2f} min — "
        f"{formula_verdict(dev)} (rule: within {100 * SPEED_TOLERANCE:g}%); {optimum_mover_phrase(dev, ratio_orc)}.")


def _rotation_item(m: Measurements, rot: pd.DataFrame, rest: pd.DataFrame, an: pd.DataFrame, h: float,
                   omega: float, retrograde: bool) -> str:
    def dist(d: pd.DataFrame, kind: str) -> float:
        return float(np.hypot(d[f"{kind}_east_m"], d[f"{kind}_north_m"]).mean())

    noise = (f" With the release noise the eq. (11) markers come to rest {an['mean_miss'].mean():.1f} m from the "
             f"target on average (the position errors alone would give about {position_miss_m(m.env_config.noise):.1f} "
             "m).")
    here = (f"the noise-free eq. (11) release on the body as it is first lands {dist(rot, 'first'):.1f} m from the "
            f"target and comes to rest {dist(rot, 'rest'):.1f} m away (mean east component of the rest point "
            f"{rot['rest_east_m'].mean():+.1f} m)")
    if omega == 0.0:
        return f"3. **Rotation.** The body does not rotate, so there is no Coriolis drift: {here}.{noise}"
    t_fall = float(np.mean([(-v + math.sqrt(v * v + 2 * h * g)) / g for v, g in zip(rot["v_eq11"], rot["g_n"])]))
    mu = m.env_config.friction
    bounce = ("The model's impacts are frictionless, so that tangential velocity survives every bounce" if mu == 0.0
              else f"The impacts have friction {mu:g}, which takes part of that velocity at every bounce")
    compare = ""
    if len(rest):
        compare = (f"; on the same ellipsoid at rest it lands {dist(rest, 'first'):.2f} m and rests "
                   f"{dist(rest, 'rest'):.1f} m away (mean east component {rest['rest_east_m'].mean():+.1f} m): "
                   + drift_phrase(rot["rest_east_m"].mean(), rest["rest_east_m"].mean()))
    return (f"3. **Rotation.** In the body frame the falling marker feels the Coriolis acceleration -2 omega x v "
            f"(omega = 2 pi / {2 * math.pi / omega / 3600:.3g} h = {omega:.2e} rad/s) besides the centrifugal one. "
            f"Falling for ~{t_fall:.0f} s it gains a velocity across the fall of about 2 omega h = "
            f"{200 * omega * h:.1f} cm/s at the equator, {'westward' if retrograde else 'eastward'} (with the spin), "
            "and drifts about omega h T = "
            f"{omega * h * t_fall:.1f} m before the first impact (less at high latitudes). {bounce}: {here}{compare}."
            + noise)


def _slope_item(rot: pd.DataFrame, rest: pd.DataFrame) -> str:
    head = (f"4. **Slope.** Where the normal is tilted from the local vertical (up to {rot['slope_deg'].max():.0f} deg "
            "at these sites), a drop along the normal rebounds downhill. ")
    if not len(rest):
        return head + "Without a body at rest to compare with, the slope's share cannot be told from the rotation's."
    tilted = rest[rest["slope_deg"] > SLOPE_CHECK_DEG]
    cosines = ((tilted["rest_east_m"] * tilted["downhill_east"] + tilted["rest_north_m"] * tilted["downhill_north"])
               / (np.hypot(tilted["rest_east_m"], tilted["rest_north_m"])
                  * np.hypot(tilted["downhill_east"], tilted["downhill_north"]) + 1e-300))
    mean_cos = float(cosines.mean()) if len(tilted) else math.nan
    return (head + "On the body at rest that is all the drift there is: "
            + downhill_phrase(mean_cos, len(tilted)) + f" (rule: downhill above {DOWNHILL_COSINE:g}).")


def learnt_section(m: Measurements, figs: dict[str, Path], base: Path) -> list[str]:
    """What the agent learnt, over the body without noise and per held-out site with it."""
    cfg, grid, s = m.config, m.grid, m.summary
    g_speed = grid["speed_down_mps"] / grid["v_eq11"]
    an_rows = s[s["policy"] == "analytic"].set_index(["lat", "lon", "restitution"])["speed_down_mps"]
    by_e = {}
    for pol in ("ppo", "oracle"):
        d = s[s["policy"] == pol].set_index(["lat", "lon", "restitution"])["speed_down_mps"]
        by_e[pol] = (d / an_rows.reindex(d.index)).groupby(level="restitution").mean()
    es = [float(e) for e in by_e["ppo"].index]
    rot = m.anatomy[m.anatomy["body"] == "rotating"]
    drift_east = float(rot["rest_east_m"].mean())
    upstream_sign, upstream = (-1.0, "westward") if drift_east >= 0 else (1.0, "eastward")
    share = float((upstream_sign * grid["velocity_east_mps"] > 0).mean())
    equator = grid["lat"].abs() <= 20
    ppo_rest = np.hypot(grid["rest_east_m"], grid["rest_north_m"])
    an_rest = np.hypot(grid["analytic_rest_east_m"], grid["analytic_rest_north_m"])
    aim = np.hypot(grid["aim_east_m"], grid["aim_north_m"])
    e = m.episodes[np.isclose(m.episodes["restitution"], cfg.restitution) & (m.episodes["status"] == "settled")]
    means = e.groupby(["policy", "lat", "lon"])[["first_impact_east_m", "rest_east_m", "rest_north_m"]].mean()
    rest_m = {p: float(np.hypot(means.loc[p, "rest_east_m"], means.loc[p, "rest_north_m"]).mean())
              for p in ("analytic", "ppo", "oracle")}
    first = {p: float(means.loc[p, "first_impact_east_m"].mean()) for p in ("analytic", "ppo", "oracle")}
    ppo, orc = _policy_rows(m, "ppo"), _policy_rows(m, "oracle")
    return [
        "## What the agent learnt\n",
        f"* **Speed.** Over the whole body at e = {cfg.restitution:g} PPO releases at {g_speed.min():.2f}-"
        f"{g_speed.max():.2f} times eq. (11)'s speed (median {g_speed.median():.2f}: "
        f"{speed_phrase(float(g_speed.median()))}); across e (right panel) "
        f"{trend_phrase(es, list(by_e['ppo']), list(by_e['oracle'].reindex(by_e['ppo'].index)))}.",
        f"* {lateral_phrase(share, upstream)} At {100 * share:.0f}% of the grid sites it releases with a lateral "
        f"velocity {upstream}, against the drift of the eq. (11) release (mean east component of its noise-free rest "
        f"point {drift_east:+.1f} m); {100 * upstream_sign * grid.loc[equator, 'velocity_east_mps'].mean():+.1f} cm/s "
        f"{upstream} on average within 20 deg of the equator. Its release point is offset by a median "
        f"{np.hypot(grid['offset_east_m'], grid['offset_north_m']).median():.1f} m, its first impact falls a median "
        f"{aim.median():.1f} m from the target. Without noise its markers come to rest a median "
        f"{ppo_rest.median():.1f} m from the target, the eq. (11) markers {an_rest.median():.1f} m.",
        f"* **With noise, per held-out site** (bottom panels; means of {cfg.episodes} releases): eq. (11)'s markers "
        f"first land {first['analytic']:+.1f} m east of the target on average and come to rest "
        f"{rest_m['analytic']:.1f} m from it; PPO's rest {rest_m['ppo']:.1f} m away, "
        f"{closer_phrase(rest_m['ppo'], rest_m['analytic'])} eq. (11)'s, the oracle's {rest_m['oracle']:.1f} m, "
        f"{closer_phrase(rest_m['oracle'], rest_m['analytic'])} eq. (11)'s. The oracle's mean first impact is "
        f"{first['oracle']:+.1f} m east of the target (PPO's {first['ppo']:+.1f} m), with a mean east release velocity "
        f"of {100 * orc['velocity_east_mps'].mean():+.1f} cm/s (PPO's {100 * ppo['velocity_east_mps'].mean():+.1f} "
        f"cm/s); their mean costs are {orc['mean_cost'].mean():.3f} and {ppo['mean_cost'].mean():.3f}.\n",
        f"![what PPO learnt]({_rel(figs['learnt'], base)})\n",
        f"![rest points at one site]({_rel(figs['zoom'], base)})\n",
        f"The paper's Fig. 6 and Fig. 4 for the same releases (e = {cfg.restitution:g}):\n",
        f"![Fig. 6]({_rel(figs['fig6'], base)})\n",
        f"![Fig. 4]({_rel(figs['map'], base)})\n",
    ]


def oracle_section(m: Measurements, figs: dict[str, Path], base: Path) -> list[str]:
    """The oracle's cost on fresh releases against its search budget."""
    cfg, o = m.config, m.config.oracle_settings()
    lat, lon = m.sites[m.focus]
    lines = ["## How good is the oracle?\n",
             f"The oracle's cost on fresh releases against its search budget at one site, ({lat:.1f}, {lon:.1f}) at "
             f"e = {cfg.restitution:g}"
             f"{', the held-out site where eq. (11) loses most to the oracle' if cfg.convergence_site == 'auto' else ''} "
             f"(gain over eq. (11), paired; the benchmark uses {o.samples} x {o.iterations}):\n",
             "| samples x generations | releases simulated | search time (s) | cost on its sample | cost on fresh "
             "releases | gain over eq. (11) |", "|---|---|---|---|---|---|"]
    for r in m.convergence.itertuples(index=False):
        lines.append(f"| {r.samples} x {r.iterations} | {r.simulated:,} | {r.wall_s:.1f} | {r.sample_cost:.3f} | "
                     f"{r.fresh_cost:.3f} ± {r.fresh_sem:.3f} | {r.gain_over_analytic:.3f} ± {r.gain_sem:.3f} |")
    lines += ["", f"![oracle convergence]({_rel(figs['convergence'], base)})\n"]
    return lines


def per_site_section(m: Measurements, figs: dict[str, Path], base: Path) -> list[str]:
    """PPO - analytic per (site, e), and every policy's per-site statistics."""
    lines = ["## Per site\n", "PPO - analytic, paired by release (negative: PPO better):\n",
             "| lat | lon | e | PPO - analytic | se |", "|---|---|---|---|---|"]
    for r in m.per_pair.itertuples(index=False):
        lines.append(f"| {r.lat:.1f} | {r.lon:.1f} | {r.restitution:g} | {r.diff:+.3f} | {r.sem:.3f} |")
    lines.append("")
    order = {p: i for i, p in enumerate(POLICY_ORDER)}
    s = m.summary.assign(_o=m.summary["policy"].map(order)).sort_values(["restitution", "lat", "lon", "_o"])
    lines.append(markdown_table(s.drop(columns="_o")))
    folder = Path(figs["cost"]).parent
    lines.append(f"The same as CSV: [{_rel(folder / 'per_site.csv', base)}]({_rel(folder / 'per_site.csv', base)}); "
                 f"all numbers of this report: [summary.json]({_rel(folder / 'summary.json', base)}).\n")
    return lines


def report_text(m: Measurements, figs: dict[str, Path], out_md: Path, timings: dict[str, float], command: str,
                config_name: str) -> str:
    """The whole report (Markdown; links relative to ``out_md``'s folder)."""
    base = out_md.parent
    body = make_body(m.env_config.body)
    lines = (setup_section(m, body, command, config_name) + goals_section(m, figs, base, timings)
             + anatomy_section(m, body, figs, base) + learnt_section(m, figs, base) + oracle_section(m, figs, base)
             + per_site_section(m, figs, base))
    return "\n".join(lines) + "\n"

