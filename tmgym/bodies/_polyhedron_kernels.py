"""The compiled interface of a polyhedron that :mod:`tmgym.bodies.kernel` dispatches to.

Each function takes the body's :class:`~._polyhedron_arrays.PolyhedronArrays` and a point of the body
frame and picks the evaluation: the precomputed field (:mod:`._polyhedron_grid`) where it is attached
and covers the point, else the direct sum (:mod:`._polyhedron_direct`); the surface function and the
normal from the cell's near list, else the BVH (:mod:`._polyhedron_spatial`).

Exports (what ``kernel.py`` imports): ``PolyhedronArrays``, ``polyhedron_acceleration``,
``polyhedron_acceleration_on``, ``polyhedron_piece``, ``polyhedron_step_piece``, ``polyhedron_potential``,
``polyhedron_surface_function``, ``polyhedron_normal``.
"""

from __future__ import annotations

import math

from numba import njit

from ._polyhedron_arrays import PolyhedronArrays
from ._polyhedron_direct import direct_field, direct_sum
from ._polyhedron_grid import (closest_in_cell, grid_cell, grid_field, grid_field_on, grid_piece, grid_step_piece,
                               signed_listed)
from ._polyhedron_spatial import nearest_facet, signed_distance

__all__ = ["PolyhedronArrays", "polyhedron_acceleration", "polyhedron_acceleration_on", "polyhedron_normal",
           "polyhedron_piece", "polyhedron_potential", "polyhedron_step_piece", "polyhedron_surface_function"]


@njit(cache=True)
def polyhedron_acceleration(p, x: float, y: float, z: float):
    """Gravitational acceleration grad U (m/s^2): precomputed field where it covers, else the direct sum."""
    return polyhedron_acceleration_on(p, -1, x, y, z)  # piece -1: the point's own cell


@njit(cache=True)
def polyhedron_piece(p, x: float, y: float, z: float) -> int:
    """The piece of the field that holds the point (a grid cell; 0 for the direct sum, which is one piece).

    Not inlined: numba's IR inliner mis-scopes its branch variables in the engine (numba issue #7802)."""
    if p.grid_on != 0:
        return grid_piece(p, x, y, z)
    return 0


@njit(cache=True)
def polyhedron_step_piece(p, piece: int, x, y, z, vx, vy, vz, ax, ay, az, h: float):
    """(piece, step <= h) for the next integration step (grid_step_piece; the direct sum is one piece)."""
    if p.grid_on != 0:
        return grid_step_piece(p, piece, x, y, z, vx, vy, vz, ax, ay, az, h)
    return piece, h


@njit(cache=True)
def polyhedron_acceleration_on(p, piece: int, x: float, y: float, z: float):
    """polyhedron_acceleration evaluated on a given piece (see grid_field_on; -1: the point's own).

    On a piece (>= 0: an integrator's step) the direct sum is continued below a facet as the grid's near terms
    are (``direct_sum(..., continued=True)``); with piece -1 it is the true field, inside the body too."""
    if p.grid_on != 0:
        ok, _, gx, gy, gz = grid_field_on(p, piece, x, y, z)
        if ok:
            return gx, gy, gz
    _, gx, gy, gz = direct_sum(p.vertices, p.faces, p.face_normals, p.face_offsets, p.edges, p.edge_lengths,
                                p.edge_dyads, p.g_rho, x, y, z, piece >= 0)
    return gx, gy, gz


@njit(cache=True)
def polyhedron_potential(p, x: float, y: float, z: float) -> float:
    """Gravitational potential U (m^2/s^2, positive; GM/r far away)."""
    if p.grid_on != 0:
        ok, u, _, _, _ = grid_field(p, x, y, z)
        if ok:
            return u
    u, _, _, _ = direct_field(p, x, y, z)
    return u


@njit(cache=True)
def polyhedron_surface_function(p, x: float, y: float, z: float) -> float:
    """Signed distance (m) to the nearest facet: continuous, > 0 outside, < 0 inside, 0 on the mesh.

    With the precomputed field on it is clamped to +-sd_cap (the reach of the cells' near lists),
    which keeps it exact near the surface and O(1) away from it. (Not inlined: numba's IR inliner
    mis-scopes its branch variables inside the engine's loops, numba issue #7802.)
    """
    use_bvh = p.grid_on == 0
    out = 0.0
    if not use_bvh:
        cap = p.sd_cap
        cell, _, _, _, _ = grid_cell(p, x, y, z)
        if cell >= 0:
            sgn = p.cell_sign[cell]
            start = p.cell_face_ptr[cell]
            stop = p.cell_face_ptr[cell + 1]
            out = cap * sgn  # no face within the cap of this cell, or none nearer than the cap
            if stop > start:
                out = signed_listed(p, start, stop, sgn, x, y, z)
                use_bvh = math.isnan(out)  # none within the cap in a cell that may straddle the surface
        elif x * x + y * y + z * z > (p.grid_bound + cap) ** 2:
            out = cap
        else:
            use_bvh = True
    if use_bvh:
        out = signed_distance(p, x, y, z)
        if p.grid_on != 0:
            out = min(out, p.sd_cap) if out >= 0.0 else max(out, -p.sd_cap)
    return out


@njit(cache=True)
def polyhedron_normal(p, x: float, y: float, z: float):
    """Outward unit normal of the facet nearest to the point."""
    f, _, _, _, _, _ = _nearest(p, x, y, z)
    return p.face_normals[f, 0], p.face_normals[f, 1], p.face_normals[f, 2]


@njit(cache=True)
def _nearest(p, x, y, z):
    """nearest_facet, through the grid cell's near list when that is enough (within sd_cap), else the BVH."""
    if p.grid_on != 0:
        cell, _, _, _, _ = grid_cell(p, x, y, z)
        if cell >= 0 and p.cell_face_ptr[cell + 1] > p.cell_face_ptr[cell]:
            f, cx, cy, cz, feat, d2 = closest_in_cell(p, cell, x, y, z)
            if f >= 0:
                return f, cx, cy, cz, feat, d2
    return nearest_facet(p, x, y, z)
