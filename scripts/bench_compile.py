"""Compile time of the engine: the first ``simulate`` call per body kind with an empty numba cache, and run time.

    TMGYM_NUMBA_CACHE=$(mktemp -d) TMGYM_CACHE_DIR=$(mktemp -d) python scripts/bench_compile.py [KIND ...]

Kinds: ellipsoid (nominal), embedded-grid (the embedded body at subdivision 2 with a coarse grid, built in seconds),
embedded-direct. The first call includes compiling (and, for a grid, the field build is timed separately).
"""

from __future__ import annotations

import sys
import time

import numpy as np

COARSE = dict(far_margin=0.5, max_height=200.0, near_radius=70.0, spacing=26.5, verify_points=1500)


def main(argv: list[str]) -> int:
    t0 = time.perf_counter()
    from tmgym.bodies import Ellipsoid, embedded_irregular
    from tmgym.sim import simulate

    print(f"import {time.perf_counter() - t0:.1f} s", flush=True)
    bodies = {"ellipsoid": lambda: Ellipsoid.nominal(),
              "embedded-grid": lambda: embedded_irregular(subdivisions=2, field="grid", grid=COARSE),
              "embedded-direct": lambda: embedded_irregular(subdivisions=2)}
    for name in argv or list(bodies):
        t = time.perf_counter()
        body = bodies[name]()
        build = time.perf_counter() - t
        p = body.surface_point(10.0, 30.0)[0]
        n = p / np.linalg.norm(p)
        t = time.perf_counter()
        r = simulate(body, p + 100.0 * n, -0.05 * n, restitution=0.5)
        first = time.perf_counter() - t
        runs = []
        for _ in range(5):
            t = time.perf_counter()
            simulate(body, p + 100.0 * n, -0.05 * n, restitution=0.5)
            runs.append(time.perf_counter() - t)
        print(f"{name}: build {build:.1f} s, first call {first:.1f} s, run median {np.median(runs) * 1e3:.2f} ms "
              f"({r.n_steps} steps, {r.status})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
