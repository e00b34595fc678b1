"""How close can a smooth precomputed field come to Castalia's exterior gravity near the surface? (issue #3)

An estimate of the best that any piecewise-tricubic field can do (tricubic Hermite on a lattice, shared or
private node data, any refit of the nodes below the surface): in each cell, the best tricubic in the
least-squares sense, fitted freely to the exact exterior field (64 coefficients of the potential, fitted to g at
~300 exterior points of the cell and a margin around it), then tested at ~300 fresh exterior points. A field
with one cubic per cell and continuity between cells has fewer degrees of freedom than this fit; a minimax fit
could lower the largest error below the least-squares one, typically by less than a factor of 2 or 3.

Cells are those holding random surface points. Half of each cell's points are uniform in the cell, half are
lifted from the surface at log-uniform heights (1 mm to one cell), so edges and vertices are approached.

    .venv/bin/python scripts/polyhedron_fit_bound.py                  # R/32, R/64, R/128, 400 cells each
    .venv/bin/python scripts/polyhedron_fit_bound.py --divisors 64 --cells 100
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_polyhedron import SHAPE, load_castalia  # noqa: E402

from tmgym.bodies.field_grid import LATTICE_SHIFT  # noqa: E402

_EXPONENTS = np.array([(i, j, k) for i in range(4) for j in range(4) for k in range(4)])


def tricubic_design(uvw: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows of d/dx, d/dy, d/dz of the 64 monomials u^i v^j w^k (u = local coordinate in [0, 1], cell size h)."""
    powers = [np.stack([c ** n for n in range(4)]) for c in uvw.T]  # (4, N) per axis
    slopes = [np.stack([n * c ** max(n - 1, 0) for n in range(4)]) for c in uvw.T]
    i, j, k = _EXPONENTS.T
    gx = (slopes[0][i] * powers[1][j] * powers[2][k]).T / h
    gy = (powers[0][i] * slopes[1][j] * powers[2][k]).T / h
    gz = (powers[0][i] * powers[1][j] * slopes[2][k]).T / h
    return gx, gy, gz


def exterior_points(body, mesh, lo: np.ndarray, h: float, margin: float, n: int, rng) -> np.ndarray:
    """Points outside the body in the cell [lo, lo + h]^3 widened by margin * h: uniform, and lifted from the
    surface."""
    import trimesh

    a = lo - margin * h + rng.random((n, 3)) * (1.0 + 2.0 * margin) * h
    closest, _, tri = trimesh.proximity.closest_point(mesh, a)
    lifted = closest + mesh.face_normals[tri] * np.exp(rng.uniform(np.log(1e-3), np.log(h), n))[:, None]
    q = np.concatenate([a, lifted])
    q = q[np.all((q >= lo - margin * h) & (q <= lo + (1.0 + margin) * h), axis=1)]
    return q[body.surface_function(q) > 0.0]


def best_fit_errors(body, divisor: int, n_cells: int, margin: float, seed: int = 5) -> np.ndarray:
    """Per cell: the largest relative error |g_fit - g| / |g| at the test points of the best tricubic fit."""
    import trimesh

    mesh = body.to_trimesh()
    h = body.mean_radius / divisor
    rng = np.random.default_rng(seed)
    surface, _ = trimesh.sample.sample_surface(mesh, n_cells, seed=3)
    origin = body.vertices.min(axis=0) - LATTICE_SHIFT * h  # cells placed as the field's lattice places them
    corners = origin + np.floor((surface - origin) / h) * h
    worst = []
    for lo in corners:
        fit = exterior_points(body, mesh, lo, h, margin, 300, rng)
        test = exterior_points(body, mesh, lo, h, margin, 300, rng)
        if len(fit) < 40 or len(test) < 10:
            continue
        _, g_fit = body.direct_field(fit)
        _, g_test = body.direct_field(test)
        w = 1.0 / np.linalg.norm(g_fit, axis=1)  # relative error is what the target bounds
        rows = tricubic_design((fit - lo) / h, h)
        a = np.concatenate([r * w[:, None] for r in rows])
        b = np.concatenate([g_fit[:, c] * w for c in range(3)])
        coef, *_ = np.linalg.lstsq(a, b, rcond=None)
        g = np.stack([r @ coef for r in tricubic_design((test - lo) / h, h)], axis=1)
        worst.append(np.max(np.linalg.norm(g - g_test, axis=1) / np.linalg.norm(g_test, axis=1)))
    return np.array(worst)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--divisors", type=int, nargs="+", default=[32, 64, 128], help="cell size = mean radius / divisor")
    ap.add_argument("--cells", type=int, default=400)
    ap.add_argument("--margin", type=float, default=0.1, help="fit and test this far (cells) outside each cell too")
    args = ap.parse_args(argv)
    if not SHAPE.is_file():
        raise SystemExit(f"needs the Castalia shape model at {SHAPE}")
    body = load_castalia()
    print("| cell size | cells | median | 90% | 99% | max | cells above 1e-4 | s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for d in args.divisors:
        t = time.perf_counter()
        e = best_fit_errors(body, d, args.cells, args.margin)
        print(f"| R/{d} = {body.mean_radius / d:.2f} m | {len(e)} | {np.median(e):.1e} | {np.quantile(e, 0.9):.1e} | "
              f"{np.quantile(e, 0.99):.1e} | {e.max():.1e} | {np.mean(e > 1e-4):.0%} | {time.perf_counter() - t:.0f} |",
              flush=True)


if __name__ == "__main__":
    main()
