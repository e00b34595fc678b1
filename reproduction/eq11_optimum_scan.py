"""The paper's check of eq. (11) against simulation: "accurate to within 1 cm/s of the optimal release speed".

The paper (after eq. 14) computed settling times of integrated trajectories at several release speeds at a few
sites. We do the same on the nominal ellipsoid at six sites and e = 0.1 and 0.5: per site a scan of release
speeds from 0.4 to 1.8 V* with the same dispersed releases at every speed; the simulated optimum is the vertex of
a parabola fitted to the mean settling time near its minimum, with a bootstrap interval over the releases. Where
the largest difference exceeds 1 cm/s, controls without dispersion and without spin say what moves it.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np

from reproduction.common import H, POS_SD, VEL_SD, Report
from reproduction.verdicts import Claim, Tally
from tmgym import analytic
from tmgym.bodies import Body, Ellipsoid, site_properties
from tmgym.sim import simulate_batch

WITHIN_1_CM_S = Claim(
    "Eq. (11) is accurate to within 1 cm/s of the optimal release speed", "≤ 1 cm/s (a few sites)",
    "|simulated optimum − eq. (11)| of a site/e case (6 sites × e = 0.1, 0.5)",
    Tally(1.0, "cm/s", "the paper's own bound; it says 'in general', so most but not all cases is partly",
          above=False, partly="half"))

OPT_SITES = {"long end (0, 0)": (0.0, 0.0), "waist (0, 90)": (0.0, 90.0), "pole (90, 0)": (90.0, 0.0),
             "leading (30, 45)": (30.0, 45.0), "trailing (30, -45)": (30.0, -45.0),
             "south (-60, 120)": (-60.0, 120.0)}


def _scan(body: Body, site, e: float, factors: np.ndarray, runs: int, seed: int, dispersion: bool = True):
    """Mean-settling-time scan over release speed at one site with common random numbers (the same
    dispersion draws at every speed). Returns the site's g_n, V*, the speeds (K,), times (K, runs), status."""
    rng = np.random.default_rng(seed)
    sp = site_properties(body, site[0], site[1])
    g = float(sp.normal_gravity[0])
    v_star = float(analytic.optimal_release_speed(H, g, e))
    scale = 1.0 if dispersion else 0.0
    dp = rng.normal(0.0, POS_SD, (runs, 3)) * scale
    dv = rng.normal(0.0, VEL_SD, (runs, 3)) * scale
    speeds = v_star * factors
    pos = np.tile(sp.point[0] + H * sp.normal[0] + dp, (speeds.size, 1))
    vel = -np.repeat(speeds, runs)[:, None] * sp.normal[0] + np.tile(dv, (speeds.size, 1))
    b = simulate_batch(body, pos, vel, restitution=e)
    return g, v_star, speeds, b.settling_time.reshape(speeds.size, runs), b.status_code


