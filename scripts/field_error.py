"""Error of a body's precomputed field against the direct sum at independent random flight points.

The figures the README and docs/benchmarks.md quote per body, for the shipped default field (every
FieldGridSpec option at its default) unless options are given. The field is read from the disk cache
(``$TMGYM_CACHE_DIR`` or ``~/.cache/tmgym``) or built once.

    .venv/bin/python scripts/field_error.py --body embedded --points 20000 --seed 777
    .venv/bin/python scripts/field_error.py --body castalia --points 20000 --seed 777
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def load(name: str):
    """The shipped body (``embedded``) or the paper's Castalia scaled to 265 m (``castalia``), direct sum."""
    from tmgym.bodies import Polyhedron, embedded_irregular
    from tmgym.paths import shapes_dir

    if name == "embedded":
        return embedded_irregular()
    return Polyhedron.from_file(shapes_dir() / "castalia.obj", unit="km", density=3000.0, rotation_period=19 * 3600.0,
                                mean_radius=265.0)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--body", choices=["embedded", "castalia"], default="embedded")
    ap.add_argument("--points", type=int, default=20_000)
    ap.add_argument("--seed", type=int, default=777)
    ap.add_argument("--grid", type=json.loads, default={}, help='FieldGridSpec options as JSON: {"spacing": 8}')
    args = ap.parse_args(argv)
    from tmgym.bodies.field_grid import FieldGridSpec, load_or_build, measure_error, sample_flight_points

    body = load(args.body)
    t = time.perf_counter()
    grid = load_or_build(body, FieldGridSpec(**args.grid))
    print(f"{args.body}: {len(body.faces)} faces, spec {grid.spec}")
    print(f"load or build {time.perf_counter() - t:.1f} s here; the build took {grid.build_seconds:.0f} s; "
          f"{grid.nbytes / 2**20:.1f} MiB; build sample: {json.dumps(grid.errors)}")
    pts = sample_flight_points(body, args.points, grid.spec.max_height, grid.spec.inner_depth, seed=args.seed)
    e = measure_error(body, grid, 0, points=pts)
    print(f"{args.points} points, seed {args.seed}: g max {e['g_rel_max']:.3g} (outside {e['g_rel_max_outside']:.3g}, "
          f"below the surface {e['g_rel_max_inside']:.3g}, neighbouring cell {e['g_rel_max_outside_neighbour']:.3g}), "
          f"median {e['g_rel_median']:.3g}; U max {e['u_rel_max']:.3g}; covered {e['covered_fraction']:.4f}")
    outside = body.surface_function(pts) > 0.0
    g = body.with_field("grid", **args.grid).acceleration(pts[outside])
    _, ref = body.direct_field(pts[outside])
    err = np.linalg.norm(g - ref, axis=1) / np.linalg.norm(ref, axis=1)
    print(f"through Body.acceleration, {int(outside.sum())} points outside: g max {err.max():.3g}, "
          f"median {np.median(err):.3g}")


if __name__ == "__main__":
    main()
