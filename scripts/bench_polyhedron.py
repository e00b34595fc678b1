"""Benchmarks of the polyhedron body (issue #3), printed as Markdown for docs/benchmarks.md.

1. Direct Werner-Scheeres gravity on Castalia (4,092 faces) at N points: tmgym vs polyhedral-gravity
   (parallel), same points, same threads, same run.
2. One marker trajectory (e = 0.1, released 100 m above a site at the paper's eq. (11) speed) on
   Castalia with the precomputed field, vs the same release on the nominal ellipsoid (and with the
   direct field, for reference). Single thread, medians over sites and repeats.
3. Per-call cost of gravity and of the surface function near the surface.
4. The precomputed field: build time, size, and its error against the direct sum, at the build's own points and
   at ``--error-points`` independent flight points (another seed).

    .venv/bin/python scripts/bench_polyhedron.py            # full (100,000 points, 24 sites)
    .venv/bin/python scripts/bench_polyhedron.py --quick    # smaller sizes, for a smoke run

The Castalia grid is read from the cache (~/.cache/tmgym or $TMGYM_CACHE_DIR) or built once.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

SHAPE = Path(__file__).resolve().parents[1].parent / "shared" / "shapes" / "castalia.obj"
SMOOTH = {"near_radius": 0.0}  # the smooth precomputed field


def load_castalia():
    """The paper's Castalia: the radar model scaled to a 265 m mean radius, 3 g/cm^3, 19 h period (direct field)."""
    from tmgym.bodies import Polyhedron

    return Polyhedron.from_file(SHAPE, unit="km", density=3000.0, rotation_period=19 * 3600.0, mean_radius=265.0)


def coarse_field(mean_radius: float) -> dict:
    """Exact near terms on a lattice twice as coarse as the default (the default until 2026-12-17): half the memory,
    with a near radius that keeps ~1e-4, and the coarser levels as far from the surface as the default's."""
    h0 = mean_radius / 32.0
    return {"spacing": h0, "near_radius": 4.7 * h0, "far_margin": 1.4}


def _median_time(fn, repeats: int) -> tuple[float, list[float]]:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), times


def bench_direct(body, n: int, repeats: int) -> dict:
    import polyhedral_gravity as pg

    rng = np.random.default_rng(0)
    lat = rng.uniform(-90, 90, n)
    lon = rng.uniform(-180, 180, n)
    pts, nrm = body.surface_point(lat, lon)
    pts = pts + nrm * np.exp(rng.uniform(np.log(0.01), np.log(500.0), n))[:, None]
    poly = pg.Polyhedron((body.vertices, body.faces), body.density, integrity_check=pg.PolyhedronIntegrity.DISABLE)
    ev = pg.GravityEvaluable(poly)
    body.direct_field(pts[:10])
    ev(pts[:10], parallel=True)
    t_ours, ours = [], []
    t_pg = []
    for _ in range(repeats):  # interleaved, so both see the same machine load
        t = time.perf_counter()
        u, g = body.direct_field(pts)
        t_ours.append(time.perf_counter() - t)
        t = time.perf_counter()
        res = ev(pts, parallel=True)
        t_pg.append(time.perf_counter() - t)
    g_ref = np.array([r[1] for r in res])
    err = float(np.max(np.linalg.norm(g - g_ref, axis=1) / np.linalg.norm(g_ref, axis=1)))
    m_ours, m_pg = statistics.median(t_ours), statistics.median(t_pg)
    ratios = [b / a for a, b in zip(t_ours, t_pg)]
    return {"n": n, "ours_s": m_ours, "pg_s": m_pg, "ratio_median": statistics.median(ratios),
            "ours_pts_per_s": n / m_ours, "pg_pts_per_s": n / m_pg, "max_rel_diff": err,
            "all_ours": t_ours, "all_pg": t_pg}


def _releases(body, n_sites: int, e: float, height: float):
    from tmgym.bodies import fibonacci_sites, site_properties

    lat, lon = fibonacci_sites(body, 4 * n_sites)
    keep = np.abs(lat) < 60.0
    lat, lon = lat[keep][:n_sites], lon[keep][:n_sites]
    sp = site_properties(body, lat, lon)
    speed = (1.0 - e) * np.sqrt(height * sp.normal_gravity / (2.0 * e))  # the paper's eq. (11)
    return lat, lon, sp.point + height * sp.normal, -speed[:, None] * sp.normal


