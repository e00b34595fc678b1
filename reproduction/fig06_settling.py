"""Fig. 6: settling time against the distance travelled, one release over each site of the nominal ellipsoid.

The paper released 5,000 markers at e = 0.1 from 100 m at eq. (11)'s speed over sites of the ellipsoid and found
settling times "on the order of 10 min or less, with some notable exceptions", the long ones all near the long
ends. We release once at each site of a Fibonacci lattice (uniform in direction) with the paper's dispersion, and
compare with eq. (12) evaluated at each site's own normal effective gravity.
"""

from __future__ import annotations

import math
import time

import matplotlib.pyplot as plt
import numpy as np

from reproduction.common import G_PAPER, H, Report, releases
from reproduction.verdicts import Bound, Claim, Rounded
from tmgym import analytic
from tmgym.bodies import Ellipsoid, fibonacci_sites
from tmgym.bodies.geodesy import surface_distance
from tmgym.sim import simulate_batch

#: a site is at a long end when |x| of its surface point exceeds this fraction of the long semi-axis
LONG_END_X = 0.75

SETTLING_10_MIN = Claim(
    "Settling times at e = 0.1 are on the order of 10 min or less, with some notable exceptions (Fig. 6)",
    "10 min or less, but for exceptions",
    "the 90th percentile of the settling time over the lattice sites (the slowest 10 % taken as the exceptions)",
    Rounded(10.0, 1.0, "min", or_less=True))
LONG_ENDS = Claim(
    "The long settling times are all for sites near the long end of the ellipsoid (Fig. 6)", "all near the long ends",
    f"the share of the slowest 5 % of releases that start at a long-end site (|x| > {LONG_END_X} a)",
    Bound(0.95, "", "'all', allowing one in twenty; partly when most of them are", above=True, partly=0.5))

def fig6(rep: Report) -> None:
    """Fig. 6's scatter, its statistics and the two settling-time claims."""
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
    long_end = x_frac > LONG_END_X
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
        f"{p90:.1f} min, maximum {np.max(tt):.1f} min; {within15 * 100:.1f} % within 15 min. Sites with |x| > {LONG_END_X} a "
        f"(the long ends) are {share_all * 100:.1f} % of all but {share_slow * 100:.0f} % of the slowest 5 %. "
        f"Distance from first impact: median {np.nanmedian(dist):.1f} m, 95th percentile "
        f"{np.nanpercentile(dist, 95):.1f} m. The {s.fig6_runs}-release `simulate_batch` call took "
        f"{rep.timings['fig6_simulate_batch_s']:.2f} s.\n")
    g = sp.normal_gravity
    t_eq12 = float(np.median(analytic.optimal_settling_time(H, g, e))) / 60
    t_paper_g = float(analytic.optimal_settling_time(H, G_PAPER, e)) / 60
    rep.numbers["fig6"]["eq12_median_min"] = t_eq12
    rep.judge(SETTLING_10_MIN, p90,
              f"median {p50:.1f} min, 90 % ≤ {p90:.1f} min, max {np.max(tt):.1f} min; eq. (12) at each site's own "
              f"normal gravity: median {t_eq12:.1f} min",
              f"the ellipsoid's normal effective gravity ({g.min() * 1e3:.2f}-{g.max() * 1e3:.2f} mm/s²) is "
              f"{'below' if np.median(g) < G_PAPER else 'not below'} the paper's {G_PAPER * 1e3:.3f} mm/s² "
              f"(T* ∝ g^-1/2), and eq. (12) at the paper's g already gives {t_paper_g:.1f} min at e = {e}")
    rep.judge(LONG_ENDS, share_slow,
              f"{share_slow * 100:.0f} % of the slowest 5 % (vs {share_all * 100:.1f} % of sites)",
              "the long ends are over-represented among the slowest by "
              f"{share_slow / share_all:.1f}×" if share_all > 0 else "")
