"""Fig. 4 and the leading/trailing asymmetry: Monte Carlo runs at mirror-image sites on the rotating ellipsoid.

The paper (section "Monte Carlo", Figs. 3-4) releases markers over a leading-edge site (longitude in (0, 90) deg)
and a trailing-edge one and finds that the leading cloud moves downstream while the trailing one stays compact,
more so at higher spin. We run both sites with the same dispersion draws, so that without rotation (the
control) their statistics are identical, at e = 0.5 and 0.1 and at several spin periods, and compare the median
surface distance from first impact to rest (bootstrap intervals).
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np

from reproduction.common import HOUR, LEADING, TRAILING, Report, SiteRun, boot_ratio, run_site
from reproduction.verdicts import Claim, Tally
from tmgym.bodies import Ellipsoid

LEADING_EDGE = Claim(
    "Leading-edge impacts show a clear downstream motion, trailing ones stay more tightly compacted (19 h; "
    "clear at e = 0.5, still visible at e = 0.1)", "leading travels further than trailing",
    "5 % bootstrap bound of the leading/trailing median-travel ratio at 19 h (one case each for e = 0.5 and 0.1)",
    Tally(1.0, "", "a bound of 1 or more is a difference the sampling does not explain; without rotation the "
          "mirror-image sites give 1", above=True, partly="any"))
FASTER_SPIN = Claim(
    "With faster rotation the asymmetry becomes more pronounced: the leading distribution spreads out, the "
    "trailing one keeps its close packing", "more pronounced at higher spin",
    "smallest factor by which the leading/trailing median-travel ratio changes from one spin period to the next "
    "faster one (one case each for e = 0.5 and 0.1)",
    Tally(1.0, "", "1 or more: the asymmetry does not fall at any step from 19 h to the fastest spin run",
          above=True, partly="any"))


def _plot_site_runs(ax, runs: dict[str, SiteRun], title: str) -> None:
    """Rest points and first impacts of the runs at one or two sites, in latitude and longitude."""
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
    """Fig. 4a/b (e = 0.5, 0.1 at 19 h), the asymmetry against spin rate, and the two rotation claims."""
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
        travel = boot_ratio(lead.travel, trail.travel, np.median, s.bootstrap, rng)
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
            tr = boot_ratio(lead.travel, trail.travel, np.median, s.bootstrap, rng)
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
    spread_ratio = [r["spread_ratio"] for r in nominal]
    rep.judge(LEADING_EDGE, [r["travel_ratio"][1] for r in nominal],
              "median travel lead/trail " + ", ".join(f"e={r['e']}: {r['travel_ratio'][0]:.2f} "
                                                      f"({r['travel_ratio'][1]:.2f}-{r['travel_ratio'][2]:.2f})"
                                                      for r in nominal)
              + "; without rotation " + ", ".join(f"{r['travel_ratio'][0]:.2f}" for r in control)
              + "; spread of the displacements lead/trail " + ", ".join(f"{x:.2f}" for x in spread_ratio),
              "same dispersion draws at mirror-image sites, so the no-rotation control gives 1. "
              + ("The difference is in how far the cloud is carried from the first impacts, not in its own size: the "
                 "scatter of the displacements about their mean is the same at both sites (within 10 %)"
                 if all(abs(x - 1) < 0.1 for x in spread_ratio) else
                 "The scatter of the displacements about their mean differs between the sites as well"))
    growth = []
    for e in (0.5, 0.1):
        a = [r for r in asym if r["e"] == e and not math.isinf(r["period_h"])]
        a.sort(key=lambda r: -r["period_h"])
        growth.append((e, [r["travel_ratio"][0] for r in a], [r["trail_travel"] for r in a]))
    periods = " → ".join(f"{p:g} h" for p in sorted([p for p in s.rotation_periods_h if not math.isinf(p)],
                                                      reverse=True))
    steps = [min(b / a for a, b in zip(g[1], g[1][1:])) if len(g[1]) > 1 else math.nan for g in growth]
    grows = [x >= 1.0 for x in steps]
    rep.judge(FASTER_SPIN, steps,
              f"periods {periods}: " + "; ".join(
                  f"e={e}: travel ratio " + " → ".join(f"{x:.2f}" for x in tr) + ", trailing travel "
                  + " → ".join(f"{x:.1f}" for x in tt) + " m" for e, tr, tt in growth),
              "; ".join(_spin_note(e, tt) for (e, _, tt), ok in zip(growth, grows) if not ok))


def _spin_note(e: float, trail_travel: list[float]) -> str:
    """Why the asymmetry at restitution e does not grow with spin, as far as the trailing travel shows it."""
    further = trail_travel[-1] > trail_travel[0]
    text = (f"e = {e}: the trailing cloud travels {'further' if further else 'less far'} at faster spin "
            f"({trail_travel[0]:.1f} → {trail_travel[-1]:.1f} m)")
    if further:
        text += (", as expected when the hops after the first are short: the Coriolis turn (∝ ω × flight time) "
                 "stays small while the lower effective gravity lengthens the hops at both sites")
    return text