def bench_trajectories(bodies: dict, n_sites: int, repeats: int, e: float = 0.1, height: float = 100.0,
                       **tolerances) -> dict:
    """Single ``simulate`` calls per site; ``tolerances`` (rtol, atol) go to the simulator.

    The bodies take turns round after round (a round: every body, every site once), so that all of them see the
    same machine load. Per body: the median over sites of the median over rounds, and each round's median over
    sites (``round_s``), from which ratios per round show the spread.
    """
    from tmgym.sim import simulate

    out, releases = {}, {}
    for name, body in bodies.items():
        _, _, p0, v0 = _releases(body, n_sites, e, height)
        releases[name] = (p0, v0)
        runs = [simulate(body, p0[i], v0[i], restitution=e, **tolerances) for i in range(len(p0))]  # compiles too
        out[name] = {"steps": statistics.median(r.n_steps for r in runs), "n": len(runs),
                     "settled": sum(r.status == "settled" for r in runs)}
    times = {name: np.empty((repeats, len(releases[name][0]))) for name in bodies}
    for rep in range(repeats):
        for name, body in bodies.items():
            p0, v0 = releases[name]
            for i in range(len(p0)):
                t = time.perf_counter()
                simulate(body, p0[i], v0[i], restitution=e, **tolerances)
                times[name][rep, i] = time.perf_counter() - t
    for name, t in times.items():
        out[name].update(median_s=float(np.median(np.median(t, axis=0))), per_site=np.median(t, axis=0).tolist(),
                         round_s=np.median(t, axis=1).tolist())
    return out


def bench_calls(bodies: dict, n: int = 20000) -> dict:
    from numba import njit

    from tmgym._borrow import borrowed
    from tmgym.bodies import kernel as K

    @njit
    def g_loop(model, pts):
        m = borrowed(model)  # as the engine does: no reference counting in the loop
        s = 0.0
        for i in range(pts.shape[0]):
            gx, gy, gz = K.gravity(m, pts[i, 0], pts[i, 1], pts[i, 2])
            s += gx
        return s

    @njit
    def f_loop(model, pts):
        m = borrowed(model)
        s = 0.0
        for i in range(pts.shape[0]):
            s += K.surface_function(m, pts[i, 0], pts[i, 1], pts[i, 2])
        return s

    out = {}
    rng = np.random.default_rng(1)
    for name, body in bodies.items():
        lat = rng.uniform(-60, 60, n)
        lon = rng.uniform(-180, 180, n)
        p, nrm = body.surface_point(lat, lon)
        pts = np.ascontiguousarray(p + nrm * rng.uniform(0.0, 50.0, (n, 1)))
        m = body.kernel_model()
        k = n if "direct" not in name else max(200, n // 50)
        g_loop(m, pts[:2])
        f_loop(m, pts[:2])
        tg = min(_median_time(lambda: g_loop(m, pts[:k]), 7)[1])
        tf = min(_median_time(lambda: f_loop(m, pts[:k]), 7)[1])
        out[name] = {"gravity_us": tg / k * 1e6, "surface_function_us": tf / k * 1e6}
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--sites", type=int, default=24)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--direct-repeats", type=int, default=3, help="repeats of the (slow) direct-gravity comparison")
    ap.add_argument("--skip", nargs="*", default=[], choices=["direct", "trajectories", "calls"])
    ap.add_argument("--rtol", type=float, default=None, help="integrator tolerance (default: the simulator's)")
    ap.add_argument("--atol", type=float, default=None)
    ap.add_argument("--error-points", type=int, default=20_000,
                    help="independent random flight points (seed 777) at which each field's error is measured")
    ap.add_argument("--coarse", action="store_true",
                    help="also time the coarse exact field (spacing R/32; ~70 MiB, built once in ~2 min)")
    args = ap.parse_args(argv)
    if args.quick:
        args.points, args.sites, args.repeats, args.direct_repeats, args.error_points = 10_000, 6, 3, 2, 2_000
    if not SHAPE.is_file():
        raise SystemExit(f"needs the Castalia shape model at {SHAPE}")

    from tmgym._parallel import default_threads
    from tmgym.bodies import Ellipsoid
    from tmgym.bodies.field_grid import FieldGridSpec, load_or_build, measure_error, sample_flight_points

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"tmgym threads {default_threads()}; load average {os.getloadavg()[0]:.1f}")
    castalia = load_castalia()
    fields = {"Castalia, grid": ("default FieldGridSpec: exact near terms, spacing R/64", {}),
              "Castalia, smooth grid": ("smooth: FieldGridSpec(near_radius=0)", SMOOTH)}
    if args.coarse:
        fields["Castalia, coarse grid"] = ("coarse: spacing R/32, near_radius 4.7 h0",
                                           coarse_field(castalia.mean_radius))
    for label, kw in fields.values():
        t = time.perf_counter()
        grid = load_or_build(castalia, FieldGridSpec(**kw))
        t_grid = time.perf_counter() - t
        print(f"\n### Precomputed field (Castalia, {label})\n\n{grid.summary()}\n"
              f"load_or_build here: {t_grid:.1f} s; errors vs the direct sum: {grid.errors}", flush=True)
        if args.error_points > 0:
            spec = grid.spec
            pts = sample_flight_points(castalia, args.error_points, spec.max_height, spec.inner_depth, seed=777)
            err = measure_error(castalia, grid, args.error_points, pts)
            print(f"at {args.error_points} independent flight points (seed 777): max rel. error of g "
                  f"{err['g_rel_max']:.3g} (outside the body {err['g_rel_max_outside']:.3g}, below the surface "
                  f"{err['g_rel_max_inside']:.3g}, on a neighbouring cell {err['g_rel_max_outside_neighbour']:.3g}), "
                  f"median {err['g_rel_median']:.2g}; of U {err['u_rel_max']:.3g}", flush=True)
    fielded = {name: castalia.with_field("grid", **kw) for name, (_, kw) in fields.items()}

    if "direct" not in args.skip:
        _print_direct(bench_direct(castalia, args.points, args.direct_repeats))
    if "trajectories" not in args.skip:
        _print_trajectories(castalia, fielded, args)
    if "calls" not in args.skip:
        calls = bench_calls({"nominal ellipsoid": Ellipsoid.nominal(), **fielded, "Castalia, direct": castalia})
        print("\n### Per call, points 0-50 m above the surface (compiled loop, one thread)\n")
        print("| body | gravity us | surface function us |\n|---|---:|---:|")
        for name, r in calls.items():
            print(f"| {name} | {r['gravity_us']:.2f} | {r['surface_function_us']:.2f} |")


