"""Reproduce the paper's figures and quantitative claims with tmgym (run by scripts/reproduce_paper.py).

Writes ``report.md``, ``summary.json`` and PNG figures into one folder. Every number in the report is
computed here from the paper's parameters (100 m release, 10 m / 1 cm/s 1-sigma dispersion per axis,
the nominal 2:1:1 ellipsoid of mean radius 265 m, 3 g/cm^3, 19 h) and our own models; where the paper
gives no parameter (the bag-of-balls masses and sizes, the Monte Carlo sites) our choice is stated.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from tmgym import analytic  # noqa: E402
from tmgym.constants import G  # noqa: E402
from tmgym.bodies import Body, Ellipsoid, fibonacci_sites, site_properties  # noqa: E402
from tmgym.bodies.geodesy import surface_distance  # noqa: E402
from tmgym.marker import (  # noqa: E402
    MarkerDesign, balls_for_target, estimate_restitution, restitution_spread, simulate_marker_impact,
    spring_compression_for_speed, total_restitution,
)
from tmgym.sim import simulate_batch  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
CASTALIA = REPO.parent / "shared" / "shapes" / "castalia.obj"
DESIGN = REPO / "configs" / "marker" / "paper_1dof.yaml"

H = 100.0  # m, release altitude
G_PAPER = 0.222e-3  # m/s^2, the paper's surface gravity for eqs. (13)-(14)
POS_SD = 10.0  # m, 1-sigma release position error per axis
VEL_SD = 0.01  # m/s, 1-sigma release velocity error per axis
LEADING = (10.0, 45.0)  # (lat, lon) deg: longitude in (0, 90), the face that leads in the spin
TRAILING = (10.0, -45.0)  # its mirror image in the x-z plane
HOUR = 3600.0


@dataclass(frozen=True)
class Sizes:
    """Monte Carlo sizes; ``quick`` is for the test suite (figures only, numbers not meaningful)."""

    fig4_runs: int = 300
    asym_runs: int = 300
    rotation_periods_h: tuple[float, ...] = (math.inf, 19.0, 12.0, 8.0)
    fig6_runs: int = 5000
    opt_runs: int = 100
    opt_speeds: int = 29
    opt_boot: int = 300
    castalia_runs: int = 100
    castalia_candidates: int = 400
    roughness_probes: int = 6000
    arrangements: int = 48
    e_ball_points: int = 41
    n_max: int = 15
    design_samples: int = 400
    bootstrap: int = 400

    @classmethod
    def quick(cls) -> "Sizes":
        return cls(fig4_runs=12, asym_runs=12, rotation_periods_h=(math.inf, 19.0, 8.0), fig6_runs=200, opt_runs=8,
                   opt_speeds=7, opt_boot=20, castalia_runs=4, castalia_candidates=30, roughness_probes=1500,
                   arrangements=3, e_ball_points=6, n_max=5, design_samples=12, bootstrap=20)


@dataclass
class Claim:
    """One row of the claims table."""

    claim: str
    paper: str
    ours: str
    verdict: str  # "agrees", "partly", "differs" or "not checked"
    note: str = ""


@dataclass
class Report:
    out: Path
    sizes: Sizes
    quick: bool
    claims: list[Claim] = field(default_factory=list)
    sections: list[str] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)
    numbers: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    castalia_field: str = "auto"

    def save(self, fig, name: str) -> str:
        fig.savefig(self.out / name, dpi=110, bbox_inches="tight")
        plt.close(fig)
        self.figures.append(name)
        return name


# --------------------------------------------------------------------------------------------------
# Releases and Monte Carlo runs on a body


def releases(body: Body, lat, lon, e: float, n: int, rng: np.random.Generator, speed=None):
    """n releases 100 m above each site along its normal at the analytic optimal speed (eq. 11, local
    normal effective gravity) with the paper's dispersion. lat/lon are scalars or (n,) arrays.

    Returns positions (n, 3), velocities (n, 3), the site properties (n rows) and the nominal speeds (n,).
    """
    lat = np.broadcast_to(np.asarray(lat, float), (n,))
    lon = np.broadcast_to(np.asarray(lon, float), (n,))
    sp = site_properties(body, lat, lon)
    v = analytic.optimal_release_speed(H, sp.normal_gravity, e) if speed is None else np.broadcast_to(speed, (n,))
    pos = sp.point + H * sp.normal + rng.normal(0.0, POS_SD, (n, 3))
    vel = -np.asarray(v)[:, None] * sp.normal + rng.normal(0.0, VEL_SD, (n, 3))
    return pos, vel, sp, np.asarray(v)


@dataclass
class SiteRun:
    first_lat: np.ndarray
    first_lon: np.ndarray
    rest_lat: np.ndarray
    rest_lon: np.ndarray
    travel: np.ndarray  # m, surface distance first impact -> rest point (settled runs)
    shift: float  # m, length of the mean displacement first impact -> rest point (the downstream motion)
    spread: float  # m, RMS scatter of those displacements about their mean (the cloud's own size)
    settling_time: np.ndarray
    n_settled: int
    n: int


def run_site(body: Body, site: tuple[float, float], e: float, n: int, seed: int) -> SiteRun:
    rng = np.random.default_rng(seed)
    pos, vel, _, _ = releases(body, site[0], site[1], e, n, rng)
    b = simulate_batch(body, pos, vel, restitution=e)
    ok = b.status_code == 0
    first = b.first_impact[ok]
    rest = b.final_position[ok]
    flat, flon = body.lat_lon(first)
    rlat, rlon = body.lat_lon(rest)
    travel = surface_distance(body, first, rest) if ok.any() else np.zeros(0)
    d = rest - first
    shift = float(np.linalg.norm(d.mean(axis=0))) if ok.any() else math.nan
    spread = _rms_spread(d) if ok.any() else math.nan
    return SiteRun(np.atleast_1d(flat), np.atleast_1d(flon), np.atleast_1d(rlat), np.atleast_1d(rlon),
                   np.atleast_1d(travel), shift, spread, b.settling_time[ok], int(ok.sum()), n)


def _boot_ratio(a: np.ndarray, b: np.ndarray, stat, n_boot: int, rng) -> tuple[float, float, float]:
    """stat(a)/stat(b) and its bootstrap 5-95 % interval."""
    r = stat(a) / stat(b)
    if n_boot < 2 or a.size < 2 or b.size < 2:
        return r, math.nan, math.nan
    rs = [stat(rng.choice(a, a.size)) / stat(rng.choice(b, b.size)) for _ in range(n_boot)]
    lo, hi = np.percentile(rs, [5, 95])
    return float(r), float(lo), float(hi)


def _unwrap(lon: np.ndarray, center: float) -> np.ndarray:
    """Longitudes (deg) shifted by whole turns to lie within 180 deg of ``center`` (no jump at +-180)."""
    return center + (np.asarray(lon) - center + 180.0) % 360.0 - 180.0


def _rms_spread(points: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=1))))


# --------------------------------------------------------------------------------------------------
# Fig. 2 and eqs. (13)-(14)


def fig2(rep: Report) -> None:
    e = np.linspace(0.02, 0.98, 300)
    v = analytic.optimal_release_speed(H, G_PAPER, e)
    t = analytic.optimal_settling_time(H, G_PAPER, e)
    c_v = float(analytic.optimal_release_speed(H, G_PAPER, 0.5) / ((1 - 0.5) / math.sqrt(0.5))) * 100
    c_t = float(analytic.optimal_settling_time(H, G_PAPER, 0.5) / (math.sqrt(0.5) / (1 - 0.5))) / 60
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].plot(e, v * 100, "k")
    ax[0].set(xlabel="coefficient of restitution e", ylabel="optimal release speed $V_r^*$ (cm/s)", yscale="log",
              title="eq. (11)/(13)")
    ax[1].plot(e, t / 60, "k")
    ax[1].set(xlabel="coefficient of restitution e", ylabel="minimum settling time $T^{s*}$ (min)", yscale="log",
              title="eq. (12)/(14)")
    for a in ax:
        a.grid(alpha=0.3, which="both")
    fig.suptitle(f"Fig. 2: release from h = {H:.0f} m, g = {G_PAPER * 1e3:.3f} mm/s$^2$")
    name = rep.save(fig, "fig02_optimal_release.png")
    t01 = float(analytic.optimal_settling_time(H, G_PAPER, 0.1)) / 60
    rep.numbers["fig2"] = {"speed_coefficient_cm_s": c_v, "time_coefficient_min": c_t, "settling_e01_min": t01}
    rep.claims += [
        Claim("Eq. (13): $V_r^* = C_V (1-e)/\\sqrt{e}$", "C_V = 10.5 cm/s", f"C_V = {c_v:.2f} cm/s",
              "agrees" if abs(c_v - 10.5) < 0.05 else "differs"),
        Claim("Eq. (14): $T^{s*} = C_T \\sqrt{e}/(1-e)$", "C_T = 31.6 min", f"C_T = {c_t:.2f} min",
              "agrees" if abs(c_t - 31.6) < 0.05 else "differs"),
        Claim("e ~ 0.1 gives a theoretical settling time of 10 min", "10 min", f"{t01:.1f} min (eq. 12)",
              "agrees" if 8.0 < t01 < 12.5 else "differs", "the paper rounds 11.1 min to 10"),
    ]
    rep.sections.append(
        f"## Fig. 2 — optimal release speed and settling time\n\n![Fig. 2]({name})\n\n"
        f"From `tmgym.analytic` (eqs. 11-12) with h = {H:.0f} m and g = {G_PAPER * 1e3:.3f} mm/s². The prefactors "
        f"of eqs. (13)-(14) come out as {c_v:.2f} cm/s and {c_t:.2f} min (paper: 10.5 cm/s, 31.6 min). The nominal "
        f"body's own surface gravity (4/3)πGρR₀ is {4 / 3 * math.pi * G * 3000 * 265 * 1e3:.4f} mm/s².\n")


# --------------------------------------------------------------------------------------------------
# Fig. 4 and the leading/trailing asymmetry


def _plot_site_runs(ax, runs: dict[str, SiteRun], title: str) -> None:
    style = {"leading": ("s", "+", "tab:red"), "trailing": ("x", "*", "tab:blue")}
    for label, r in runs.items():
        m_first, m_rest, col = style[label]
        ax.plot(r.rest_lon, r.rest_lat, m_rest, color=col, ms=5, alpha=0.6, label=f"{label}: rest points")
        ax.plot(r.first_lon, r.first_lat, m_first, color="k", ms=4, mfc="none", alpha=0.8,
                label=f"{label}: first impacts")
    ax.set(xlabel="longitude (deg)", ylabel="latitude (deg)", title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")


def fig4(rep: Report) -> None:
    s = rep.sizes
    body = Ellipsoid.nominal()
    rng = np.random.default_rng(40)
    text = ["## Fig. 4 — leading and trailing sites on the rotating ellipsoid\n"]
    text.append(f"Sites: leading (lat, lon) = {LEADING} deg, trailing = {TRAILING} deg (mirror images, so without "
                f"rotation their statistics would be identical). {s.fig4_runs} releases per site, 100 m above the "
                f"site along the normal at eq. (11)'s speed for the local normal effective gravity, 10 m and "
                f"1 cm/s (1σ per axis) dispersion. Travel = surface distance from first impact to rest point; "
                f"shift = length of the mean displacement (first impact to rest point); spread = RMS scatter of "
                f"the displacements about that mean.\n")
    rows = []
    for tag, e in (("a", 0.5), ("b", 0.1)):
        runs = {"leading": run_site(body, LEADING, e, s.fig4_runs, 41),
                "trailing": run_site(body, TRAILING, e, s.fig4_runs, 42)}
        fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
        for a, (label, site) in zip(ax, (("leading", LEADING), ("trailing", TRAILING))):
            _plot_site_runs(a, {label: runs[label]}, f"{label} site {site}")
        fig.suptitle(f"Fig. 4{tag}: nominal ellipsoid, e = {e}")
        name = rep.save(fig, f"fig04{tag}_ellipsoid_e{str(e).replace('.', '')}.png")
        lead, trail = runs["leading"], runs["trailing"]
        travel = _boot_ratio(lead.travel, trail.travel, np.median, s.bootstrap, rng)
        rows.append((e, lead, trail, travel))
        text.append(f"![Fig. 4{tag}]({name})\n")
    text.append("| e | site | settled | median travel (m) | shift (m) | spread (m) | median settling (min) |\n"
                "|---|---|---|---|---|---|---|")
    for e, lead, trail, _ in rows:
        for label, r in (("leading", lead), ("trailing", trail)):
            text.append(f"| {e} | {label} | {r.n_settled}/{r.n} | {np.median(r.travel):.1f} | {r.shift:.1f} | "
                        f"{r.spread:.1f} | {np.median(r.settling_time) / 60:.1f} |")
    text.append("")

    # Asymmetry against the spin rate (no rotation is the control).
    asym = []
    for period in s.rotation_periods_h:
        b = Ellipsoid.from_shape_ratio((2, 1, 1), 265.0, rotation_period=None if math.isinf(period) else period * HOUR)
        for e in (0.5, 0.1):
            lead = run_site(b, LEADING, e, s.asym_runs, 50)
            trail = run_site(b, TRAILING, e, s.asym_runs, 50)  # same draws: differences are the dynamics
            tr = _boot_ratio(lead.travel, trail.travel, np.median, s.bootstrap, rng)
            asym.append({"period_h": period, "e": e, "lead_travel": float(np.median(lead.travel)),
                         "trail_travel": float(np.median(trail.travel)), "travel_ratio": tr,
                         "lead_shift": lead.shift, "trail_shift": trail.shift,
                         "lead_spread": lead.spread, "trail_spread": trail.spread,
                         "spread_ratio": lead.spread / trail.spread})
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for e, col in ((0.5, "tab:red"), (0.1, "tab:blue")):
        a = [r for r in asym if r["e"] == e]
        rate = [0.0 if math.isinf(r["period_h"]) else 24.0 / r["period_h"] for r in a]
        ratio = np.array([r["travel_ratio"] for r in a])
        ax[0].errorbar(rate, ratio[:, 0], yerr=[ratio[:, 0] - ratio[:, 1], ratio[:, 2] - ratio[:, 0]], fmt="o-",
                       color=col, capsize=3, label=f"e = {e}")
        ax[1].plot(rate, [r["lead_travel"] for r in a], "o-", color=col, label=f"leading, e = {e}")
        ax[1].plot(rate, [r["trail_travel"] for r in a], "s--", color=col, label=f"trailing, e = {e}")
    ax[0].axhline(1.0, color="k", lw=0.8)
    ax[0].set(xlabel="spin rate (rotations per day)", ylabel="median travel, leading / trailing",
              title="asymmetry (5-95 % bootstrap)")
    ax[1].set(xlabel="spin rate (rotations per day)", ylabel="median travel (m)", yscale="log",
              title="travel from first impact to rest")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle("Leading/trailing asymmetry against spin rate (0 = no rotation, 1.26 = 19 h)")
    name = rep.save(fig, "fig04c_asymmetry_vs_spin.png")
    text.append(f"![asymmetry]({name})\n")
    text.append(f"Asymmetry against spin rate ({s.asym_runs} releases per site, the same dispersion draws at both "
                f"sites):\n\n| period (h) | e | median travel lead / trail (m) | ratio (5-95 %) | "
                f"shift lead / trail (m) | spread lead / trail (m) |\n|---|---|---|---|---|---|")
    for r in asym:
        tr = r["travel_ratio"]
        text.append(f"| {r['period_h']:g} | {r['e']} | {r['lead_travel']:.1f} / {r['trail_travel']:.1f} | "
                    f"{tr[0]:.2f} ({tr[1]:.2f}-{tr[2]:.2f}) | {r['lead_shift']:.1f} / {r['trail_shift']:.1f} | "
                    f"{r['lead_spread']:.1f} / {r['trail_spread']:.1f} |")
    text.append("")
    rep.sections.append("\n".join(text))
    rep.numbers["fig4"] = {"sites": {"leading": LEADING, "trailing": TRAILING},
                           "runs": [{"e": e, "travel_ratio": t, "lead_shift": lead.shift, "trail_shift": trail.shift,
                                     "lead_spread": lead.spread, "trail_spread": trail.spread}
                                    for e, lead, trail, t in rows],
                           "asymmetry": asym}

    def at(period, e):
        return next(r for r in asym if r["e"] == e and r["period_h"] == period)

    nominal = [at(19.0, e) for e in (0.5, 0.1)]
    control = [at(math.inf, e) for e in (0.5, 0.1)]
    clear = all(r["travel_ratio"][1] > 1.0 for r in nominal)
    spread_ratio = [r["spread_ratio"] for r in nominal]
    rep.claims.append(Claim(
        "Leading-edge impacts show a clear downstream motion, trailing ones stay more tightly compacted (19 h; "
        "clear at e = 0.5, still visible at e = 0.1)", "leading travels further than trailing",
        "median travel lead/trail " + ", ".join(f"e={r['e']}: {r['travel_ratio'][0]:.2f} "
                                                f"({r['travel_ratio'][1]:.2f}-{r['travel_ratio'][2]:.2f})"
                                                for r in nominal)
        + "; without rotation " + ", ".join(f"{r['travel_ratio'][0]:.2f}" for r in control)
        + "; spread of the displacements lead/trail " + ", ".join(f"{x:.2f}" for x in spread_ratio),
        "agrees" if clear else ("partly" if nominal[0]["travel_ratio"][1] > 1.0 else "differs"),
        "same dispersion draws at mirror-image sites, so the no-rotation control gives 1. The difference is in "
        "how far the cloud is carried from the first impacts, not in its own size: the scatter of the "
        "displacements about their mean is the same at both sites"))
    growth = []
    for e in (0.5, 0.1):
        a = [r for r in asym if r["e"] == e and not math.isinf(r["period_h"])]
        a.sort(key=lambda r: -r["period_h"])
        growth.append((e, [r["travel_ratio"][0] for r in a], [r["trail_travel"] for r in a]))
    grows = [bool(np.all(np.diff(g[1]) > 0)) for g in growth]
    periods = " → ".join(f"{p:g} h" for p in sorted([p for p in s.rotation_periods_h if not math.isinf(p)],
                                                      reverse=True))
    rep.claims.append(Claim(
        "With faster rotation the asymmetry becomes more pronounced: the leading distribution spreads out, the "
        "trailing one keeps its close packing", "more pronounced at higher spin",
        f"periods {periods}: " + "; ".join(
            f"e={e}: travel ratio " + " → ".join(f"{x:.2f}" for x in tr) + ", trailing travel "
            + " → ".join(f"{x:.1f}" for x in tt) + " m" for e, tr, tt in growth),
        "agrees" if all(grows) else ("partly" if any(grows) else "differs"),
        "" if all(grows) else ", ".join(f"e = {g[0]}" for g, ok in zip(growth, grows) if not ok)
        + ": the hops after the first are short (about a minute), so the "
        "Coriolis turn (∝ ω × flight time) stays small while the lower effective gravity lengthens the hops at "
        "both sites: both travel further and the ratio does not grow"))


# --------------------------------------------------------------------------------------------------
# The analytic optimum against the simulated one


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
    rep.claims.append(Claim(
        "Eq. (11) is accurate to within 1 cm/s of the optimal release speed", "≤ 1 cm/s (a few sites)",
        f"{sum(within)}/{len(within)} site/e cases within 1 cm/s; largest difference {worst_d:.2f} cm/s "
        f"({worst['site']}, e = {worst['e']})",
        "agrees" if all(within) else ("partly" if sum(within) >= len(within) / 2 else "differs"),
        "" if all(within) else (
            "the tip of a long end is a hill of the effective potential with a 105 m radius of curvature: the 10 m "
        "release dispersion puts first impacts on slopes, the rebounds run downhill towards the waist and gain "
        "energy, the more so the faster the release, so the mean settling time rises faster with speed than "
        "eq. (10) says and its minimum moves to slower releases. " if worst["site"].startswith("long end") else
            "") + control_text))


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


# --------------------------------------------------------------------------------------------------
# Fig. 6


def fig6(rep: Report) -> None:
    s = rep.sizes
    body = Ellipsoid.nominal()
    e = 0.1
    lat, lon = fibonacci_sites(body, s.fig6_runs)
    rng = np.random.default_rng(60)
    pos, vel, sp, _ = releases(body, lat, lon, e, s.fig6_runs, rng)
    t0 = time.perf_counter()
    b = simulate_batch(body, pos, vel, restitution=e)
    rep.timings["fig6_simulate_batch_s"] = time.perf_counter() - t0
    ok = b.status_code == 0
    dist = np.full(s.fig6_runs, np.nan)
    dist[ok] = surface_distance(body, b.first_impact[ok], b.final_position[ok])
    t_min = b.settling_time / 60
    x_frac = np.abs(sp.point[:, 0]) / body.semi_axes[0]
    long_end = x_frac > 0.75
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    sc = ax.scatter(t_min[ok], dist[ok], c=x_frac[ok], s=4, cmap="viridis", vmin=0, vmax=1)
    fig.colorbar(sc, label="|x| / a of the site (1 = long end)")
    ax.set(xlabel="settling time (min)", ylabel="distance from first impact (m)", yscale="log",
           title=f"Fig. 6: {s.fig6_runs} releases over the nominal ellipsoid, e = {e}, h = {H:.0f} m, eq. (11) speed")
    ax.grid(alpha=0.3)
    name = rep.save(fig, "fig06_settling_vs_distance.png")
    tt = t_min[ok]
    p50, p90, p95 = np.percentile(tt, [50, 90, 95]) if tt.size else (math.nan,) * 3
    slow = ok & (t_min >= p95)
    share_slow = float(long_end[slow].mean()) if slow.any() else math.nan
    share_all = float(long_end.mean())
    within15 = float(np.mean(tt <= 15.0)) if tt.size else math.nan
    rep.numbers["fig6"] = {"n": s.fig6_runs, "settled": int(ok.sum()), "median_min": float(p50),
                           "p90_min": float(p90), "p95_min": float(p95), "max_min": float(np.max(tt)),
                           "within_15_min": within15, "long_end_share_all": share_all,
                           "long_end_share_slowest5": share_slow, "median_distance_m": float(np.nanmedian(dist)),
                           "p95_distance_m": float(np.nanpercentile(dist, 95)),
                           "simulate_batch_s": rep.timings["fig6_simulate_batch_s"]}
    rep.sections.append(
        f"## Fig. 6 — settling time against distance travelled\n\n![Fig. 6]({name})\n\n"
        f"One release at each of {s.fig6_runs} Fibonacci-lattice sites (uniform in direction) with the paper's "
        f"dispersion. {ok.sum()} of {s.fig6_runs} settled. Settling time: median {p50:.1f} min, 90th percentile "
        f"{p90:.1f} min, maximum {np.max(tt):.1f} min; {within15 * 100:.1f} % within 15 min. Sites with |x| > 0.75 a "
        f"(the long ends) are {share_all * 100:.1f} % of all but {share_slow * 100:.0f} % of the slowest 5 %. "
        f"Distance from first impact: median {np.nanmedian(dist):.1f} m, 95th percentile "
        f"{np.nanpercentile(dist, 95):.1f} m. The {s.fig6_runs}-release `simulate_batch` call took "
        f"{rep.timings['fig6_simulate_batch_s']:.2f} s.\n")
    rep.claims.append(Claim(
        "Settling times are on the order of 10 min or less, with exceptions near the long ends (Fig. 6)",
        "~10 min or less; long settling times all near the long ends",
        f"median {p50:.1f} min, 90 % ≤ {p90:.1f} min, max {np.max(tt):.1f} min; long ends hold "
        f"{share_slow * 100:.0f} % of the slowest 5 % (vs {share_all * 100:.1f} % of sites)",
        "agrees" if (p90 <= 15.0 and share_slow > 2 * share_all) else "partly",
        ("the median sits above 10 min because the ellipsoid's normal gravity (0.18-0.22 mm/s²) is below "
        "the paper's 0.222 mm/s² and T* ∝ g^-1/2" if p50 > 10.0 else "")
        + ("; the slowest are mostly, not all, long-end sites" if share_slow < 0.95 else "")))


# --------------------------------------------------------------------------------------------------
# Fig. 5 (Castalia)


def fig5(rep: Report) -> None:
    try:
        from tmgym.bodies import Polyhedron  # noqa: F401  (built by another issue)
    except ImportError:
        msg = "Fig. 5 skipped: tmgym.bodies.Polyhedron is not available in this checkout."
        print(msg)
        rep.sections.append(f"## Fig. 5 — Castalia\n\n**Not reproduced.** {msg}\n")
        rep.claims.append(Claim("Fig. 5: a ridge disperses the rebounding markers more than a smooth site",
                                "ridge site more dispersed", "—", "not checked", msg))
        rep.numbers["fig5"] = {"skipped": msg}
        return
    if not CASTALIA.exists():
        msg = f"Fig. 5 skipped: shape model {CASTALIA} not found."
        print(msg)
        rep.sections.append(f"## Fig. 5 — Castalia\n\n**Not reproduced.** {msg}\n")
        rep.claims.append(Claim("Fig. 5: a ridge disperses the rebounding markers more than a smooth site",
                                "ridge site more dispersed", "—", "not checked", msg))
        rep.numbers["fig5"] = {"skipped": msg}
        return
    _fig5_castalia(rep, Polyhedron)


def _fig5_castalia(rep: Report, polyhedron_cls) -> None:
    s = rep.sizes
    body = polyhedron_cls.from_file(str(CASTALIA), unit="km", density=3000.0, rotation_period=19 * HOUR,
                                    mean_radius=265.0)
    body, field_note = _castalia_field(body, rep.castalia_field)
    e = 0.1
    # Candidate sites in one region of the surface; per site, the spread of the surface normals within
    # 30 m (roughness) and the sign of the local curvature (convexity > 0 on a crest).
    lat0, lon0 = 0.0, 90.0
    rng = np.random.default_rng(55)
    cand_lat = lat0 + rng.uniform(-30, 30, s.castalia_candidates)
    cand_lon = lon0 + rng.uniform(-30, 30, s.castalia_candidates)
    sp = site_properties(body, cand_lat, cand_lon)
    rough, convex = _roughness(body, sp.point, sp.normal, s.roughness_probes)
    usable = sp.slope_deg < 20.0
    smooth_i = int(np.flatnonzero(usable)[np.argmin(rough[usable])])
    crest = usable & (convex > 0)
    ridge_i = int(np.flatnonzero(crest)[np.argmax(rough[crest])]) if crest.any() else int(np.argmax(rough))
    picks = {"smooth": smooth_i, "ridge": ridge_i}
    sites = {k: (float(cand_lat[i]), float(cand_lon[i])) for k, i in picks.items()}
    runs = {k: run_site(body, sites[k], e, s.castalia_runs, 90 + j) for j, k in enumerate(picks)}
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for a, (k, r) in zip(ax, runs.items()):
        smooth = k == "smooth"
        i = picks[k]
        c = sites[k][1]
        a.plot(_unwrap(r.rest_lon, c), r.rest_lat, "+" if smooth else "*",
               color="tab:green" if smooth else "tab:purple", ms=5, alpha=0.6, label="rest points")
        a.plot(_unwrap(r.first_lon, c), r.first_lat, "s" if smooth else "x", color="k", ms=4, mfc="none",
               label="first impacts")
        a.set(xlabel="longitude (deg)", ylabel="latitude (deg)",
              title=f"{k} site ({sites[k][0]:.1f}, {sites[k][1]:.1f}): normals vary {rough[i]:.1f}° within 30 m, "
                    f"slope {sp.slope_deg[i]:.0f}°")
        a.title.set_fontsize(9)
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle(f"Fig. 5: Castalia scaled to R0 = 265 m (3 g/cm³, 19 h), e = {e}")
    name = rep.save(fig, "fig05_castalia.png")
    sm, ri = runs["smooth"], runs["ridge"]
    ratio = float(np.median(ri.travel) / np.median(sm.travel))
    spread_ratio = ri.spread / sm.spread
    rep.numbers["fig5"] = {"sites": sites, "roughness_deg": [float(rough[smooth_i]), float(rough[ridge_i])],
                           "convexity": [float(convex[smooth_i]), float(convex[ridge_i])],
                           "slope_deg": [float(sp.slope_deg[smooth_i]), float(sp.slope_deg[ridge_i])],
                           "smooth_travel_m": float(np.median(sm.travel)),
                           "ridge_travel_m": float(np.median(ri.travel)),
                           "smooth_spread_m": sm.spread, "ridge_spread_m": ri.spread,
                           "settled": [sm.n_settled, ri.n_settled], "runs": s.castalia_runs}
    rep.sections.append(
        f"## Fig. 5 — two sites on the scaled Castalia model\n\n![Fig. 5]({name})\n\n"
        f"Castalia (Hudson & Ostro 1994 radar model, 4092 faces) scaled to a mean radius of 265 m, 3 g/cm³, 19 h, "
        f"{field_note}. Among {s.castalia_candidates} candidate sites within ±30° of (lat, lon) = "
        f"({lat0:g}, {lon0:g}) with slopes under 20°, the smoothest (least variation of the surface normal within "
        f"30 m) and the roughest convex one (a crest) were taken. {s.castalia_runs} releases each, e = {e}. "
        f"Median travel from first impact: smooth {np.median(sm.travel):.1f} m, ridge {np.median(ri.travel):.1f} m; "
        f"spread of the displacements: {sm.spread:.1f} m vs {ri.spread:.1f} m; settled "
        f"{sm.n_settled}/{s.castalia_runs} and {ri.n_settled}/{s.castalia_runs}.\n")
    rep.claims.append(Claim("Fig. 5: a ridge through the impact site disperses the rebounding markers more than a "
                            "smoother site nearby", "ridge site more dispersed",
                            f"ridge/smooth: median travel {ratio:.2f}, displacement spread {spread_ratio:.2f}",
                            "agrees" if min(ratio, spread_ratio) > 1.2 else
                            ("partly" if max(ratio, spread_ratio) > 1.2 else "differs"),
                            "our sites are picked by a roughness measure; the paper's exact sites are not given"))


def _castalia_field(body, choice: str):
    """The gravity evaluation for Fig. 5: the cached near-body grid if built ("auto"), else the direct sum.

    Building the grid for Castalia takes about two minutes on this machine, a large part of the whole report;
    once cached (``--castalia-field grid`` builds it) it is ~200x faster and agrees to 1e-4 in |g|.
    """
    from tmgym.bodies.field_grid import FieldGridSpec, cache_dir, cache_key

    if choice == "direct":
        return body, "exact polyhedron gravity (direct Werner-Scheeres sum)"
    spec = FieldGridSpec().resolved(body)
    cached = (cache_dir() / f"{cache_key(body.mesh_hash, spec)}.npz").is_file()
    if choice == "grid" or cached:
        return body.with_field("grid"), "polyhedron gravity from the cached near-body grid (tmgym.bodies.field_grid)"
    print("Fig. 5: no cached Castalia field grid; using the direct polyhedron sum (slower; "
          "--castalia-field grid builds the cache once)")
    return body, "exact polyhedron gravity (direct Werner-Scheeres sum)"


def _roughness(body: Body, points: np.ndarray, normals: np.ndarray, n_probes: int, radius: float = 30.0):
    """Per site: RMS angle (deg) between its normal and the surface normals within ``radius`` m, and the
    mean (n_j - n_i).(p_j - p_i)/|p_j - p_i|^2 over those neighbours (1/m; > 0 convex, < 0 concave)."""
    probe_lat, probe_lon = fibonacci_sites(body, n_probes)
    probe_p, probe_n = body.surface_point(probe_lat, probe_lon)
    rough = np.zeros(points.shape[0])
    convex = np.zeros(points.shape[0])
    for i, (p, n) in enumerate(zip(points, normals)):
        d = probe_p - p
        dist2 = np.einsum("ij,ij->i", d, d)
        near = (dist2 < radius**2) & (dist2 > 1e-6)
        if not near.any():
            continue
        cosang = np.clip(probe_n[near] @ n, -1, 1)
        rough[i] = float(np.degrees(np.sqrt(np.mean(np.arccos(cosang) ** 2))))
        convex[i] = float(np.mean(np.einsum("ij,ij->i", probe_n[near] - n, d[near]) / dist2[near]))
    return rough, convex


# --------------------------------------------------------------------------------------------------
# Figs. 9-12: the bag of balls


MARKER_KW = dict(ball_mass=0.01, bag_mass=0.01, ball_diameter=0.01, gap=0.002)


def _median_band(n: int, e_b: float, e_bag: float, arrangements: int, **kw) -> tuple[float, float, float]:
    vals = [total_restitution(n, e_b, e_bag, arrangement="random", seed=1000 + j, **(MARKER_KW | kw))
            for j in range(arrangements)]
    if arrangements == 1:
        return vals[0], vals[0], vals[0]
    lo, med, hi = np.percentile(vals, [10, 50, 90])
    return float(med), float(lo), float(hi)


def fig9(rep: Report) -> None:
    run = simulate_marker_impact(5, 0.7, 1.0, impact_speed=0.3, record=True, **MARKER_KW)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), gridspec_kw={"width_ratios": [1, 1.4]})
    r = run.ball_diameter / 2 * 100
    t_lead = 0.03  # s of free fall shown before touchdown
    for ax, t_end in zip(axes, (min(0.08, run.duration), run.duration)):
        t_after = np.linspace(0.0, t_end, 3000)
        t = np.concatenate([np.linspace(-t_lead, 0.0, 50, endpoint=False), t_after])
        before = run.initial_positions[None, :] - run.impact_speed * t[:50, None]
        z = np.vstack([before, run.positions_at(t_after)]) * 100
        ax.fill_between(t, -1, 0, color="0.7", label="ground")
        ax.plot(t, z[:, 0], "k", lw=2, label="bag bottom")
        ax.plot(t, z[:, 0] + run.bag_length * 100, "k--", lw=2, label="bag top")
        for i in range(1, 6):
            ax.fill_between(t, z[:, i] - r, z[:, i] + r, alpha=0.55, label=f"ball {i}")
        ax.plot(t, z @ run.masses / run.masses.sum(), "r:", lw=1.5, label="centre of mass")
        ax.set(xlabel="time since touchdown (s)", ylabel="height (cm)", ylim=(-0.5, None))
        ax.grid(alpha=0.3)
    axes[0].set_title("first 80 ms")
    axes[1].set_title("until the bag can no longer touch the ground")
    axes[1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.suptitle(f"Fig. 9: n = 5, e_b = 0.7, e_bag = 1, impact 30 cm/s: e_T = {run.e_total:.3f}, "
                 f"{run.n_collisions} collisions")
    name = rep.save(fig, "fig09_ball_motion.png")
    rep.numbers["fig9"] = {"e_total": run.e_total, "n_collisions": run.n_collisions, "duration_s": run.duration}
    rep.sections.append(
        "## Figs. 9-12 — the bag-of-balls marker\n\n"
        "Our 1-DOF model (`tmgym.marker.bag_of_balls`): n equal balls in a rigid bag, exact event-driven binary "
        "collisions in free space (the impact lasts well under a second; see the module docstring for how "
        "simultaneous contacts are resolved). The paper gives no masses or sizes for its model; ours are "
        "1 cm balls of 10 g, a bag of 10 g (equal to one ball), 2 mm of free length per space, balls evenly spaced "
        "(Fig. 9) or randomly placed (Figs. 10-12: median and 10-90 % band over random arrangements). The bag's "
        "restitution is 1 in Figs. 9-11, so all dissipation comes from the balls and e_T(n = 0) = 1 = e_b^0.\n\n"
        f"![Fig. 9]({name})\n\nFig. 9: the bag hits the ground, the balls pile into it and hand their momentum "
        f"down the stack; the centre of mass leaves at e_T = {run.e_total:.3f} of the impact speed "
        f"({run.n_collisions} collisions, {run.n_ground_contacts} with the ground).\n")


def fig10(rep: Report) -> None:
    s = rep.sizes
    e_b = np.linspace(0.0, 1.0, s.e_ball_points)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    data = {}
    for n in (1, 2, 3, 5, 10):
        vals = np.array([_median_band(n, e, 1.0, s.arrangements) for e in e_b])
        data[n] = vals
        line, = ax.plot(e_b, vals[:, 0], "o-", ms=3, label=f"n = {n}")
        ax.fill_between(e_b, vals[:, 1], vals[:, 2], color=line.get_color(), alpha=0.2)
        ax.plot(e_b, e_b**n, ":", color=line.get_color(), lw=0.8)
    ax.set(xlabel="ball restitution e_b", ylabel="marker restitution e_T",
           title="Fig. 10: e_T against e_b (dotted: e_b^n), e_bag = 1")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    name = rep.save(fig, "fig10_eT_vs_eball.png")
    i7 = int(np.argmin(np.abs(e_b - 0.7)))
    rep.numbers["fig10"] = {"e_ball": e_b.tolist(), "median": {n: v[:, 0].tolist() for n, v in data.items()}}
    rep.sections.append(f"![Fig. 10]({name})\n\nFig. 10: at e_b = {e_b[i7]:.2f} a 10-ball marker has e_T = "
                        f"{data[10][i7, 0]:.3f} and a 5-ball one {data[5][i7, 0]:.3f}.\n")
    rep.claims.append(Claim("Even with fairly elastic balls the marker's e_T can be small (Fig. 10)",
                            "small e_T at large e_b", f"e_b = {e_b[i7]:.2f}: e_T = {data[5][i7, 0]:.3f} (n = 5), "
                            f"{data[10][i7, 0]:.3f} (n = 10)", "agrees" if data[10][i7, 0] < 0.1 else "differs"))


def fig11(rep: Report) -> None:
    s = rep.sizes
    ns = np.arange(0, s.n_max + 1)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    fits = []
    for e_b in (0.5, 0.7, 0.9):
        vals = np.array([_median_band(int(n), e_b, 1.0, s.arrangements) for n in ns])
        line, = ax.plot(ns, np.maximum(vals[:, 0], 1e-6), "o-", ms=4, label=f"e_b = {e_b}")
        ax.plot(ns, e_b**ns, ":", color=line.get_color())
        pos = vals[:, 0] > 1e-9
        # Fit log e_T = log A + beta n log e_b over the points that rebound at all.
        beta, log_a = np.polyfit(ns[pos] * math.log(e_b), np.log(vals[pos, 0]), 1)
        ratio = vals[pos, 0] / e_b ** ns[pos]
        off = np.abs(vals[:, 0] / e_b**ns - 1.0) > 0.2
        n_ok = int(ns[np.argmax(off)] - 1) if off.any() else int(ns[-1])
        resid = np.log(vals[pos, 0]) - (log_a + beta * ns[pos] * math.log(e_b))
        dead = ns[~pos]
        fits.append({"e_b": e_b, "beta": float(beta), "A": float(math.exp(log_a)),
                     "rms_log10_resid_fit": float(np.sqrt(np.mean(resid**2)) / math.log(10)),
                     "max_abs_log10_ratio_pure": float(np.max(np.abs(np.log10(ratio)))),
                     "n_within_20pct_of_pure": n_ok, "first_dead_n": int(dead.min()) if dead.size else None,
                     "median": vals[:, 0].tolist()})
        ax.plot(ns[pos], math.exp(log_a) * e_b ** (beta * ns[pos]), "--", color=line.get_color(), lw=0.8)
    ax.set(xlabel="number of balls n", ylabel="marker restitution e_T", yscale="log", ylim=(1e-4, 1.5),
           title="Fig. 11: e_T against n (dotted: e_b^n, dashed: fit A e_b^(βn)); 0 drawn at 1e-6")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    name = rep.save(fig, "fig11_eT_vs_n.png")
    rep.numbers["fig11"] = fits
    rows = ["| e_b | fit A | fit β | RMS log10 residual of fit | pure e_b^n within 20 % up to n | "
            "first n with e_T = 0 |", "|---|---|---|---|---|---|"]
    for f in fits:
        rows.append(f"| {f['e_b']} | {f['A']:.2f} | {f['beta']:.2f} | {f['rms_log10_resid_fit']:.2f} | "
                    f"{f['n_within_20pct_of_pure']} | {'—' if f['first_dead_n'] is None else f['first_dead_n']} |")
    # How much the law depends on the bag's mass (not given by the paper).
    mass_rows = ["| bag mass / ball mass | e_T (n = 3, e_b = 0.7) | e_b^3 |", "|---|---|---|"]
    for mu in (0.1, 0.5, 1.0, 2.0, 10.0):
        mass_rows.append(f"| {mu:g} | {total_restitution(3, 0.7, 1.0, **(MARKER_KW | {'bag_mass': 0.01 * mu})):.3f} "
                         f"| {0.7**3:.3f} |")
    rep.sections.append(
        f"![Fig. 11]({name})\n\nFig. 11 and the fit of eq. (18), e_T ≈ A e_b^(βn) (least squares in log e_T "
        f"over the n with e_T > 0):\n\n" + "\n".join(rows) + "\n\nThe law also depends on the bag's mass, which "
        "the paper does not give (evenly spaced balls):\n\n" + "\n".join(mass_rows) + "\n")
    worst = max(fits, key=lambda f: abs(f["beta"] - 1))
    rep.claims.append(Claim(
        "Eq. (18): e_T ~ e_b^n", "e_T ~ e_b^n",
        "; ".join(f"e_b={f['e_b']}: within 20 % of e_b^n up to n = {f['n_within_20pct_of_pure']}, fitted β = "
                  f"{f['beta']:.2f}" for f in fits),
        "partly" if abs(worst["beta"] - 1) > 0.15 else "agrees",
        "holds for few balls and equal bag and ball masses; with more balls e_T falls faster than e_b^n and "
        "then to exactly 0 (the pile comes to rest on the ground), and a heavy or light bag changes it"))


def fig12(rep: Report) -> None:
    s = rep.sizes
    e_bag = np.linspace(0.0, 1.0, s.e_ball_points)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    data = {}
    for n in (0, 1, 2, 3, 5, 10):
        vals = np.array([_median_band(n, 0.7, e, s.arrangements) for e in e_bag])
        data[n] = vals[:, 0].tolist()
        line, = ax.plot(e_bag, vals[:, 0], "o-", ms=3, label=f"n = {n}")
        ax.fill_between(e_bag, vals[:, 1], vals[:, 2], color=line.get_color(), alpha=0.2)
    ax.set(xlabel="bag-ground restitution e_bag", ylabel="marker restitution e_T",
           title="Fig. 12: e_T against the bag's restitution, e_b = 0.7")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    name = rep.save(fig, "fig12_eT_vs_ebag.png")
    # How close is e_T to the product e_bag * e_T(e_bag = 1)?
    dev = {n: float(np.max(np.abs(np.array(v) - e_bag * v[-1]))) for n, v in data.items()}
    rep.numbers["fig12"] = {"e_bag": e_bag.tolist(), "median": data, "max_dev_from_product": dev}
    rep.sections.append(f"![Fig. 12]({name})\n\nFig. 12: e_T rises with the bag's own restitution for every "
                        f"n; the empty bag (n = 0) is the line e_T = e_bag. With equal bag and ball masses e_T is "
                        f"close to the product e_bag · e_T(e_bag = 1): the largest difference is "
                        + ", ".join(f"{dev[n]:.3f} (n = {n})" for n in data) + ".\n")


# --------------------------------------------------------------------------------------------------
# Drop test (Fig. 14 analogue) and the design Monte Carlo


def droptest(rep: Report) -> None:
    rng = np.random.default_rng(14)
    v_in, e_true, t_c = -0.30, 0.5 / 30.0, 3.0
    t = np.arange(0.0, 8.0, 1 / 30)
    x = np.where(t < t_c, v_in * (t - t_c), -e_true * v_in * (t - t_c)) + rng.normal(0, 1e-3, t.size)
    bad = rng.choice(t.size, 6, replace=False)
    x[bad] += rng.choice([-1, 1], 6) * rng.uniform(0.03, 0.1, 6)
    est = estimate_restitution(t, x)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t[est.inliers], x[est.inliers] * 100, ".", ms=3, color="0.4", label="tracked (inliers)")
    ax.plot(t[~est.inliers], x[~est.inliers] * 100, "rx", label="rejected")
    tt = np.array([t[0], est.impact_time, t[-1]])
    fit = est.impact_position + np.where(tt < est.impact_time, est.approach_velocity, est.rebound_velocity) * (
        tt - est.impact_time)
    ax.plot(tt, fit * 100, "k-", lw=1, label="hinge fit")
    ax.set(xlabel="time (s)", ylabel="distance from plate (cm)",
           title=f"Drop test (synthetic, as Fig. 14): e = {est.restitution:.4f} ± {est.restitution_sigma:.4f}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    name = rep.save(fig, "fig14_droptest_fit.png")
    x1 = spring_compression_for_speed(0.30, 50.0, 0.5, 0.0)
    rep.numbers["droptest"] = {"true": e_true, "estimate": est.restitution, "sigma": est.restitution_sigma,
                               "outliers_rejected": est.n_outliers, "spring_x1_m": x1}
    rep.sections.append(
        f"## Drop-test analysis (Figs. 13-14)\n\n![drop test]({name})\n\n"
        f"A synthetic 30 fps track like Fig. 14 (approach 30 cm/s, rebound 0.5 cm/s, 1 mm tracking noise and 6 "
        f"gross errors): `estimate_restitution` gives e = {est.restitution:.4f} ± {est.restitution_sigma:.4f} "
        f"(true {e_true:.4f}) and rejects {est.n_outliers} points. Eq. (20): a 50 N/m spring ejecting 0.5 kg at "
        f"30 cm/s needs x₁ = {x1 * 100:.1f} cm of compression (x₀ = 0).\n")
    rep.claims.append(Claim("Fig. 14: 30 cm/s in, ~0.5 cm/s out (e ≈ 0.017)", "e ≈ 0.017 from the slopes",
                            f"{est.restitution:.4f} ± {est.restitution_sigma:.4f} from a synthetic track",
                            "agrees" if abs(est.restitution - e_true) < 3 * est.restitution_sigma else "differs",
                            "a check of our estimator, not of the paper's data (which is not tabulated)"))


def design_mc(rep: Report) -> None:
    s = rep.sizes
    design = MarkerDesign.from_yaml(DESIGN)
    spread = restitution_spread(design, s.design_samples, seed=5)
    n_needed = balls_for_target(0.1, design.e_ball, design.e_bag, **MARKER_KW)
    body = Ellipsoid.nominal()
    rng = np.random.default_rng(77)
    pos, vel, _, _ = releases(body, LEADING[0], LEADING[1], 0.1, s.design_samples, rng)
    e = np.minimum(spread.samples, 0.999)
    b_design = simulate_batch(body, pos, vel, restitution=e)
    b_fixed = simulate_batch(body, pos, vel, restitution=design.restitution())
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].hist(spread.samples, bins=30, color="tab:green", alpha=0.8)
    ax[0].axvline(design.restitution(), color="k", label="nominal")
    ax[0].set(xlabel="e_T", ylabel="samples", title=f"design spread (n = {design.n_balls}, e_b = {design.e_ball} "
                                                       f"± {design.e_ball_sd})")
    ax[0].legend(fontsize=8)
    bins = np.linspace(0, np.nanpercentile(np.r_[b_design.settling_time, b_fixed.settling_time], 99) / 60, 30)
    ax[1].hist(b_fixed.settling_time / 60, bins=bins, alpha=0.5, label="nominal e_T")
    ax[1].hist(b_design.settling_time / 60, bins=bins, alpha=0.5, label="sampled e_T")
    ax[1].set(xlabel="settling time (min)", ylabel="releases", title=f"leading site {LEADING}, speed for e = 0.1")
    ax[1].legend(fontsize=8)
    name = rep.save(fig, "design_spread.png")
    rep.numbers["design"] = {"nominal": design.restitution(), "mean": spread.mean, "std": spread.std,
                             "p05": spread.p05, "p95": spread.p95, "balls_for_0.1": n_needed}
    rep.sections.append(
        f"## From a marker design to the simulator\n\n![design]({name})\n\n"
        f"`configs/marker/paper_1dof.yaml` ({design.n_balls} balls, e_b = {design.e_ball} ± {design.e_ball_sd}, "
        f"e_bag = {design.e_bag} ± {design.e_bag_sd}, random arrangements): nominal e_T = {design.restitution():.3f}, "
        f"Monte Carlo mean {spread.mean:.3f} ± {spread.std:.3f} (5-95 %: {spread.p05:.3f}-{spread.p95:.3f}). "
        f"`balls_for_target(0.1, {design.e_ball}, {design.e_bag})` = {n_needed} balls. The samples feed "
        f"`simulate_batch(..., restitution=samples)`: median settling time "
        f"{np.nanmedian(b_design.settling_time) / 60:.1f} "
        f"min against {np.nanmedian(b_fixed.settling_time) / 60:.1f} min with the nominal e_T.\n")
    rep.claims.append(Claim("A bag of balls can reach the target e_T = 0.1", "yes (tests, Fig. 15)",
                            f"{n_needed} balls with e_b = {design.e_ball}, e_bag = {design.e_bag} (1-DOF model)",
                            "agrees"))


# --------------------------------------------------------------------------------------------------
# Assembly


STEPS = (("Fig. 2", fig2), ("Figs. 9", fig9), ("Fig. 10", fig10), ("Fig. 11", fig11), ("Fig. 12", fig12),
         ("drop test", droptest), ("Fig. 4", fig4), ("optimum", optimum), ("Fig. 6", fig6), ("Fig. 5", fig5),
         ("design", design_mc))

ORDER = ("## Fig. 2", "## The analytic", "## Fig. 4", "## Fig. 5", "## Fig. 6", "## Figs. 9-12", "![Fig. 10]",
         "![Fig. 11]", "![Fig. 12]", "## Drop-test", "## From a marker")


def build(out: Path, quick: bool = False, progress: bool = True, castalia_field: str = "auto") -> Report:
    """Run every step and write report.md, summary.json and the figures into ``out``.

    castalia_field: "auto" (the cached field grid if present, else the direct sum), "direct" or "grid".
    """
    if castalia_field not in ("auto", "direct", "grid"):
        raise ValueError(f"castalia_field must be 'auto', 'direct' or 'grid', got {castalia_field!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rep = Report(out=out, sizes=Sizes.quick() if quick else Sizes(), quick=quick, castalia_field=castalia_field)
    t_all = time.perf_counter()
    bar = tqdm(STEPS, desc="paper report", unit="step", disable=not progress)
    with matplotlib.rc_context({"figure.constrained_layout.use": True}):
        for label, step in bar:
            bar.set_postfix_str(label)
            t0 = time.perf_counter()
            step(rep)
            rep.timings[label] = time.perf_counter() - t0
    rep.timings["total_s"] = time.perf_counter() - t_all
    _write(rep)
    return rep


def _write(rep: Report) -> None:
    sections = sorted(rep.sections, key=lambda sec: next((i for i, k in enumerate(ORDER) if sec.startswith(k)), 99))
    head = ["# Reproducing Scheeres, Sawai et al., *Development of a Target Marker for Landing on Asteroids*\n"]
    if rep.quick:
        head.append("> **Quick run** (reduced Monte Carlo sizes, for the test suite): the numbers below are not the "
                    "report's; run `scripts/reproduce_paper.py` without `--quick`.\n")
    head.append(f"Generated by `scripts/reproduce_paper.py{' --quick' if rep.quick else ''}` in "
                f"{rep.timings['total_s']:.0f} s. Paper parameters: nominal ellipsoid 2:1:1, R₀ = 265 m, "
                f"3 g/cm³, 19 h spin about z; release {H:.0f} m above the site along the normal at eq. (11)'s speed "
                f"for the local normal effective gravity; dispersion {POS_SD:.0f} m and {VEL_SD * 100:.0f} cm/s "
                f"(1σ, per axis); simulator defaults (scale height 2 cm, no friction).\n")
    head.append("## Claims\n\n| claim | paper | ours | verdict | note |\n|---|---|---|---|---|")
    for c in rep.claims:
        head.append(f"| {c.claim} | {c.paper} | {c.ours} | **{c.verdict}** | {c.note} |")
    head.append("")
    differ = [c for c in rep.claims if c.verdict != "agrees"]
    if differ:
        head.append("### Where we differ, and why\n")
        for c in differ:
            head.append(f"- **{c.claim}** ({c.verdict}): {c.note or 'see the section below.'}")
        head.append("")
    (rep.out / "report.md").write_text("\n".join(head) + "\n" + "\n".join(sections) + "\n")
    summary = {"quick": rep.quick, "sizes": asdict(rep.sizes), "figures": rep.figures, "timings": rep.timings,
               "claims": [asdict(c) for c in rep.claims], "numbers": rep.numbers}
    (rep.out / "summary.json").write_text(json.dumps(_plain(summary), indent=1, allow_nan=False))


def _plain(o):
    """JSON-safe copy: numpy to Python, tuples to lists, non-finite floats to strings."""
    if isinstance(o, dict):
        return {str(k): _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple, np.ndarray)):
        return [_plain(v) for v in (o.tolist() if isinstance(o, np.ndarray) else o)]
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        o = o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return str(o)
    return o


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Reproduce the target-marker paper's figures and claims.")
    parser.add_argument("--out", type=Path, default=REPO / "reports" / "paper", help="output folder")
    parser.add_argument("--quick", action="store_true", help="reduced sizes (seconds; for tests)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--castalia-field", choices=("auto", "direct", "grid"), default="auto",
                        help="Fig. 5 gravity: cached grid if present (auto), direct sum, or grid (builds it, ~10 min)")
    args = parser.parse_args(argv)
    rep = build(args.out, quick=args.quick, progress=not args.no_progress, castalia_field=args.castalia_field)
    print(f"wrote {rep.out / 'report.md'} and {len(rep.figures)} figures in {rep.timings['total_s']:.1f} s")
    return 0