def optimum(rep: Report) -> None:
    """The release-speed scans at every site, their figure and table, and the 1 cm/s claim."""
    s = rep.sizes
    body = Ellipsoid.nominal()
    factors = np.linspace(0.4, 1.8, s.opt_speeds)
    results = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, e in zip(axes, (0.1, 0.5)):
        for k, (label, site) in enumerate(OPT_SITES.items()):
            g, v_star, speeds, t, status = _scan(body, site, e, factors, s.opt_runs, 700 + k)
            v_num = _curve_minimum(speeds, t)
            boot = []
            brng = np.random.default_rng(800 + k)
            for _ in range(s.opt_boot):
                idx = brng.integers(0, s.opt_runs, s.opt_runs)
                boot.append(_curve_minimum(speeds, t[:, idx]))
            lo, hi = np.nanpercentile(boot, [5, 95]) if s.opt_boot > 1 else (math.nan, math.nan)
            results.append({"site": label, "lat_lon": site, "e": e, "g": g, "v_analytic": v_star,
                            "v_numerical": v_num, "v_lo": float(lo), "v_hi": float(hi),
                            "n_unsettled": int((status != 0).sum()),
                            "t_min_sim": float(np.nanmin(np.nanmean(t, axis=1))),
                            "t_analytic": float(analytic.optimal_settling_time(H, g, e))})
            line, = ax.plot(speeds * 100, np.nanmean(t, axis=1) / 60, "o-", ms=3, label=label)
            ax.axvline(v_num * 100, color=line.get_color(), lw=0.8, ls=":")
            ax.plot(speeds * 100, analytic.settling_time(speeds, H, g, e) / 60, "--", color=line.get_color(), lw=0.7)
        ax.set(xlabel="release speed (cm/s)", ylabel="mean settling time (min)", title=f"e = {e}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Mean settling time against release speed: simulated (dots), eq. (10) with the local g (dashed), "
                 "simulated optimum (dotted)", fontsize=10)
    name = rep.save(fig, "fig_optimum_scan.png")
    worst = max(results, key=lambda r: abs(r["v_numerical"] - r["v_analytic"]))
    worst_d = abs(worst["v_numerical"] - worst["v_analytic"]) * 100
    # Controls at the worst case: what moves its optimum away from eq. (11)?
    controls = {}
    if worst_d > 1.0:
        site, e = worst["lat_lon"], worst["e"]
        resting = Ellipsoid.from_shape_ratio((2, 1, 1), 265.0, rotation_period=None)
        for tag, b, disp, runs in (("no dispersion", body, False, 1), ("no spin", resting, True, s.opt_runs),
                                   ("no spin, no dispersion", resting, False, 1)):
            _, v_c, sp_c, t_c, _ = _scan(b, site, e, factors, runs, 700, dispersion=disp)
            controls[tag] = {"v_analytic": v_c, "v_numerical": _curve_minimum(sp_c, t_c)}
    rep.numbers["optimum"] = {"cases": results, "controls_at_worst": controls}
    lines = ["## The analytic release speed against the simulated optimum\n", f"![scan]({name})\n",
             f"Per site, {s.opt_speeds} release speeds from 0.4 to 1.8 V* with {s.opt_runs} dispersed releases each "
             f"(the same draws at every speed); the numerical optimum is the vertex of a parabola fitted to the "
             f"mean settling time near its minimum, with a bootstrap 5-95 % interval over the draws.\n",
             "| site | e | g_n (mm/s²) | V* eq. (11) (cm/s) | simulated optimum (cm/s) | difference (cm/s) | "
             "T* eq. (12) (min) | simulated min mean T (min) |", "|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['site']} | {r['e']} | {r['g'] * 1e3:.4f} | {r['v_analytic'] * 100:.2f} | "
                     f"{r['v_numerical'] * 100:.2f} ({r['v_lo'] * 100:.2f}-{r['v_hi'] * 100:.2f}) | "
                     f"{(r['v_numerical'] - r['v_analytic']) * 100:+.2f} | {r['t_analytic'] / 60:.1f} | "
                     f"{r['t_min_sim'] / 60:.1f} |")
    lines.append("")
    control_text = ""
    if controls:
        control_text = (f"Controls at the worst case ({worst['site']}, e = {worst['e']}; "
                        f"simulated optimum − eq. (11)): "
                        + "; ".join(f"{k}: {(c['v_numerical'] - c['v_analytic']) * 100:+.2f} cm/s"
                                    for k, c in controls.items()) + ".")
        lines.append(control_text + "\n")
    rep.sections.append("\n".join(lines))
    within = [abs(r["v_numerical"] - r["v_analytic"]) <= 0.01 for r in results]
    rep.judge(WITHIN_1_CM_S, [abs(r["v_numerical"] - r["v_analytic"]) * 100 for r in results],
              f"{sum(within)}/{len(within)} site/e cases within 1 cm/s; largest difference {worst_d:.2f} cm/s "
              f"({worst['site']}, e = {worst['e']})",
              "" if all(within) else (
                  "the tip of a long end is a hill of the effective potential with a 105 m radius of curvature: the "
                  "10 m release dispersion puts first impacts on slopes, the rebounds run downhill towards the waist "
                  "and gain energy, the more so the faster the release, so the mean settling time rises faster with "
                  "speed than eq. (10) says and its minimum moves to slower releases. "
                  if worst["site"].startswith("long end") else "") + control_text)


def _curve_minimum(speeds: np.ndarray, times: np.ndarray) -> float:
    """Vertex of a parabola fitted to the mean settling time around its minimum (NaN-safe)."""
    mean = np.nanmean(times, axis=1)
    i = int(np.nanargmin(mean))
    lo, hi = max(0, i - 3), min(speeds.size, i + 4)
    if hi - lo < 3:
        return float(speeds[i])
    c2, c1, _ = np.polyfit(speeds[lo:hi], mean[lo:hi], 2)
    if c2 <= 0:
        return float(speeds[i])
    return float(np.clip(-c1 / (2 * c2), speeds[lo], speeds[hi - 1]))

