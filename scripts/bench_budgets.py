"""Cost of the simulator's compute budgets per body kind (issue #17): the wall-time bound of one release.

A release ends by "budget" after ``max_steps`` integration steps, ``max_impacts`` impacts or
``max_slide_steps`` slide steps, whichever comes first, so its wall time is at most about
max_steps * c_step + max_impacts * c_impact + max_slide_steps * c_slide. This script measures the three
costs near the surface, where they are largest, with one thread:

* markers bouncing (e = 0.99, scale height 1e-12 m, dropped from 30 m) until a step budget, and markers
  chattering (dropped from 1 mm with e = 0.99: an impact every step or two) until an impact budget; the
  wall times of the two runs, w = steps * c_step + impacts * c_impact, give c_step (per integration step)
  and c_impact (the extra cost of locating and resolving an impact) by non-negative least squares;
* c_slide: markers landing with 5 cm/s along the surface, e = 0, friction 1e-6, until a slide budget.

An impact whose Newton polish stalls (a grazing crossing) falls back to bisection and can cost up to ~10 times
the measured c_impact; that is rare and not in the bound.

    PYTHONPATH=. .venv/bin/python scripts/bench_budgets.py [--bodies nominal embedded-grid castalia castalia-grid]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from tmgym.bodies import Ellipsoid, Polyhedron, embedded_irregular
from tmgym.paths import shapes_dir
from tmgym.sim import simulate_batch
from tmgym.sim.simulate import DEFAULT_MAX_IMPACTS, DEFAULT_MAX_SLIDE_STEPS, DEFAULT_MAX_STEPS


def make_body(name: str):
    if name == "nominal":
        return Ellipsoid.nominal()
    if name == "embedded-grid":
        return embedded_irregular(field="grid")
    if name == "embedded":
        return embedded_irregular()
    if name in ("castalia", "castalia-grid"):
        return Polyhedron.from_file(shapes_dir() / "castalia.obj", unit="km",
                                    field="grid" if name.endswith("grid") else "direct")
    raise ValueError(f"unknown body {name!r}")


def sites(body, n: int, height: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    lat = np.degrees(np.arcsin(rng.uniform(-0.9, 0.9, n)))
    lon = rng.uniform(-180.0, 180.0, n)
    p, nrm = body.surface_point(lat, lon)
    return p + height * nrm, nrm


def timed(body, pos, vel, **kw):
    simulate_batch(body, pos[:1], vel[:1], n_threads=1, **{**kw, "max_steps": 10})  # compile / load
    t = time.perf_counter()
    r = simulate_batch(body, pos, vel, n_threads=1, max_recorded_impacts=0, **kw)
    return time.perf_counter() - t, r


def measure(body, n: int, steps: int, impacts: int, slide_steps: int) -> dict:
    from scipy.optimize import nnls

    pos, nrm = sites(body, n, 30.0)
    wall_a, a = timed(body, pos, np.zeros_like(pos), restitution=0.99, scale_height=1e-12, max_steps=steps,
                      max_impacts=10**9)
    pos, nrm = sites(body, n, 1e-3, seed=1)
    wall_b, b = timed(body, pos, -1e-4 * nrm, restitution=0.99, scale_height=1e-12, max_impacts=impacts)
    (c_step, c_impact), _ = nnls(np.array([[a.n_steps.sum(), a.n_impacts.sum()], [b.n_steps.sum(), b.n_impacts.sum()]],
                                          dtype=float), np.array([wall_a, wall_b]))
    pos, nrm = sites(body, n, 1e-2, seed=2)
    east = np.cross([0.0, 0.0, 1.0], nrm)
    east /= np.linalg.norm(east, axis=1, keepdims=True)
    wall, r = timed(body, pos, 0.05 * east - 1e-3 * nrm, restitution=0.0, friction=1e-6,
                    max_slide_steps=slide_steps)
    c_slide = wall / max(r.n_slide_steps.sum(), 1)
    bound = DEFAULT_MAX_STEPS * c_step + DEFAULT_MAX_IMPACTS * c_impact + DEFAULT_MAX_SLIDE_STEPS * c_slide
    return dict(c_step=c_step, c_impact=c_impact, c_slide=c_slide, bound=bound,
                runs=(int(a.n_steps.sum()), int(a.n_impacts.sum()), int(b.n_steps.sum()), int(b.n_impacts.sum())))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies", nargs="+", default=["nominal", "embedded-grid", "castalia", "castalia-grid"])
    ap.add_argument("--n", type=int, default=4, help="releases per measurement")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--impacts", type=int, default=300)
    ap.add_argument("--slide-steps", type=int, default=20000)
    args = ap.parse_args()
    print(f"# {platform.processor() or platform.machine()}, one thread; budgets max_steps={DEFAULT_MAX_STEPS}, "
          f"max_impacts={DEFAULT_MAX_IMPACTS}, max_slide_steps={DEFAULT_MAX_SLIDE_STEPS}")
    print("| body | per step (us) | per impact (us) | per slide step (us) | worst release (s) | runs: steps, impacts |")
    print("| --- | ---: | ---: | ---: | ---: | --- |")
    for name in args.bodies:
        m = measure(make_body(name), args.n, args.steps, args.impacts, args.slide_steps)
        print(f"| {name} | {m['c_step'] * 1e6:.3g} | {m['c_impact'] * 1e6:.3g} | {m['c_slide'] * 1e6:.3g} | "
              f"{m['bound']:.3g} | {m['runs']} |", flush=True)


if __name__ == "__main__":
    main()
