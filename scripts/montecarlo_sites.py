"""A quick look at the simulator: a Monte Carlo of marker releases at a few sites of the nominal body.

Prints a per-site summary table and writes the paper's Fig. 6 (settling time against the
distance travelled from the first impact) as ``reports/demo/fig6_scatter.png``.

    .venv/bin/python scripts/montecarlo_sites.py [--releases 300] [--out reports/demo]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tmgym import analytic  # noqa: E402
from tmgym.bodies import Ellipsoid  # noqa: E402
from tmgym.sim import simulate_batch  # noqa: E402

SITES = [(0.0, 0.0), (0.0, 45.0), (0.0, -45.0), (0.0, 90.0), (45.0, 30.0), (-30.0, -120.0), (80.0, 0.0)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--releases", type=int, default=300, help="Monte Carlo releases per site")
    ap.add_argument("--restitution", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("reports/demo"))
    args = ap.parse_args()

    body = Ellipsoid.nominal()
    e = args.restitution
    rng = np.random.default_rng(args.seed)
    print(f"{body}\n{args.releases} releases per site, e = {e}, 100 m, eq. (11) speed, "
          "dispersion 10 m / 1 cm/s per axis\n")
    print("| lat | lon | g_n (mm/s^2) | V_r* (cm/s) | T* eq.12 (min) | mean T (min) | p95 T (min) | "
          "mean travel (m) | settled |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    fig, ax = plt.subplots(figsize=(7, 5))
    for lat, lon in SITES:
        p, n = body.surface_point(lat, lon)
        g = -n @ body.effective_gravity(p)
        v = analytic.optimal_release_speed(100.0, g, e)
        pos = p + 100.0 * n + rng.normal(0.0, 10.0, (args.releases, 3))
        vel = -v * n + rng.normal(0.0, 0.01, (args.releases, 3))
        r = simulate_batch(body, pos, vel, e)
        ok = r.settled
        t_min = r.settling_time[ok] / 60.0
        travel = r.travel_after_first_impact[ok]
        print(f"| {lat:.0f} | {lon:.0f} | {g * 1e3:.4f} | {v * 100:.2f} | "
              f"{analytic.optimal_settling_time(100.0, g, e) / 60:.2f} | {t_min.mean():.2f} | "
              f"{np.percentile(t_min, 95):.2f} | {travel.mean():.2f} | {ok.mean():.0%} |")
        ax.scatter(travel, t_min, s=6, alpha=0.6, label=f"({lat:.0f}, {lon:.0f})")
    ax.set_xlabel("distance from first impact to rest (m)")
    ax.set_ylabel("settling time (min)")
    ax.set_title(f"Nominal ellipsoid, e = {e}: settling time vs lateral travel (cf. paper Fig. 6)")
    ax.legend(title="site (lat, lon)", fontsize=8)
    ax.grid(alpha=0.3)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "fig6_scatter.png"
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"\nwrote {path}")


if __name__ == "__main__":
    main()
