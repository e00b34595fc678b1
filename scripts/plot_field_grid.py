"""Cross-section of a precomputed field: which level serves each point, where the exact near terms are.

    .venv/bin/python scripts/plot_field_grid.py                      # Castalia (../shared/shapes), default field
    .venv/bin/python scripts/plot_field_grid.py --body embedded      # the shipped irregular body
    .venv/bin/python scripts/plot_field_grid.py --coarse --out docs/figures/field_grid_coarse.png

Writes a PNG of the plane z = ``--z`` (m): each point coloured by the level of the cell that serves it (darker:
finer), cells with exact near terms hatched, the mesh's outline in black.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def _served(p, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(level, has near terms) of the cell serving each point; level -1 where no cell does (the direct sum)."""
    from tmgym.bodies import _polyhedron_grid as pk

    level = np.full(len(pts), -1)
    near = np.zeros(len(pts), dtype=bool)
    for i, (x, y, z) in enumerate(pts):
        cell, lev, _, _, _ = pk.grid_cell(p, x, y, z)
        if cell >= 0:
            level[i] = lev
            near[i] = p.cell_edge_ptr[cell + 1] > p.cell_edge_ptr[cell]
    return level, near


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--body", choices=["castalia", "embedded"], default="castalia")
    ap.add_argument("--coarse", action="store_true", help="the coarse field of scripts/bench_polyhedron.py")
    ap.add_argument("--z", type=float, default=0.0, help="height of the section plane (m)")
    ap.add_argument("--pixels", type=int, default=500)
    ap.add_argument("--out", type=Path, default=Path("docs/figures/field_grid_levels.png"))
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import trimesh

    from bench_polyhedron import coarse_field, load_castalia
    from tmgym.bodies import embedded_irregular

    body = load_castalia() if args.body == "castalia" else embedded_irregular()
    gridded = body.with_field("grid", **(coarse_field(body.mean_radius) if args.coarse else {}))
    p = gridded.kernel_model().poly
    half = 1.25 * body.bounding_radius
    u = np.linspace(-half, half, args.pixels)
    xx, yy = np.meshgrid(u, u)
    pts = np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, args.z)])
    level, near = _served(p, pts)
    shape = xx.shape

    fig, ax = plt.subplots(figsize=(7.5, 7))
    n_levels = len(p.grid_h)
    colours = plt.cm.Blues(np.linspace(0.85, 0.25, n_levels))
    img = np.ones(shape + (3,))
    for k in range(n_levels):
        img[(level == k).reshape(shape)] = colours[k][:3]
    ax.imshow(img, origin="lower", extent=(-half, half, -half, half), interpolation="nearest")
    ax.contourf(xx, yy, near.reshape(shape).astype(float), levels=[0.5, 1.5], colors="none", hatches=["////"])
    section = trimesh.Trimesh(body.vertices, body.faces).section(plane_origin=[0, 0, args.z], plane_normal=[0, 0, 1])
    if section is not None:
        for line in section.discrete:
            ax.plot(line[:, 0], line[:, 1], "k-", lw=1.0)
    handles = [plt.Rectangle((0, 0), 1, 1, color=colours[k]) for k in range(n_levels)]
    labels = [f"level {k}: h = {p.grid_h[k]:.1f} m" for k in range(n_levels)]
    handles.append(plt.Rectangle((0, 0), 1, 1, facecolor="white", hatch="////", edgecolor="k"))
    labels.append("exact near terms")
    handles.append(plt.Rectangle((0, 0), 1, 1, facecolor="white", edgecolor="k"))
    labels.append("direct sum (no cell)")
    ax.legend(handles, labels, loc="upper right", fontsize=8, framealpha=0.9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    which = "coarse" if args.coarse else "default"
    ax.set_title(f"{body.name}: {which} precomputed field, section z = {args.z:g} m\n"
                 f"{gridded.field_grid.summary().split(', max rel')[0]})", fontsize=9)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=130, bbox_inches="tight")
    print("wrote", args.out)


if __name__ == "__main__":
    main()
