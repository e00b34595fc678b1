"""The plain-data table of a polyhedron that every compiled polyhedron kernel reads.

:class:`PolyhedronArrays` holds the mesh, what the Werner-Scheeres sums precompute per edge and face,
the facets' BVH and, when a precomputed field is attached (:mod:`tmgym.bodies.field_grid`), its
lattices, node data and per-cell near lists. :func:`empty_polyhedron_arrays` gives zero-size arrays of
the same dtypes and ranks, so one compiled engine serves every body.

Exports: ``PolyhedronArrays``, ``empty_polyhedron_arrays``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class PolyhedronArrays(NamedTuple):
    """Plain-data view of a polyhedron for compiled code (metres, SI)."""

    g_rho: float  # G * density (1/s^2)
    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (F, 3) int64, counter-clockwise seen from outside
    face_normals: np.ndarray  # (F, 3) outward unit normals
    face_offsets: np.ndarray  # (F,) n_f . v_f0
    face_edges: np.ndarray  # (F, 3) int64 edge index of (v0,v1), (v1,v2), (v2,v0)
    edges: np.ndarray  # (E, 2) int64 vertex indices
    edge_lengths: np.ndarray  # (E,)
    edge_dyads: np.ndarray  # (E, 6) symmetric E_e as xx, yy, zz, xy, xz, yz
    edge_pseudo: np.ndarray  # (E, 3) n_A + n_B
    vertex_pseudo: np.ndarray  # (V, 3) angle-weighted sum of incident face normals
    face_spheres: np.ndarray  # (F, 4) centroid and radius of a sphere holding each face
    bvh_lo: np.ndarray  # (N, 3) node box minimum
    bvh_hi: np.ndarray  # (N, 3) node box maximum
    bvh_child: np.ndarray  # (N, 2) int64 children, -1 at leaves
    bvh_range: np.ndarray  # (N, 2) int64 start, count into bvh_faces (leaves)
    bvh_faces: np.ndarray  # (F,) int64 face order
    # Precomputed field (see field_grid); grid_on == 0 means "direct formula everywhere".
    grid_on: int
    grid_origin: np.ndarray  # (K, 3) lattice origin per level
    grid_h: np.ndarray  # (K,) spacing per level
    grid_dims: np.ndarray  # (K, 3) int64 cells per axis
    grid_cell_offset: np.ndarray  # (K,) int64 offset of the level into grid_cell_slot
    grid_cell_slot: np.ndarray  # (sum cells,) int32 active-cell index or -1
    cell_corners: np.ndarray  # (Nc, 8) int32 rows of node_data at the corners (x fastest)
    node_data: np.ndarray  # (Nn, 8) float32: U, Ux, Uy, Uz, Uxy, Uxz, Uyz, Uxyz per unit G rho
    cell_face_ptr: np.ndarray  # (Nc + 1,) int64 CSR of the faces that can be nearest to a point of the cell
    cell_faces: np.ndarray  # (M,) int32, by distance from the cell centre
    cell_face_reach: np.ndarray  # (M,) lower bound of the distance (m) from any point of the cell to the face
    cell_edge_ptr: np.ndarray  # (Nc + 1,) int64 CSR of the edges summed exactly in the cell (exact near terms)
    cell_edges: np.ndarray  # (Me,) int32; near faces are then the cell's faces
    cell_face_owns: np.ndarray  # (M,) int8: bit k set if side k of that face carries its edge's term in the cell
    cell_sign: np.ndarray  # (Nc,) int8: +1 wholly outside, -1 wholly inside, 0 straddling the surface
    sd_cap: float  # with the grid on, the surface function is the signed distance clamped to +-sd_cap
    grid_bound: float  # bounding radius of the mesh (m), for the quick far-away answer


def empty_polyhedron_arrays() -> PolyhedronArrays:
    """Zero-size arrays of the right dtypes and ranks (lets one compiled engine serve every body)."""
    f = np.zeros
    i64 = np.int64
    i32 = np.int32
    return PolyhedronArrays(
        g_rho=0.0, vertices=f((0, 3)), faces=f((0, 3), i64), face_normals=f((0, 3)), face_offsets=f(0),
        face_edges=f((0, 3), i64), edges=f((0, 2), i64), edge_lengths=f(0), edge_dyads=f((0, 6)),
        edge_pseudo=f((0, 3)), vertex_pseudo=f((0, 3)), face_spheres=f((0, 4)), bvh_lo=f((0, 3)), bvh_hi=f((0, 3)),
        bvh_child=f((0, 2), i64), bvh_range=f((0, 2), i64), bvh_faces=f(0, i64),
        grid_on=0, grid_origin=f((0, 3)), grid_h=f(0), grid_dims=f((0, 3), i64), grid_cell_offset=f(0, i64),
        grid_cell_slot=f(0, i32), cell_corners=f((0, 8), i32), node_data=f((0, 8), np.float32),
        cell_face_ptr=f(1, i64), cell_faces=f(0, i32), cell_face_reach=f(0),
        cell_edge_ptr=f(1, i64), cell_edges=f(0, i32), cell_face_owns=f(0, np.int8),
        cell_sign=f(0, np.int8), sd_cap=0.0, grid_bound=0.0,
    )