def _print_direct(d: dict) -> None:
    print(f"\n### Direct gravity, {d['n']:,} points, Castalia (4,092 faces)\n")
    print("| code | median s | points/s |\n|---|---:|---:|")
    print(f"| tmgym `Polyhedron.direct_field` | {d['ours_s']:.3f} | {d['ours_pts_per_s']:,.0f} |")
    print(f"| polyhedral-gravity 3.3.1, parallel | {d['pg_s']:.3f} | {d['pg_pts_per_s']:,.0f} |")
    print(f"\nmedian of per-repeat ratios: **{d['ratio_median']:.2f}x**; max rel. difference |g| {d['max_rel_diff']:.1e}; "
          f"all tmgym {['%.3f' % x for x in d['all_ours']]}, all pg {['%.3f' % x for x in d['all_pg']]}", flush=True)


def _print_trajectories(castalia, fielded: dict, args) -> None:
    from tmgym.bodies import Ellipsoid

    bodies = {"nominal ellipsoid": Ellipsoid.nominal(), **fielded}
    tol = {k: v for k, v in (("rtol", args.rtol), ("atol", args.atol)) if v is not None}
    tr = bench_trajectories(bodies, args.sites, args.repeats, **tol)
    tr_direct = bench_trajectories({"Castalia, direct": castalia}, max(2, args.sites // 6), 1, **tol)
    tr.update(tr_direct)
    base = tr["nominal ellipsoid"]["median_s"]
    base_rounds = np.array(tr["nominal ellipsoid"]["round_s"])
    print(f"\n### One trajectory, e = 0.1, released 100 m above a site at eq. (11) speed (single call, median over "
          f"sites of the median of {args.repeats} interleaved rounds; tolerances {tol or 'default'})\n")
    print("| body | sites | settled | steps (median) | median ms | ratio to ellipsoid | ratio per round (min-max) |\n"
          "|---|---:|---:|---:|---:|---:|---:|")
    for name, r in tr.items():
        rounds = np.array(r["round_s"])
        spread = (f"{(rounds / base_rounds).min():.2f}-{(rounds / base_rounds).max():.2f}"
                  if len(rounds) == len(base_rounds) else "-")
        print(f"| {name} | {r['n']} | {r['settled']} | {r['steps']:.0f} | {r['median_s'] * 1e3:.3f} | "
              f"{r['median_s'] / base:.2f} | {spread} |", flush=True)


if __name__ == "__main__":
    main()
