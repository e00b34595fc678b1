"""Compiled field and contact kernels of a constant-density closed triangle mesh.

Gravity is the Werner & Scheeres (1997) closed form. With r_i = v_i - x for every vertex,
L_e = ln((r_i + r_j + e_ij) / (r_i + r_j - e_ij)) per edge and the signed solid angle w_f of
every face seen from x (sum 4 pi inside, 0 outside):

    U      =  1/2 G rho sum_e r_e.E_e.r_e L_e  -  1/2 G rho sum_f (n_f.r_f)^2 w_f
    grad U = -G rho sum_e E_e.r_e L_e          +  G rho sum_f n_f (n_f.r_f) w_f
    H      =  G rho sum_e E_e L_e              -  G rho sum_f n_f n_f^T w_f
    lap U  = -G rho sum_f w_f

E_e = n_A n_A,e^T + n_B n_B,e^T is the (symmetric) edge dyad of the two faces meeting at edge e,
n_X,e the outward in-plane normal of face X at that edge. Everything per edge and face that
does not depend on x is precomputed in :class:`PolyhedronArrays`.

Contact uses a bounding-volume hierarchy of the facets: the signed distance to the nearest
facet, signed with angle-weighted pseudo-normals (Baerentzen & Aanaes 2005), and ray casts.

An optional precomputed field (built by :mod:`tmgym.bodies.field_grid`) replaces the O(faces)
sum near the body by a tricubic Hermite interpolant of the potential on a nested set of
lattices, plus the exact terms of the few facets next to the cell (see that module).

Contract with :mod:`tmgym.bodies.kernel`: ``PolyhedronArrays`` of plain arrays,
``empty_polyhedron_arrays()`` of identical dtypes and ranks, and the four njit functions
``polyhedron_acceleration/potential/surface_function/normal(p, x, y, z)``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

LEAF_SIZE = 4
_STACK = 128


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


# ---------------------------------------------------------------------------------------------
# Werner-Scheeres terms
# ---------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _edge_log(ri: float, rj: float, le: float) -> float:
    s = ri + rj
    den = s - le
    # On the edge segment itself (den = 0) the term's prefactor vanishes too: the limit is 0.
    if den <= 1e-300 or s <= 0.0:
        return 0.0
    return math.log((s + le) / den)


#: (atan(t) - t) / t^3 as a polynomial in t^2 on [0, tan^2(pi/8)] (Chebyshev fit, degree 10: within 1 ulp)
_ATAN_POLY = (-0.3333333333333334, 0.19999999999996199, -0.1428571428489669, 0.111111110372271, -0.09090905541703986,
              0.07692206372381072, -0.06664842718157148, 0.05861037232648188, -0.05100533992458563,
              0.0396652904807635, -0.019704584365268563)
_TAN_PI_8 = 0.41421356237309503


@njit(cache=True, inline="always")
def fast_atan2(y: float, x: float) -> float:
    """atan2(y, x) within 2 ulp for finite arguments, inlined: 7 against 21 ns a call in a loop (libm), and the
    direct sum's trajectories ~9% faster (docs/benchmarks.md).

    Reduced to t in [-tan(pi/8), tan(pi/8)] (t = lo / hi, or (lo - hi) / (lo + hi) about pi/4: one division),
    then atan(t) = t + t^3 P(t^2)."""
    ax = abs(x)
    ay = abs(y)
    hi = max(ax, ay)
    lo = min(ax, ay)
    if not hi > 0.0:
        return math.atan2(y, x)
    if lo > _TAN_PI_8 * hi:
        t = (lo - hi) / (lo + hi)
        base = 0.25 * math.pi
    else:
        t = lo / hi
        base = 0.0
    z = t * t
    c = _ATAN_POLY
    q = c[10]
    q = q * z + c[9]
    q = q * z + c[8]
    q = q * z + c[7]
    q = q * z + c[6]
    q = q * z + c[5]
    q = q * z + c[4]
    q = q * z + c[3]
    q = q * z + c[2]
    q = q * z + c[1]
    q = q * z + c[0]
    a = base + (t + t * z * q)
    if ay > ax:
        a = 0.5 * math.pi - a
    if x < 0.0:
        a = math.pi - a
    return math.copysign(a, y)


@njit(cache=True, inline="always")
def _solid_angle(ax, ay, az, ra, bx, by, bz, rb, cx, cy, cz, rc) -> float:
    """Signed solid angle of triangle (a, b, c) (vectors from the field point), Van Oosterom-Strackee."""
    num = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
    den = ra * rb * rc + ra * (bx * cx + by * cy + bz * cz) + rb * (cx * ax + cy * ay + cz * az) \
        + rc * (ax * bx + ay * by + az * bz)
    return 2.0 * fast_atan2(num, den)


@njit(cache=True, inline="always")
def _face_offsets(p, f: int, x: float, y: float, z: float):
    """The three vertices of face f less the point (a, b, c as 9 numbers)."""
    vt = p.vertices
    a = p.faces[f, 0]
    b = p.faces[f, 1]
    c = p.faces[f, 2]
    return (vt[a, 0] - x, vt[a, 1] - y, vt[a, 2] - z, vt[b, 0] - x, vt[b, 1] - y, vt[b, 2] - z,
            vt[c, 0] - x, vt[c, 1] - y, vt[c, 2] - z)


@njit(cache=True, inline="always")
def _face_solid_angle(p, f: int, x: float, y: float, z: float) -> float:
    ax, ay, az, bx, by, bz, cx, cy, cz = _face_offsets(p, f, x, y, z)
    return _solid_angle(ax, ay, az, math.sqrt(ax * ax + ay * ay + az * az), bx, by, bz,
                        math.sqrt(bx * bx + by * by + bz * bz), cx, cy, cz, math.sqrt(cx * cx + cy * cy + cz * cz))


@njit(cache=True, inline="always")
def _vertex_offsets(p, x, y, z):
    return _offsets(p.vertices, x, y, z)


@njit(cache=True)
def _offsets(vertices, x, y, z):
    """(V, 4): v - x and its length, per vertex."""
    nv = vertices.shape[0]
    rv = np.empty((nv, 4))
    for i in range(nv):
        rx = vertices[i, 0] - x
        ry = vertices[i, 1] - y
        rz = vertices[i, 2] - z
        rv[i, 0] = rx
        rv[i, 1] = ry
        rv[i, 2] = rz
        rv[i, 3] = math.sqrt(rx * rx + ry * ry + rz * rz)
    return rv


@njit(cache=True)
def direct_field(p, x: float, y: float, z: float):
    """Potential and acceleration of the whole mesh at a point, direct O(V + E + F) sum.

    Returns (U, gx, gy, gz) in SI units.
    """
    return _direct_sum(p.vertices, p.faces, p.face_normals, p.face_offsets, p.edges, p.edge_lengths, p.edge_dyads,
                       p.g_rho, x, y, z, False)


@njit(cache=True)
def _direct_sum(vertices, faces, face_normals, face_offsets, edges, edge_lengths, edge_dyads, g_rho, x, y, z,
                continued):
    """:func:`direct_field` on plain arrays, so the inlined grid path around this rare fallback stays small.

    ``continued``: just below a facet (the rule of :func:`face_under`) the exterior field continued through it,
    U_in + 2 pi G rho d^2, as the precomputed field's near terms give there. An integrator's trial stages below
    the surface need that: the true interior field's Hessian jumps by 4 pi G rho at the surface, and a step
    straddling the jump is rejected until it is tiny."""
    rv = _offsets(vertices, x, y, z)
    u = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    ed = edge_dyads
    for e in range(edges.shape[0]):
        i = edges[e, 0]
        j = edges[e, 1]
        L = _edge_log(rv[i, 3], rv[j, 3], edge_lengths[e])
        rx = rv[i, 0]
        ry = rv[i, 1]
        rz = rv[i, 2]
        ex = ed[e, 0] * rx + ed[e, 3] * ry + ed[e, 4] * rz
        ey = ed[e, 3] * rx + ed[e, 1] * ry + ed[e, 5] * rz
        ez = ed[e, 4] * rx + ed[e, 5] * ry + ed[e, 2] * rz
        u += (rx * ex + ry * ey + rz * ez) * L
        gx -= ex * L
        gy -= ey * L
        gz -= ez * L
    uf = 0.0
    w_under = UNDER_SOLID_ANGLE
    f_under = -1
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        w = _solid_angle(rv[a, 0], rv[a, 1], rv[a, 2], rv[a, 3], rv[b, 0], rv[b, 1], rv[b, 2], rv[b, 3],
                         rv[c, 0], rv[c, 1], rv[c, 2], rv[c, 3])
        if w > w_under:
            w_under = w
            f_under = f
        nx = face_normals[f, 0]
        ny = face_normals[f, 1]
        nz = face_normals[f, 2]
        d = face_offsets[f] - (nx * x + ny * y + nz * z)  # n . r_f
        dw = d * w
        uf += d * dw
        gx += nx * dw
        gy += ny * dw
        gz += nz * dw
    u = 0.5 * (u - uf)
    if continued and f_under >= 0:
        height = face_normals[f_under, 0] * x + face_normals[f_under, 1] * y + face_normals[f_under, 2] * z \
            - face_offsets[f_under]
        cu, cx, cy, cz = _continuation_terms(face_normals[f_under, 0], face_normals[f_under, 1],
                                             face_normals[f_under, 2], height)
        u += cu
        gx += cx
        gy += cy
        gz += cz
    k = g_rho
    return k * u, k * gx, k * gy, k * gz


@njit(cache=True)
def direct_laplacian(p, x: float, y: float, z: float) -> float:
    """Laplacian of U, -G rho sum_f w_f: -4 pi G rho inside, 0 outside, about -2 pi G rho on a face."""
    rv = _vertex_offsets(p, x, y, z)
    s = 0.0
    for f in range(p.faces.shape[0]):
        a = p.faces[f, 0]
        b = p.faces[f, 1]
        c = p.faces[f, 2]
        s += _solid_angle(rv[a, 0], rv[a, 1], rv[a, 2], rv[a, 3], rv[b, 0], rv[b, 1], rv[b, 2], rv[b, 3],
                          rv[c, 0], rv[c, 1], rv[c, 2], rv[c, 3])
    return -p.g_rho * s


@njit(cache=True, inline="always")
def _segment_field_gradient(ax, ay, az, ra, bx, by, bz, rb):
    """Biot-Savart factor of segment a->b: (a x b)(|a| + |b|) / (|a||b|(|a||b| + a.b)); 0 on the segment line."""
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    den = ra * rb * (ra * rb + ax * bx + ay * by + az * bz)
    if den <= 1e-300:
        return 0.0, 0.0, 0.0
    s = (ra + rb) / den
    return cx * s, cy * s, cz * s


@njit(cache=True)
def full_field(p, x: float, y: float, z: float, out: np.ndarray) -> None:
    """U, grad U, the Hessian and the third-derivative tensor per unit G rho, direct sum.

    out[0] = U, out[1:4] = g, out[4:10] = H (xx, yy, zz, xy, xz, yz), out[10:20] = T
    (xxx, yyy, zzz, xxy, xxz, xyy, yyz, xzz, yzz, xyz). T = sum_e E_e (x) grad L_e - sum_f F_f (x) grad w_f,
    with grad L_e = 2 e (r^_i + r^_j) / ((r_i + r_j)^2 - e^2) and grad w_f the Biot-Savart sum over
    the face's edges. Used to build the precomputed field; off the surface only.
    """
    rv = _vertex_offsets(p, x, y, z)
    for k in range(20):
        out[k] = 0.0
    ed = p.edge_dyads
    for e in range(p.edges.shape[0]):
        i = p.edges[e, 0]
        j = p.edges[e, 1]
        ri = rv[i, 3]
        rj = rv[j, 3]
        le = p.edge_lengths[e]
        L = _edge_log(ri, rj, le)
        rx = rv[i, 0]
        ry = rv[i, 1]
        rz = rv[i, 2]
        exx = ed[e, 0]
        eyy = ed[e, 1]
        ezz = ed[e, 2]
        exy = ed[e, 3]
        exz = ed[e, 4]
        eyz = ed[e, 5]
        ex = exx * rx + exy * ry + exz * rz
        ey = exy * rx + eyy * ry + eyz * rz
        ez = exz * rx + eyz * ry + ezz * rz
        out[0] += 0.5 * (rx * ex + ry * ey + rz * ez) * L
        out[1] -= ex * L
        out[2] -= ey * L
        out[3] -= ez * L
        out[4] += exx * L
        out[5] += eyy * L
        out[6] += ezz * L
        out[7] += exy * L
        out[8] += exz * L
        out[9] += eyz * L
        s = ri + rj
        den = s * s - le * le
        if den > 1e-300 and ri > 0.0 and rj > 0.0:
            c = 2.0 * le / den
            lx = c * (rx / ri + rv[j, 0] / rj)
            ly = c * (ry / ri + rv[j, 1] / rj)
            lz = c * (rz / ri + rv[j, 2] / rj)
            _add_t(out, 1.0, exx, eyy, ezz, exy, exz, eyz, lx, ly, lz)
    for f in range(p.faces.shape[0]):
        a = p.faces[f, 0]
        b = p.faces[f, 1]
        c = p.faces[f, 2]
        w = _solid_angle(rv[a, 0], rv[a, 1], rv[a, 2], rv[a, 3], rv[b, 0], rv[b, 1], rv[b, 2], rv[b, 3],
                         rv[c, 0], rv[c, 1], rv[c, 2], rv[c, 3])
        nx = p.face_normals[f, 0]
        ny = p.face_normals[f, 1]
        nz = p.face_normals[f, 2]
        d = p.face_offsets[f] - (nx * x + ny * y + nz * z)
        out[0] -= 0.5 * d * d * w
        out[1] += nx * d * w
        out[2] += ny * d * w
        out[3] += nz * d * w
        out[4] -= nx * nx * w
        out[5] -= ny * ny * w
        out[6] -= nz * nz * w
        out[7] -= nx * ny * w
        out[8] -= nx * nz * w
        out[9] -= ny * nz * w
        wx, wy, wz = _face_solid_angle_gradient(rv, a, b, c)
        _add_t(out, -1.0, nx * nx, ny * ny, nz * nz, nx * ny, nx * nz, ny * nz, wx, wy, wz)


@njit(cache=True, inline="always")
def _face_solid_angle_gradient(rv, a, b, c):
    """Gradient of the face's solid angle with respect to the field point (Biot-Savart over its edges)."""
    x1, y1, z1 = _segment_field_gradient(rv[a, 0], rv[a, 1], rv[a, 2], rv[a, 3], rv[b, 0], rv[b, 1], rv[b, 2], rv[b, 3])
    x2, y2, z2 = _segment_field_gradient(rv[b, 0], rv[b, 1], rv[b, 2], rv[b, 3], rv[c, 0], rv[c, 1], rv[c, 2], rv[c, 3])
    x3, y3, z3 = _segment_field_gradient(rv[c, 0], rv[c, 1], rv[c, 2], rv[c, 3], rv[a, 0], rv[a, 1], rv[a, 2], rv[a, 3])
    return x1 + x2 + x3, y1 + y2 + y3, z1 + z2 + z3


@njit(cache=True, inline="always")
def _add_t(out, sign, mxx, myy, mzz, mxy, mxz, myz, lx, ly, lz):
    # Symmetrised M (x) l; for the exact sums the result is fully symmetric, so one product per slot will do.
    out[10] += sign * mxx * lx  # xxx
    out[11] += sign * myy * ly  # yyy
    out[12] += sign * mzz * lz  # zzz
    out[13] += sign * mxx * ly  # xxy
    out[14] += sign * mxx * lz  # xxz
    out[15] += sign * myy * lx  # xyy
    out[16] += sign * myy * lz  # yyz
    out[17] += sign * mzz * lx  # xzz
    out[18] += sign * mzz * ly  # yzz
    out[19] += sign * mxy * lz  # xyz


# ---------------------------------------------------------------------------------------------
# Bounding-volume hierarchy, distance and rays
# ---------------------------------------------------------------------------------------------


@njit(cache=True)
def build_bvh(tri_lo: np.ndarray, tri_hi: np.ndarray, leaf_size: int):
    """Median-split BVH over boxes; returns (lo, hi, child, range, order)."""
    n = tri_lo.shape[0]
    cap = max(1, 2 * n)
    lo = np.empty((cap, 3))
    hi = np.empty((cap, 3))
    child = -np.ones((cap, 2), dtype=np.int64)
    rng = np.zeros((cap, 2), dtype=np.int64)
    order = np.arange(n)
    cent = 0.5 * (tri_lo + tri_hi)
    stack = np.empty((cap, 3), dtype=np.int64)  # node, start, end
    top = 0
    n_nodes = 1
    stack[0, 0] = 0
    stack[0, 1] = 0
    stack[0, 2] = n
    top = 1
    while top > 0:
        top -= 1
        node = stack[top, 0]
        s = stack[top, 1]
        t = stack[top, 2]
        for k in range(3):
            lo[node, k] = np.inf
            hi[node, k] = -np.inf
        clo = np.full(3, np.inf)
        chi = np.full(3, -np.inf)
        for m in range(s, t):
            f = order[m]
            for k in range(3):
                lo[node, k] = min(lo[node, k], tri_lo[f, k])
                hi[node, k] = max(hi[node, k], tri_hi[f, k])
                clo[k] = min(clo[k], cent[f, k])
                chi[k] = max(chi[k], cent[f, k])
        if t - s <= leaf_size:
            rng[node, 0] = s
            rng[node, 1] = t - s
            continue
        axis = 0
        ext = chi[0] - clo[0]
        for k in range(1, 3):
            if chi[k] - clo[k] > ext:
                ext = chi[k] - clo[k]
                axis = k
        keys = np.empty(t - s)
        for m in range(s, t):
            keys[m - s] = cent[order[m], axis]
        srt = np.argsort(keys, kind="mergesort")
        seg = order[s:t].copy()
        for m in range(t - s):
            order[s + m] = seg[srt[m]]
        mid = (s + t) // 2
        left = n_nodes
        right = n_nodes + 1
        n_nodes += 2
        child[node, 0] = left
        child[node, 1] = right
        stack[top, 0] = right
        stack[top, 1] = mid
        stack[top, 2] = t
        top += 1
        stack[top, 0] = left
        stack[top, 1] = s
        stack[top, 2] = mid
        top += 1
    return lo[:n_nodes].copy(), hi[:n_nodes].copy(), child[:n_nodes].copy(), rng[:n_nodes].copy(), order


@njit(cache=True, inline="always")
def _box_dist2(p, node, x, y, z) -> float:
    """Squared distance from the point to BVH node's box (0 inside)."""
    return _box_d2(p.bvh_lo, p.bvh_hi, node, x, y, z)


@njit(cache=True, inline="always")
def _box_d2(bvh_lo, bvh_hi, node, x, y, z) -> float:
    d2 = 0.0
    v = bvh_lo[node, 0] - x
    if v > 0.0:
        d2 += v * v
    v = x - bvh_hi[node, 0]
    if v > 0.0:
        d2 += v * v
    v = bvh_lo[node, 1] - y
    if v > 0.0:
        d2 += v * v
    v = y - bvh_hi[node, 1]
    if v > 0.0:
        d2 += v * v
    v = bvh_lo[node, 2] - z
    if v > 0.0:
        d2 += v * v
    v = z - bvh_hi[node, 2]
    if v > 0.0:
        d2 += v * v
    return d2


@njit(cache=True)
def closest_point_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point of triangle abc to p and its feature: 0 face, 1-3 vertex a/b/c, 4-6 edge ab/bc/ca.

    Ericson, Real-Time Collision Detection (2005), sec. 5.1.5.
    """
    abx = bx - ax
    aby = by - ay
    abz = bz - az
    acx = cx - ax
    acy = cy - ay
    acz = cz - az
    apx = px - ax
    apy = py - ay
    apz = pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, 1
    bpx = px - bx
    bpy = py - by
    bpz = pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, 4
    cpx = px - cx
    cpy = py - cy
    cpz = pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, 3
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, 6
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), 5
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, 0


@njit(cache=True, inline="always")
def _face_closest(p, f, x, y, z):
    a = p.faces[f, 0]
    b = p.faces[f, 1]
    c = p.faces[f, 2]
    vt = p.vertices
    return closest_point_triangle(x, y, z, vt[a, 0], vt[a, 1], vt[a, 2], vt[b, 0], vt[b, 1], vt[b, 2],
                                  vt[c, 0], vt[c, 1], vt[c, 2])


@njit(cache=True)
def nearest_facet(p, x: float, y: float, z: float):
    """(face, closest x, y, z, feature, squared distance) of the facet nearest to the point.

    Among facets at the same distance (the closest point on a shared edge or vertex) it keeps the
    one whose plane the point lies highest above, so the normal is the facet "under" the point.
    """
    return _nearest_bvh(p.bvh_lo, p.bvh_hi, p.bvh_child, p.bvh_range, p.bvh_faces, p.faces, p.vertices,
                        p.face_normals, x, y, z)


@njit(cache=True)
def _nearest_bvh(bvh_lo, bvh_hi, bvh_child, bvh_range, bvh_faces, faces, vt, normals, x, y, z):
    """:func:`nearest_facet` on plain arrays: a best-first walk of the BVH."""
    best = np.inf
    best_score = -np.inf
    bf = -1
    bx = 0.0
    by = 0.0
    bz = 0.0
    bfeat = 0
    stack = np.empty(_STACK, dtype=np.int64)
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if _box_d2(bvh_lo, bvh_hi, node, x, y, z) > best * (1.0 + 1e-12):
            continue
        l = bvh_child[node, 0]
        if l < 0:
            s = bvh_range[node, 0]
            for m in range(s, s + bvh_range[node, 1]):
                f = bvh_faces[m]
                a = faces[f, 0]
                b = faces[f, 1]
                c = faces[f, 2]
                cx, cy, cz, feat = closest_point_triangle(x, y, z, vt[a, 0], vt[a, 1], vt[a, 2], vt[b, 0], vt[b, 1],
                                                          vt[b, 2], vt[c, 0], vt[c, 1], vt[c, 2])
                dx = x - cx
                dy = y - cy
                dz = z - cz
                d2 = dx * dx + dy * dy + dz * dz
                score = dx * normals[f, 0] + dy * normals[f, 1] + dz * normals[f, 2]
                tie = abs(d2 - best) <= 1e-12 * max(best, 1e-300)
                if d2 < best and not tie or (tie and score > best_score):
                    if d2 < best:
                        best = d2
                    best_score = score
                    bf = f
                    bx = cx
                    by = cy
                    bz = cz
                    bfeat = feat
            continue
        r = bvh_child[node, 1]
        dl = _box_d2(bvh_lo, bvh_hi, l, x, y, z)
        dr = _box_d2(bvh_lo, bvh_hi, r, x, y, z)
        if top + 2 > _STACK:  # cannot happen for a balanced tree of < 2^60 faces
            continue
        if dl <= dr:
            stack[top] = r
            stack[top + 1] = l
        else:
            stack[top] = l
            stack[top + 1] = r
        top += 2
    return bf, bx, by, bz, bfeat, best


@njit(cache=True, inline="always")
def _pseudo_normal(p, f, feat):
    return _feature_normal(p.face_normals, p.faces, p.vertex_pseudo, p.edge_pseudo, p.face_edges, f, feat)


@njit(cache=True, inline="always")
def _feature_normal(normals, faces, vertex_pseudo, edge_pseudo, face_edges, f, feat):
    """Angle-weighted pseudo-normal of feature ``feat`` of face f (0 face, 1-3 vertex, 4-6 edge): the sign of
    (x - closest point) . normal tells inside from outside (Baerentzen & Aanaes 2005)."""
    if feat == 0:
        return normals[f, 0], normals[f, 1], normals[f, 2]
    if feat <= 3:
        v = faces[f, feat - 1]
        return vertex_pseudo[v, 0], vertex_pseudo[v, 1], vertex_pseudo[v, 2]
    e = face_edges[f, feat - 4]
    return edge_pseudo[e, 0], edge_pseudo[e, 1], edge_pseudo[e, 2]


@njit(cache=True)
def signed_distance(p, x: float, y: float, z: float) -> float:
    """Signed Euclidean distance (m) to the mesh: > 0 outside, < 0 inside, 0 on a facet."""
    f, cx, cy, cz, feat, d2 = nearest_facet(p, x, y, z)
    if d2 == 0.0:
        return 0.0
    nx, ny, nz = _pseudo_normal(p, f, feat)
    s = (x - cx) * nx + (y - cy) * ny + (z - cz) * nz
    d = math.sqrt(d2)
    return d if s >= 0.0 else -d


@njit(cache=True)
def ray_outermost(p, ox, oy, oz, dx, dy, dz):
    """Largest t >= 0 with o + t d on the mesh and the face hit there (-1 if none). Moller-Trumbore."""
    best_t = -1.0
    best_f = -1
    inv = np.empty(3)
    for k, dk in enumerate((dx, dy, dz)):
        inv[k] = 1.0 / dk if dk != 0.0 else np.inf
    stack = np.empty(_STACK, dtype=np.int64)
    stack[0] = 0
    top = 1
    vt = p.vertices
    while top > 0:
        top -= 1
        node = stack[top]
        # slab test
        tmin = 0.0
        tmax = np.inf
        hit = True
        for k, ok in enumerate((ox, oy, oz)):
            if inv[k] == np.inf:
                if ok < p.bvh_lo[node, k] or ok > p.bvh_hi[node, k]:
                    hit = False
                    break
                continue
            t1 = (p.bvh_lo[node, k] - ok) * inv[k]
            t2 = (p.bvh_hi[node, k] - ok) * inv[k]
            if t1 > t2:
                t1, t2 = t2, t1
            tmin = max(tmin, t1)
            tmax = min(tmax, t2)
        if not hit or tmin > tmax * (1.0 + 1e-12) + 1e-12 or tmax < best_t:
            continue
        l = p.bvh_child[node, 0]
        if l >= 0:
            stack[top] = l
            stack[top + 1] = p.bvh_child[node, 1]
            top += 2
            continue
        s = p.bvh_range[node, 0]
        for m in range(s, s + p.bvh_range[node, 1]):
            f = p.bvh_faces[m]
            a = p.faces[f, 0]
            b = p.faces[f, 1]
            c = p.faces[f, 2]
            e1x = vt[b, 0] - vt[a, 0]
            e1y = vt[b, 1] - vt[a, 1]
            e1z = vt[b, 2] - vt[a, 2]
            e2x = vt[c, 0] - vt[a, 0]
            e2y = vt[c, 1] - vt[a, 1]
            e2z = vt[c, 2] - vt[a, 2]
            px = dy * e2z - dz * e2y
            py = dz * e2x - dx * e2z
            pz = dx * e2y - dy * e2x
            det = e1x * px + e1y * py + e1z * pz
            if det == 0.0:
                continue
            idet = 1.0 / det
            tx = ox - vt[a, 0]
            ty = oy - vt[a, 1]
            tz = oz - vt[a, 2]
            u = (tx * px + ty * py + tz * pz) * idet
            if u < -1e-12 or u > 1.0 + 1e-12:
                continue
            qx = ty * e1z - tz * e1y
            qy = tz * e1x - tx * e1z
            qz = tx * e1y - ty * e1x
            v = (dx * qx + dy * qy + dz * qz) * idet
            if v < -1e-12 or u + v > 1.0 + 1e-12:
                continue
            t = (e2x * qx + e2y * qy + e2z * qz) * idet
            if t >= 0.0 and t > best_t:
                best_t = t
                best_f = f
    return best_t, best_f


@njit(cache=True)
def segment_hits_triangle(px, py, pz, qx, qy, qz, ax, ay, az, bx, by, bz, cx, cy, cz) -> bool:
    """True if the closed segment pq crosses the interior of triangle abc (not coplanar)."""
    dx = qx - px
    dy = qy - py
    dz = qz - pz
    e1x = bx - ax
    e1y = by - ay
    e1z = bz - az
    e2x = cx - ax
    e2y = cy - ay
    e2z = cz - az
    hx = dy * e2z - dz * e2y
    hy = dz * e2x - dx * e2z
    hz = dx * e2y - dy * e2x
    det = e1x * hx + e1y * hy + e1z * hz
    if abs(det) < 1e-300:
        return False
    idet = 1.0 / det
    sx = px - ax
    sy = py - ay
    sz = pz - az
    u = (sx * hx + sy * hy + sz * hz) * idet
    if u <= 0.0 or u >= 1.0:
        return False
    rx = sy * e1z - sz * e1y
    ry = sz * e1x - sx * e1z
    rz = sx * e1y - sy * e1x
    v = (dx * rx + dy * ry + dz * rz) * idet
    if v <= 0.0 or u + v >= 1.0:
        return False
    t = (e2x * rx + e2y * ry + e2z * rz) * idet
    return 0.0 < t < 1.0


@njit(cache=True)
def self_intersections(p, max_report: int) -> np.ndarray:
    """Pairs (f, g) of facets without a shared vertex that cross each other (up to max_report)."""
    out = np.empty((max_report, 2), dtype=np.int64)
    n = 0
    vt = p.vertices
    fc = p.faces
    stack = np.empty(_STACK, dtype=np.int64)
    for f in range(fc.shape[0]):
        lo = np.empty(3)
        hi = np.empty(3)
        for k in range(3):
            lo[k] = min(vt[fc[f, 0], k], vt[fc[f, 1], k], vt[fc[f, 2], k])
            hi[k] = max(vt[fc[f, 0], k], vt[fc[f, 1], k], vt[fc[f, 2], k])
        stack[0] = 0
        top = 1
        while top > 0:
            top -= 1
            node = stack[top]
            overlap = True
            for k in range(3):
                if p.bvh_lo[node, k] > hi[k] or p.bvh_hi[node, k] < lo[k]:
                    overlap = False
            if not overlap:
                continue
            l = p.bvh_child[node, 0]
            if l >= 0:
                stack[top] = l
                stack[top + 1] = p.bvh_child[node, 1]
                top += 2
                continue
            s = p.bvh_range[node, 0]
            for m in range(s, s + p.bvh_range[node, 1]):
                g = p.bvh_faces[m]
                if g <= f:
                    continue
                shared = False
                for i in range(3):
                    for j in range(3):
                        if fc[f, i] == fc[g, j]:
                            shared = True
                if shared:
                    continue
                hit = False
                for (t1, t2) in ((f, g), (g, f)):
                    for k in range(3):
                        a = fc[t1, k]
                        b = fc[t1, (k + 1) % 3]
                        if segment_hits_triangle(vt[a, 0], vt[a, 1], vt[a, 2], vt[b, 0], vt[b, 1], vt[b, 2],
                                                 vt[fc[t2, 0], 0], vt[fc[t2, 0], 1], vt[fc[t2, 0], 2],
                                                 vt[fc[t2, 1], 0], vt[fc[t2, 1], 1], vt[fc[t2, 1], 2],
                                                 vt[fc[t2, 2], 0], vt[fc[t2, 2], 1], vt[fc[t2, 2], 2]):
                            hit = True
                if hit:
                    if n < max_report:
                        out[n, 0] = f
                        out[n, 1] = g
                    n += 1
                    if n >= max_report:
                        return out[:n].copy()
    return out[:n].copy()


# ---------------------------------------------------------------------------------------------
# Precomputed field: tricubic Hermite interpolation plus exact near terms
# ---------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _grid_locate(p, x: float, y: float, z: float):
    """(lattice index over all levels, level, u, v, w in [0, 1]) of the finest active cell holding the point;
    index -1 if none covers it."""
    for lev in range(p.grid_h.shape[0]):
        h = p.grid_h[lev]
        fx = (x - p.grid_origin[lev, 0]) / h
        fy = (y - p.grid_origin[lev, 1]) / h
        fz = (z - p.grid_origin[lev, 2]) / h
        nx = p.grid_dims[lev, 0]
        ny = p.grid_dims[lev, 1]
        nz = p.grid_dims[lev, 2]
        if not (fx >= 0.0 and fy >= 0.0 and fz >= 0.0 and fx <= nx and fy <= ny and fz <= nz):
            continue
        ix = min(int(fx), nx - 1)
        iy = min(int(fy), ny - 1)
        iz = min(int(fz), nz - 1)
        index = p.grid_cell_offset[lev] + (iz * ny + iy) * nx + ix
        if p.grid_cell_slot[index] >= 0:
            return index, lev, fx - ix, fy - iy, fz - iz
    return -1, -1, 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def grid_cell(p, x: float, y: float, z: float):
    """(active cell index, level, u, v, w local coordinates in [0, 1]); cell -1 if none covers the point."""
    index, lev, u, v, w = _grid_locate(p, x, y, z)
    if index < 0:
        return -1, -1, 0.0, 0.0, 0.0
    return p.grid_cell_slot[index], lev, u, v, w


#: how far (fraction of a cell) a step's stages may leave the cell they started in and still use its formula
PIECE_MARGIN = 0.1
#: how far (fraction of a cell) past its cell the predicted path of a step may end (grid_step_piece): within
#: PIECE_MARGIN, with room for the stages' departure from that prediction (a stage that still leaves the
#: margin takes its own cell's formula, as accurate, and at worst costs a rejected step)
STEP_MARGIN = 0.08

#: A point sees the face it lies just below under a solid angle near 2 pi (a half-plane: 2 (pi - phi) at
#: angle phi from it). Where the largest one exceeds pi the point is below that face, within 90 degrees of
#: its plane, which is inside the body wherever the mesh's edges have interior angles of 90 degrees or more.
UNDER_SOLID_ANGLE = math.pi


@njit(cache=True, inline="always")
def grid_piece(p, x: float, y: float, z: float) -> int:
    """The lattice index (over all levels) of the finest active cell holding the point, -1 if none.

    The precomputed field is smooth inside a cell and jumps (slightly) at its faces; the integrator
    evaluates every stage of a step on the piece its start point is in (:func:`grid_field_on`), so no
    step straddles a jump.
    """
    index, _, _, _, _ = _grid_locate(p, x, y, z)
    return index


@njit(cache=True, inline="always")
def _piece_cell(p, piece: int):
    """(level, ix, iy, iz) of the cell with lattice index ``piece`` (from grid_piece)."""
    lev = 0
    while lev + 1 < p.grid_h.shape[0] and p.grid_cell_offset[lev + 1] <= piece:
        lev += 1
    flat = piece - p.grid_cell_offset[lev]
    nx = p.grid_dims[lev, 0]
    ny = p.grid_dims[lev, 1]
    return lev, flat % nx, (flat // nx) % ny, flat // (nx * ny)


@njit(cache=True, inline="always")
def _axis_exit(q0: float, v: float, a: float, lo: float, hi: float, t_max: float) -> float:
    """First time in (0, t_max] at which q0 + v t + a t^2 / 2 leaves [lo, hi] (q0 inside), else t_max."""
    t = t_max
    for bound in (hi, lo):
        c = q0 - bound  # roots of a t^2 / 2 + v t + c
        if a == 0.0:
            if v != 0.0 and 0.0 < -c / v < t:
                t = -c / v
            continue
        disc = v * v - 2.0 * a * c
        if disc < 0.0:
            continue
        q = -0.5 * (v + math.copysign(math.sqrt(disc), v))  # the stable pair: q / (a / 2) and c / q
        if q != 0.0:
            for r in (q / (0.5 * a), c / q):
                if 0.0 < r < t:
                    t = r
    return t


@njit(cache=True)
def _piece_reach(p, piece: int, x, y, z, vx, vy, vz, ax, ay, az, h: float) -> float:
    """How long within h the path x + v t + a t^2 / 2 stays within STEP_MARGIN of the cell ``piece``; -1 if the
    point itself is not that close to it."""
    lev, ix, iy, iz = _piece_cell(p, piece)
    hl = p.grid_h[lev]
    m = STEP_MARGIN * hl
    ox = p.grid_origin[lev, 0] + ix * hl - m
    oy = p.grid_origin[lev, 1] + iy * hl - m
    oz = p.grid_origin[lev, 2] + iz * hl - m
    w = hl + 2.0 * m
    if not (ox <= x <= ox + w and oy <= y <= oy + w and oz <= z <= oz + w):
        return -1.0
    t = _axis_exit(x, vx, ax, ox, ox + w, h)
    t = _axis_exit(y, vy, ay, oy, oy + w, t)
    return _axis_exit(z, vz, az, oz, oz + w, t)


@njit(cache=True, _nrt=False)
def grid_step_piece(p, piece: int, x, y, z, vx, vy, vz, ax, ay, az, h: float):
    """(piece, step) for an integration step of at most h from the point, with velocity v and acceleration a.

    A step's stages all use one cell's formula, and the field jumps (by the interpolation error) where cells
    meet: a step whose stages fall on two formulas is rejected until it fits in one, several times over. So
    the step ends where its path, x + v t + a t^2 / 2, leaves the cell by STEP_MARGIN, and the cell is the one
    among the current piece, the point's own cell and the cell the path enters next that the path stays near
    longest. (-1, h) where no cell covers the point.
    """
    best = piece
    reach = -1.0
    if piece >= 0:
        reach = _piece_reach(p, piece, x, y, z, vx, vy, vz, ax, ay, az, h)
        if reach >= h:
            return piece, h
    own = grid_piece(p, x, y, z)
    if own < 0:
        return own, h
    if own != piece:
        r = _piece_reach(p, own, x, y, z, vx, vy, vz, ax, ay, az, h)
        if r > reach:
            best = own
            reach = r
    if reach >= h:
        return best, h
    t = reach * (1.0 + 1e-6) + 1e-9
    nxt = grid_piece(p, x + (vx + 0.5 * ax * t) * t, y + (vy + 0.5 * ay * t) * t, z + (vz + 0.5 * az * t) * t)
    if nxt >= 0 and nxt != best:
        r = _piece_reach(p, nxt, x, y, z, vx, vy, vz, ax, ay, az, h)
        if r > reach:
            best = nxt
            reach = r
    if reach < 1e-6 * h:  # only by rounding at a cell face: no cut, the stages fall back to their own cells
        return own, h
    return best, reach


@njit(cache=True)
def grid_field_on(p, piece: int, x: float, y: float, z: float):
    """grid_field on the cell ``piece`` (from grid_piece) if the point lies within PIECE_MARGIN of it, else
    (or with piece -1) on the point's own cell. The cell's formula (interpolant plus its exact near terms) is smooth, and a
    margin of a tenth of a cell keeps it within the grid's accuracy (measure_error checks it).

    A point that no cell covers but inside the body lies below the grid's inner band, where a trial stage of a
    long step that crosses the surface can land. It gets the piece's formula continued, not the direct sum
    (~100 times the cost): only the exterior is physical, and the engine re-integrates up to the crossing."""
    if piece < 0:
        return grid_field(p, x, y, z)
    lev, ix, iy, iz = _piece_cell(p, piece)
    h = p.grid_h[lev]
    u = (x - p.grid_origin[lev, 0]) / h - ix
    v = (y - p.grid_origin[lev, 1]) / h - iy
    w = (z - p.grid_origin[lev, 2]) / h - iz
    cell = p.grid_cell_slot[piece]
    lo = -PIECE_MARGIN
    hi = 1.0 + PIECE_MARGIN
    if not (lo <= u <= hi and lo <= v <= hi and lo <= w <= hi):
        own, own_lev, ou, ov, ow = grid_cell(p, x, y, z)
        if own >= 0:
            cell, h, u, v, w = own, p.grid_h[own_lev], ou, ov, ow
        elif not signed_distance(p, x, y, z) < 0.0:
            return False, 0.0, 0.0, 0.0, 0.0
    val, gx, gy, gz = _cell_field(p, cell, h, u, v, w, x, y, z)
    return True, val, gx, gy, gz


@njit(cache=True, inline="always")
def _hermite(t):
    t2 = t * t
    t3 = t2 * t
    # value bases at 0 and 1, slope bases at 0 and 1, and their derivatives in t
    return (2.0 * t3 - 3.0 * t2 + 1.0, -2.0 * t3 + 3.0 * t2, t3 - 2.0 * t2 + t, t3 - t2,
            6.0 * t2 - 6.0 * t, -6.0 * t2 + 6.0 * t, 3.0 * t2 - 4.0 * t + 1.0, 3.0 * t2 - 2.0 * t)


@njit(cache=True)
def hermite_eval(p, cell: int, h: float, u: float, v: float, w: float):
    """Tricubic Hermite interpolant of the stored potential (per unit G rho) and its exact gradient."""
    bu = _hermite(u)
    bv = _hermite(v)
    bw = _hermite(w)
    # B[end][kind]: kind 0 value basis, 1 slope basis (times h); D = d/dt
    val = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    nd = p.node_data  # indexed in place: a row view per corner costs more than the arithmetic
    corners = p.cell_corners
    for corner in range(8):
        a = corner & 1
        b = (corner >> 1) & 1
        c = (corner >> 2) & 1
        row = corners[cell, corner]
        # 1D factors: value basis (Fa0), slope basis (Fa1), and derivatives
        fu0 = bu[a]
        fu1 = bu[2 + a] * h
        du0 = bu[4 + a]
        du1 = bu[6 + a] * h
        fv0 = bv[b]
        fv1 = bv[2 + b] * h
        dv0 = bv[4 + b]
        dv1 = bv[6 + b] * h
        fw0 = bw[c]
        fw1 = bw[2 + c] * h
        dw0 = bw[4 + c]
        dw1 = bw[6 + c] * h
        # data: U, Ux, Uy, Uz, Uxy, Uxz, Uyz, Uxyz  <-> (p, q, r) = 000, 100, 010, 001, 110, 101, 011, 111
        c000 = nd[row, 0]
        c100 = nd[row, 1]
        c010 = nd[row, 2]
        c001 = nd[row, 3]
        c110 = nd[row, 4]
        c101 = nd[row, 5]
        c011 = nd[row, 6]
        c111 = nd[row, 7]
        # Contract over w first: A_pq = sum_r c_pqr Fw_r
        a00 = c000 * fw0 + c001 * fw1
        a10 = c100 * fw0 + c101 * fw1
        a01 = c010 * fw0 + c011 * fw1
        a11 = c110 * fw0 + c111 * fw1
        b00 = c000 * dw0 + c001 * dw1
        b10 = c100 * dw0 + c101 * dw1
        b01 = c010 * dw0 + c011 * dw1
        b11 = c110 * dw0 + c111 * dw1
        # then over v
        s0 = a00 * fv0 + a01 * fv1  # p = 0
        s1 = a10 * fv0 + a11 * fv1  # p = 1
        t0 = a00 * dv0 + a01 * dv1
        t1 = a10 * dv0 + a11 * dv1
        q0 = b00 * fv0 + b01 * fv1
        q1 = b10 * fv0 + b11 * fv1
        val += s0 * fu0 + s1 * fu1
        gx += s0 * du0 + s1 * du1
        gy += t0 * fu0 + t1 * fu1
        gz += q0 * fu0 + q1 * fu1
    return val, gx / h, gy / h, gz / h


@njit(cache=True, _nrt=False)
def near_terms(p, cell: int, x: float, y: float, z: float):
    """Potential and its exact gradient (per unit G rho) of the cell's near edges and faces, term by term.

    Edge term 1/2 q L (q = r.E.r) has gradient -E r L + 1/2 q grad L; face term -1/2 d^2 w has
    gradient n d w - 1/2 d^2 grad w (the extra parts cancel only in the full sum).

    Just below a face (:func:`face_under`) the face's solid angle is taken 4 pi lower: the exterior field
    continued through that face (U_in + 2 pi d^2, as :func:`add_continuation`), so the field has no jump of
    its Hessian at the surface, where a step that crosses it puts trial stages. The interpolated
    remainder (the direct sum less these terms) is the same either way.
    """
    vt = p.vertices
    u = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    w_under = UNDER_SOLID_ANGLE
    d_under = 0.0
    f_under = -1
    for m in range(p.cell_face_ptr[cell], p.cell_face_ptr[cell + 1]):
        f = p.cell_faces[m]
        a = p.faces[f, 0]
        b = p.faces[f, 1]
        c = p.faces[f, 2]
        ax = vt[a, 0] - x
        ay = vt[a, 1] - y
        az = vt[a, 2] - z
        bx = vt[b, 0] - x
        by = vt[b, 1] - y
        bz = vt[b, 2] - z
        cx = vt[c, 0] - x
        cy = vt[c, 1] - y
        cz = vt[c, 2] - z
        ra = math.sqrt(ax * ax + ay * ay + az * az)
        rb = math.sqrt(bx * bx + by * by + bz * bz)
        rc = math.sqrt(cx * cx + cy * cy + cz * cz)
        w = _solid_angle(ax, ay, az, ra, bx, by, bz, rb, cx, cy, cz, rc)
        nx = p.face_normals[f, 0]
        ny = p.face_normals[f, 1]
        nz = p.face_normals[f, 2]
        d = p.face_offsets[f] - (nx * x + ny * y + nz * z)
        if w > w_under:
            w_under = w
            d_under = d
            f_under = f
        u -= 0.5 * d * d * w
        gx += nx * d * w
        gy += ny * d * w
        gz += nz * d * w
        x1, y1, z1 = _segment_field_gradient(ax, ay, az, ra, bx, by, bz, rb)
        x2, y2, z2 = _segment_field_gradient(bx, by, bz, rb, cx, cy, cz, rc)
        x3, y3, z3 = _segment_field_gradient(cx, cy, cz, rc, ax, ay, az, ra)
        hd = 0.5 * d * d
        gx -= hd * (x1 + x2 + x3)
        gy -= hd * (y1 + y2 + y3)
        gz -= hd * (z1 + z2 + z3)
        # Each near edge is a side of a near face: its term is added once, by the face that owns it here,
        # from the vertex offsets already at hand.
        own = p.cell_face_owns[m]
        if own & 1:
            u, gx, gy, gz = _add_edge_term(p, p.face_edges[f, 0], u, gx, gy, gz, ax, ay, az, ra, bx, by, bz, rb)
        if own & 2:
            u, gx, gy, gz = _add_edge_term(p, p.face_edges[f, 1], u, gx, gy, gz, bx, by, bz, rb, cx, cy, cz, rc)
        if own & 4:
            u, gx, gy, gz = _add_edge_term(p, p.face_edges[f, 2], u, gx, gy, gz, cx, cy, cz, rc, ax, ay, az, ra)
    if f_under >= 0:  # just below face f_under: the exterior field continued through it (w_f -> w_f - 4 pi)
        du, ex, ey, ez = _continuation(p, f_under, -d_under)
        u += du
        gx += ex
        gy += ey
        gz += ez
    return u, gx, gy, gz


@njit(cache=True, inline="always")
def _add_edge_term(p, e: int, u, gx, gy, gz, rx, ry, rz, ri, sx, sy, sz, rj):
    """(u, gx, gy, gz) plus the potential and gradient (per unit G rho) of edge e's term 1/2 q L_e, from the
    offsets of its two ends."""
    du, ex, ey, ez = _edge_term(p, e, rx, ry, rz, ri, sx, sy, sz, rj)
    return u + du, gx + ex, gy + ey, gz + ez


@njit(cache=True, inline="always")
def _edge_term(p, e: int, rx, ry, rz, ri, sx, sy, sz, rj):
    """Potential and gradient (per unit G rho) of edge e's term 1/2 q L_e, from the offsets of its two ends."""
    le = p.edge_lengths[e]
    L = _edge_log(ri, rj, le)
    ed = p.edge_dyads
    ex = ed[e, 0] * rx + ed[e, 3] * ry + ed[e, 4] * rz
    ey = ed[e, 3] * rx + ed[e, 1] * ry + ed[e, 5] * rz
    ez = ed[e, 4] * rx + ed[e, 5] * ry + ed[e, 2] * rz
    q = rx * ex + ry * ey + rz * ez
    gx = -ex * L
    gy = -ey * L
    gz = -ez * L
    s = ri + rj
    den = s * s - le * le
    if den > 1e-300 and ri > 0.0 and rj > 0.0:
        c = q * le / den  # 1/2 q * 2 le / den
        gx += c * (rx / ri + sx / rj)
        gy += c * (ry / ri + sy / rj)
        gz += c * (rz / ri + sz / rj)
    return 0.5 * q * L, gx, gy, gz


@njit(cache=True)
def face_edge_owners(face_ptr, cell_faces, edge_ptr, cell_edges, face_edges, n_edges: int) -> np.ndarray:
    """``cell_face_owns``: in each cell with near terms, bit k of a face's entry says that the face adds the term
    of its k-th edge; each edge of the cell's edge list is added by the first face in the list that has it."""
    own = np.zeros(cell_faces.shape[0], dtype=np.int8)
    listed = np.full(n_edges, -1, dtype=np.int64)
    taken = np.full(n_edges, -1, dtype=np.int64)
    for cell in range(face_ptr.shape[0] - 1):
        for j in range(edge_ptr[cell], edge_ptr[cell + 1]):
            listed[cell_edges[j]] = cell
        if edge_ptr[cell + 1] == edge_ptr[cell]:
            continue
        for m in range(face_ptr[cell], face_ptr[cell + 1]):
            f = cell_faces[m]
            bits = 0
            for k in range(3):
                e = face_edges[f, k]
                if listed[e] == cell and taken[e] != cell:
                    taken[e] = cell
                    bits |= 1 << k
            own[m] = bits
    return own


@njit(cache=True)
def grid_field(p, x: float, y: float, z: float):
    """(covered, U, gx, gy, gz) from the precomputed field; covered is False outside it."""
    cell, lev, u, v, w = grid_cell(p, x, y, z)
    if cell < 0:
        return False, 0.0, 0.0, 0.0, 0.0
    val, gx, gy, gz = _cell_field(p, cell, p.grid_h[lev], u, v, w, x, y, z)
    return True, val, gx, gy, gz


@njit(cache=True)
def _cell_field(p, cell: int, h: float, u: float, v: float, w: float, x: float, y: float, z: float):
    """(U, gx, gy, gz) in SI units from one cell's formula: its interpolant plus its exact near terms."""
    val, gx, gy, gz = hermite_eval(p, cell, h, u, v, w)
    if p.cell_edge_ptr[cell + 1] > p.cell_edge_ptr[cell]:
        nu, nx, ny, nz = near_terms(p, cell, x, y, z)
        val += nu
        gx += nx
        gy += ny
        gz += nz
    k = p.g_rho
    return k * val, k * gx, k * gy, k * gz


# ---------------------------------------------------------------------------------------------
# The contract with tmgym.bodies.kernel
# ---------------------------------------------------------------------------------------------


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
    are (``_direct_sum(..., continued=True)``); with piece -1 it is the true field, inside the body too."""
    if p.grid_on != 0:
        ok, _, gx, gy, gz = grid_field_on(p, piece, x, y, z)
        if ok:
            return gx, gy, gz
    _, gx, gy, gz = _direct_sum(p.vertices, p.faces, p.face_normals, p.face_offsets, p.edges, p.edge_lengths,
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
def _closest_in_cell(p, cell, x, y, z):
    """nearest_facet over the cell's near faces (same tie rule); face -1 if none is within sd_cap."""
    return _closest_listed(p, p.cell_face_ptr[cell], p.cell_face_ptr[cell + 1], x, y, z)


@njit(cache=True, _nrt=False)
def _closest_listed(p, start, stop, x, y, z):
    """The search of :func:`_closest_in_cell` over list entries start..stop-1 (within ``p.sd_cap``).

    The lists are sorted by distance from the cell centre, so the search stops at the first face whose
    lower bound (``reach``) exceeds the best so far (or the cap); a face's bounding sphere skips it when it
    cannot win either. (Not inlined, so ``p`` should be the engine's borrowed pointer: tmgym._borrow.)
    """
    cell_faces = p.cell_faces
    reach = p.cell_face_reach
    spheres = p.face_spheres
    faces = p.faces
    vt = p.vertices
    normals = p.face_normals
    cap = p.sd_cap
    best = cap * cap * (1.0 + 1e-12)
    best_score = -np.inf
    bf = -1
    bx = 0.0
    by = 0.0
    bz = 0.0
    bfeat = 0
    for m in range(start, stop):
        if reach[m] * reach[m] > best:
            break  # this face and the rest of the sorted list are farther than the best so far
        f = cell_faces[m]
        a = faces[f, 0]
        dp = (x - vt[a, 0]) * normals[f, 0] + (y - vt[a, 1]) * normals[f, 1] + (z - vt[a, 2]) * normals[f, 2]
        if dp * dp > best:
            continue  # farther than the best so far from the face's plane, so from the face
        sx = x - spheres[f, 0]
        sy = y - spheres[f, 1]
        sz = z - spheres[f, 2]
        lb = math.sqrt(sx * sx + sy * sy + sz * sz) - spheres[f, 3]
        if lb > 0.0 and lb * lb > best:
            continue
        b = faces[f, 1]
        c = faces[f, 2]
        cx, cy, cz, feat = closest_point_triangle(x, y, z, vt[a, 0], vt[a, 1], vt[a, 2], vt[b, 0], vt[b, 1],
                                                  vt[b, 2], vt[c, 0], vt[c, 1], vt[c, 2])
        dx = x - cx
        dy = y - cy
        dz = z - cz
        d2 = dx * dx + dy * dy + dz * dz
        score = dx * normals[f, 0] + dy * normals[f, 1] + dz * normals[f, 2]
        tie = bf >= 0 and abs(d2 - best) <= 1e-12 * max(best, 1e-300)
        if (d2 < best and not tie) or (tie and score > best_score):
            if d2 < best:
                best = d2
            best_score = score
            bf = f
            bx = cx
            by = cy
            bz = cz
            bfeat = feat
    return bf, bx, by, bz, bfeat, best


@njit(cache=True)
def _nearest(p, x, y, z):
    """nearest_facet, through the grid cell's near list when that is enough (within sd_cap), else the BVH."""
    if p.grid_on != 0:
        cell, _, _, _, _ = grid_cell(p, x, y, z)
        if cell >= 0 and p.cell_face_ptr[cell + 1] > p.cell_face_ptr[cell]:
            f, cx, cy, cz, feat, d2 = _closest_in_cell(p, cell, x, y, z)
            if f >= 0:
                return f, cx, cy, cz, feat, d2
    return nearest_facet(p, x, y, z)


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
                out = _signed_listed(p, start, stop, sgn, x, y, z)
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


@njit(cache=True, _nrt=False)
def _signed_listed(p, start, stop, sgn, x, y, z) -> float:
    """Signed distance from a cell's list (see :func:`_closest_listed`); sd_cap * sgn when no face is within the
    cap, NaN when that leaves the side unknown (sgn == 0)."""
    f, cx, cy, cz, feat, d2 = _closest_listed(p, start, stop, x, y, z)
    if f < 0:
        return p.sd_cap * sgn if sgn != 0 else math.nan
    if d2 == 0.0:
        return 0.0
    nx, ny, nz = _feature_normal(p.face_normals, p.faces, p.vertex_pseudo, p.edge_pseudo, p.face_edges, f, feat)
    d = math.sqrt(d2)
    return d if (x - cx) * nx + (y - cy) * ny + (z - cz) * nz >= 0.0 else -d


@njit(cache=True)
def polyhedron_normal(p, x: float, y: float, z: float):
    """Outward unit normal of the facet nearest to the point."""
    f, _, _, _, _, _ = _nearest(p, x, y, z)
    return p.face_normals[f, 0], p.face_normals[f, 1], p.face_normals[f, 2]


# ---------------------------------------------------------------------------------------------
# Per-term derivative jets (build time): U, grad, Hessian and third derivatives of single terms
# ---------------------------------------------------------------------------------------------

# Hessian slots (xx, yy, zz, xy, xz, yz) and third-derivative slots (xxx, yyy, zzz, xxy, xxz, xyy,
# yyz, xzz, yzz, xyz), the same order as full_field.
H_IDX = np.array([[0, 0], [1, 1], [2, 2], [0, 1], [0, 2], [1, 2]], dtype=np.int64)
T_IDX = np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2], [0, 0, 1], [0, 0, 2], [0, 1, 1], [1, 1, 2], [0, 2, 2],
                  [1, 2, 2], [0, 1, 2]], dtype=np.int64)


@njit(cache=True, inline="always")
def _kd(i, j) -> float:
    return 1.0 if i == j else 0.0


@njit(cache=True)
def _norm_jet(rx, ry, rz, g1, g2, g3):
    """rho = |v - x| with r = v - x; fills d rho (3), d2 rho (3, 3), d3 rho (3, 3, 3) w.r.t. x. Returns rho."""
    rho = math.sqrt(rx * rx + ry * ry + rz * rz)
    u = (rx / rho, ry / rho, rz / rho)
    for i in range(3):
        g1[i] = -u[i]
        for j in range(3):
            g2[i, j] = (_kd(i, j) - u[i] * u[j]) / rho
            for k in range(3):
                g3[i, j, k] = (_kd(i, j) * u[k] + _kd(i, k) * u[j] + _kd(j, k) * u[i]
                               - 3.0 * u[i] * u[j] * u[k]) / (rho * rho)
    return rho


@njit(cache=True)
def _edge_jet(p, e, x, y, z, out, s):
    """Adds the jet of edge term 1/2 (r.E.r) L_e (per unit G rho) to out[0:20]. s: scratch (see _scratch)."""
    vt = p.vertices
    i0 = p.edges[e, 0]
    j0 = p.edges[e, 1]
    r = s.r
    r[0] = vt[i0, 0] - x
    r[1] = vt[i0, 1] - y
    r[2] = vt[i0, 2] - z
    ri = _norm_jet(r[0], r[1], r[2], s.a1, s.a2, s.a3)
    rj = _norm_jet(vt[j0, 0] - x, vt[j0, 1] - y, vt[j0, 2] - z, s.b1, s.b2, s.b3)
    le = p.edge_lengths[e]
    a = ri + rj
    den = a * a - le * le
    if den <= 1e-300 or ri <= 0.0 or rj <= 0.0:
        return
    L = math.log((a + le) / (a - le))
    f1 = -2.0 * le / den
    f2 = 4.0 * le * a / (den * den)
    f3 = -4.0 * le * (3.0 * a * a + le * le) / (den * den * den)
    ed = p.edge_dyads[e]
    E = s.E
    E[0, 0] = ed[0]
    E[1, 1] = ed[1]
    E[2, 2] = ed[2]
    E[0, 1] = E[1, 0] = ed[3]
    E[0, 2] = E[2, 0] = ed[4]
    E[1, 2] = E[2, 1] = ed[5]
    Er = s.Er
    q = 0.0
    for i in range(3):
        Er[i] = E[i, 0] * r[0] + E[i, 1] * r[1] + E[i, 2] * r[2]
        q += r[i] * Er[i]
    L1 = s.L1
    L2 = s.L2
    for i in range(3):
        L1[i] = f1 * (s.a1[i] + s.b1[i])
    for i in range(3):
        for j in range(3):
            L2[i, j] = f2 * (s.a1[i] + s.b1[i]) * (s.a1[j] + s.b1[j]) + f1 * (s.a2[i, j] + s.b2[i, j])
    out[0] += 0.5 * q * L
    for i in range(3):
        out[1 + i] += -Er[i] * L + 0.5 * q * L1[i]
    for m in range(6):
        i = H_IDX[m, 0]
        j = H_IDX[m, 1]
        out[4 + m] += E[i, j] * L - Er[i] * L1[j] - Er[j] * L1[i] + 0.5 * q * L2[i, j]
    for m in range(10):
        i = T_IDX[m, 0]
        j = T_IDX[m, 1]
        k = T_IDX[m, 2]
        ai = s.a1[i] + s.b1[i]
        aj = s.a1[j] + s.b1[j]
        ak = s.a1[k] + s.b1[k]
        L3 = (f3 * ai * aj * ak
              + f2 * ((s.a2[i, j] + s.b2[i, j]) * ak + (s.a2[i, k] + s.b2[i, k]) * aj + (s.a2[j, k] + s.b2[j, k]) * ai)
              + f1 * (s.a3[i, j, k] + s.b3[i, j, k]))
        out[10 + m] += (E[i, j] * L1[k] + E[i, k] * L1[j] + E[j, k] * L1[i]
                        - Er[i] * L2[j, k] - Er[j] * L2[i, k] - Er[k] * L2[i, j] + 0.5 * q * L3)


@njit(cache=True)
def _segment_jet(p, va, vb, x, y, z, w1, w2, w3, s):
    """Adds the first three derivatives of one edge's Biot-Savart factor to the solid-angle jet."""
    vt = p.vertices
    ra = s.ra
    rb = s.rb
    for k in range(3):
        ra[k] = vt[va, k] - (x, y, z)[k]
        rb[k] = vt[vb, k] - (x, y, z)[k]
    pa = _norm_jet(ra[0], ra[1], ra[2], s.a1, s.a2, s.a3)
    pb = _norm_jet(rb[0], rb[1], rb[2], s.b1, s.b2, s.b3)
    t = ra[0] * rb[0] + ra[1] * rb[1] + ra[2] * rb[2]
    P = pa * pb
    D = P * P + P * t
    if D <= 1e-300:
        return
    N = pa + pb
    c = s.c
    c[0] = ra[1] * rb[2] - ra[2] * rb[1]
    c[1] = ra[2] * rb[0] - ra[0] * rb[2]
    c[2] = ra[0] * rb[1] - ra[1] * rb[0]
    wv = s.wv
    for k in range(3):
        wv[k] = ra[k] - rb[k]
    # derivatives of N, P, t, D
    N1 = s.N1
    P1 = s.P1
    t1 = s.t1
    D1 = s.D1
    for j in range(3):
        N1[j] = s.a1[j] + s.b1[j]
        P1[j] = s.a1[j] * pb + pa * s.b1[j]
        t1[j] = -(ra[j] + rb[j])
    for j in range(3):
        D1[j] = 2.0 * P * P1[j] + P1[j] * t + P * t1[j]
    sv = N / D
    s1 = s.s1
    for j in range(3):
        s1[j] = N1[j] / D - sv * D1[j] / D
    s2 = s.s2
    for j in range(3):
        for k in range(3):
            N2 = s.a2[j, k] + s.b2[j, k]
            P2 = s.a2[j, k] * pb + s.a1[j] * s.b1[k] + s.a1[k] * s.b1[j] + pa * s.b2[j, k]
            D2 = 2.0 * P1[j] * P1[k] + 2.0 * P * P2 + P2 * t + P1[j] * t1[k] + P1[k] * t1[j] + P * 2.0 * _kd(j, k)
            s2[j, k] = (N2 / D - N1[j] * D1[k] / (D * D) - s1[k] * D1[j] / D - sv * D2 / D
                        + sv * D1[j] * D1[k] / (D * D))
    for i in range(3):
        w1[i] += c[i] * sv
        for j in range(3):
            w2[i, j] += _cross_unit(j, wv, i) * sv + c[i] * s1[j]
            for k in range(3):
                w3[i, j, k] += _cross_unit(j, wv, i) * s1[k] + _cross_unit(k, wv, i) * s1[j] + c[i] * s2[j, k]


@njit(cache=True, inline="always")
def _cross_unit(j, w, i) -> float:
    """(e_j x w)_i."""
    if i == j:
        return 0.0
    if (i, j) == (0, 1):
        return w[2]
    if (i, j) == (0, 2):
        return -w[1]
    if (i, j) == (1, 2):
        return w[0]
    if (i, j) == (1, 0):
        return -w[2]
    if (i, j) == (2, 0):
        return w[1]
    return -w[0]


@njit(cache=True)
def _face_jet(p, f, x, y, z, out, s):
    """Adds the jet of face term -1/2 (n.r)^2 w_f (per unit G rho) to out[0:20]."""
    a = p.faces[f, 0]
    b = p.faces[f, 1]
    c = p.faces[f, 2]
    w = _face_solid_angle(p, f, x, y, z)
    w1 = s.w1
    w2 = s.w2
    w3 = s.w3
    w1[:] = 0.0
    w2[:] = 0.0
    w3[:] = 0.0
    _segment_jet(p, a, b, x, y, z, w1, w2, w3, s)
    _segment_jet(p, b, c, x, y, z, w1, w2, w3, s)
    _segment_jet(p, c, a, x, y, z, w1, w2, w3, s)
    n = p.face_normals[f]
    d = p.face_offsets[f] - (n[0] * x + n[1] * y + n[2] * z)
    out[0] += -0.5 * d * d * w
    for i in range(3):
        out[1 + i] += n[i] * d * w - 0.5 * d * d * w1[i]
    for m in range(6):
        i = H_IDX[m, 0]
        j = H_IDX[m, 1]
        out[4 + m] += -n[i] * n[j] * w + d * (n[i] * w1[j] + n[j] * w1[i]) - 0.5 * d * d * w2[i, j]
    for m in range(10):
        i = T_IDX[m, 0]
        j = T_IDX[m, 1]
        k = T_IDX[m, 2]
        out[10 + m] += (-(n[i] * n[j] * w1[k] + n[i] * n[k] * w1[j] + n[j] * n[k] * w1[i])
                        + d * (n[i] * w2[j, k] + n[j] * w2[i, k] + n[k] * w2[i, j]) - 0.5 * d * d * w3[i, j, k])


class _Scratch(NamedTuple):
    r: np.ndarray
    ra: np.ndarray
    rb: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    a3: np.ndarray
    b1: np.ndarray
    b2: np.ndarray
    b3: np.ndarray
    E: np.ndarray
    Er: np.ndarray
    L1: np.ndarray
    L2: np.ndarray
    c: np.ndarray
    wv: np.ndarray
    N1: np.ndarray
    P1: np.ndarray
    t1: np.ndarray
    D1: np.ndarray
    s1: np.ndarray
    s2: np.ndarray
    w1: np.ndarray
    w2: np.ndarray
    w3: np.ndarray


@njit(cache=True)
def make_scratch():
    v3 = np.empty
    return _Scratch(v3(3), v3(3), v3(3), v3(3), v3((3, 3)), v3((3, 3, 3)), v3(3), v3((3, 3)), v3((3, 3, 3)),
                    v3((3, 3)), v3(3), v3(3), v3((3, 3)), v3(3), v3(3), v3(3), v3(3), v3(3), v3(3), v3(3),
                    v3((3, 3)), v3(3), v3((3, 3)), v3((3, 3, 3)))


@njit(cache=True)
def terms_jet(p, face_ids, edge_ids, x: float, y: float, z: float, out: np.ndarray, s) -> None:
    """Sum of the jets (U, grad, H, T per unit G rho; full_field's layout) of the listed faces and edges.

    Over all faces and edges this equals full_field; over a subset it is the exact contribution
    of those terms, whose derivatives do not cancel the way the full sums' do.
    """
    for k in range(20):
        out[k] = 0.0
    for m in range(edge_ids.shape[0]):
        _edge_jet(p, edge_ids[m], x, y, z, out, s)
    for m in range(face_ids.shape[0]):
        _face_jet(p, face_ids[m], x, y, z, out, s)


# ---------------------------------------------------------------------------------------------
# The same jets restricted to what the Hermite data need: U, Ux, Uy, Uz, Uxy, Uxz, Uyz, Uxyz
# ---------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _rho_mixed(rx, ry, rz):
    """rho = |r| (r = v - x) and its x-derivatives: gradient, the xy/xz/yz second and the xyz third."""
    rho = math.sqrt(rx * rx + ry * ry + rz * rz)
    ux = rx / rho
    uy = ry / rho
    uz = rz / rho
    ir = 1.0 / rho
    return (rho, -ux, -uy, -uz, -ux * uy * ir, -ux * uz * ir, -uy * uz * ir, -3.0 * ux * uy * uz * ir * ir)


@njit(cache=True)
def edge_jet8(p, e, x, y, z, out) -> None:
    """Adds (U, Ux, Uy, Uz, Uxy, Uxz, Uyz, Uxyz) of edge term 1/2 (r.E.r) L_e (per unit G rho) to out[0:8]."""
    vt = p.vertices
    i0 = p.edges[e, 0]
    j0 = p.edges[e, 1]
    rx = vt[i0, 0] - x
    ry = vt[i0, 1] - y
    rz = vt[i0, 2] - z
    ri, aix, aiy, aiz, aixy, aixz, aiyz, aixyz = _rho_mixed(rx, ry, rz)
    rj, ajx, ajy, ajz, ajxy, ajxz, ajyz, ajxyz = _rho_mixed(vt[j0, 0] - x, vt[j0, 1] - y, vt[j0, 2] - z)
    le = p.edge_lengths[e]
    a = ri + rj
    den = a * a - le * le
    if den <= 1e-300 or ri <= 0.0 or rj <= 0.0:
        return
    L = math.log((a + le) / (a - le))
    f1 = -2.0 * le / den
    f2 = 4.0 * le * a / (den * den)
    f3 = -4.0 * le * (3.0 * a * a + le * le) / (den * den * den)
    ax = aix + ajx
    ay = aiy + ajy
    az = aiz + ajz
    axy = aixy + ajxy
    axz = aixz + ajxz
    ayz = aiyz + ajyz
    axyz = aixyz + ajxyz
    lx = f1 * ax
    ly = f1 * ay
    lz = f1 * az
    lxy = f2 * ax * ay + f1 * axy
    lxz = f2 * ax * az + f1 * axz
    lyz = f2 * ay * az + f1 * ayz
    lxyz = f3 * ax * ay * az + f2 * (axy * az + axz * ay + ayz * ax) + f1 * axyz
    ed = p.edge_dyads[e]
    exx = ed[0]
    eyy = ed[1]
    ezz = ed[2]
    exy = ed[3]
    exz = ed[4]
    eyz = ed[5]
    erx = exx * rx + exy * ry + exz * rz
    ery = exy * rx + eyy * ry + eyz * rz
    erz = exz * rx + eyz * ry + ezz * rz
    q = rx * erx + ry * ery + rz * erz
    out[0] += 0.5 * q * L
    out[1] += -erx * L + 0.5 * q * lx
    out[2] += -ery * L + 0.5 * q * ly
    out[3] += -erz * L + 0.5 * q * lz
    out[4] += exy * L - erx * ly - ery * lx + 0.5 * q * lxy
    out[5] += exz * L - erx * lz - erz * lx + 0.5 * q * lxz
    out[6] += eyz * L - ery * lz - erz * ly + 0.5 * q * lyz
    out[7] += (exy * lz + exz * ly + eyz * lx - erx * lyz - ery * lxz - erz * lxy + 0.5 * q * lxyz)


@njit(cache=True, inline="always")
def _segment_mixed(ax, ay, az, bx, by, bz):
    """Biot-Savart factor K = (a x b) s of segment a->b and the parts of its x-derivatives the face jet needs.

    Returns K (3), dK_i/dx_j for (i, j) = (x, y), (x, z), (y, z) and d2K_x/dydz.
    """
    ra, _, _, _, _, _, _, _ = _rho_mixed(ax, ay, az)
    rb, _, _, _, _, _, _, _ = _rho_mixed(bx, by, bz)
    # first derivatives of |a|, |b| (w.r.t. the field point: -unit vectors) and the yz second ones
    uax = ax / ra
    uay = ay / ra
    uaz = az / ra
    ubx = bx / rb
    uby = by / rb
    ubz = bz / rb
    t = ax * bx + ay * by + az * bz
    P = ra * rb
    D = P * P + P * t
    if D <= 1e-300:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    N = ra + rb
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    wx = ax - bx
    wy = ay - by
    wz = az - bz
    # d/dx_j of rho_a: -ua_j ; of rho_b: -ub_j
    n1 = (-(uax + ubx), -(uay + uby), -(uaz + ubz))
    p1 = (-(uax * rb + ra * ubx), -(uay * rb + ra * uby), -(uaz * rb + ra * ubz))
    t1 = (-(ax + bx), -(ay + by), -(az + bz))
    d1 = (2.0 * P * p1[0] + p1[0] * t + P * t1[0], 2.0 * P * p1[1] + p1[1] * t + P * t1[1],
          2.0 * P * p1[2] + p1[2] * t + P * t1[2])
    s = N / D
    s1x = n1[0] / D - s * d1[0] / D
    s1y = n1[1] / D - s * d1[1] / D
    s1z = n1[2] / D - s * d1[2] / D
    # second derivative (y, z) of N, P, D
    a2 = -uay * uaz / ra
    b2 = -uby * ubz / rb
    n2 = a2 + b2
    p2 = a2 * rb + uay * ubz + uaz * uby + ra * b2  # (-ua_y)(-ub_z) + (-ua_z)(-ub_y) = ua_y ub_z + ua_z ub_y
    d2 = 2.0 * p1[1] * p1[2] + 2.0 * P * p2 + p2 * t + p1[1] * t1[2] + p1[2] * t1[1]
    s2yz = n2 / D - n1[1] * d1[2] / (D * D) - s1z * d1[1] / D - s * d2 / D + s * d1[1] * d1[2] / (D * D)
    kx = cx * s
    ky = cy * s
    kz = cz * s
    # (e_j x w)_i: (x, y) -> w_z, (x, z) -> -w_y, (y, z) -> w_x
    kxy = wz * s + cx * s1y
    kxz = -wy * s + cx * s1z
    kyz = wx * s + cy * s1z
    kxyz = wz * s1z + (-wy) * s1y + cx * s2yz
    return kx, ky, kz, kxy, kxz, kyz, kxyz


@njit(cache=True)
def face_jet8(p, f, x, y, z, out) -> None:
    """Adds (U, Ux, Uy, Uz, Uxy, Uxz, Uyz, Uxyz) of face term -1/2 (n.r)^2 w_f (per unit G rho) to out[0:8]."""
    vt = p.vertices
    a = p.faces[f, 0]
    b = p.faces[f, 1]
    c = p.faces[f, 2]
    ax = vt[a, 0] - x
    ay = vt[a, 1] - y
    az = vt[a, 2] - z
    bx = vt[b, 0] - x
    by = vt[b, 1] - y
    bz = vt[b, 2] - z
    cx = vt[c, 0] - x
    cy = vt[c, 1] - y
    cz = vt[c, 2] - z
    w = _solid_angle(ax, ay, az, math.sqrt(ax * ax + ay * ay + az * az), bx, by, bz,
                     math.sqrt(bx * bx + by * by + bz * bz), cx, cy, cz, math.sqrt(cx * cx + cy * cy + cz * cz))
    k1 = _segment_mixed(ax, ay, az, bx, by, bz)
    k2 = _segment_mixed(bx, by, bz, cx, cy, cz)
    k3 = _segment_mixed(cx, cy, cz, ax, ay, az)
    wx = k1[0] + k2[0] + k3[0]
    wy = k1[1] + k2[1] + k3[1]
    wz = k1[2] + k2[2] + k3[2]
    wxy = k1[3] + k2[3] + k3[3]
    wxz = k1[4] + k2[4] + k3[4]
    wyz = k1[5] + k2[5] + k3[5]
    wxyz = k1[6] + k2[6] + k3[6]
    nx = p.face_normals[f, 0]
    ny = p.face_normals[f, 1]
    nz = p.face_normals[f, 2]
    d = p.face_offsets[f] - (nx * x + ny * y + nz * z)
    hd2 = 0.5 * d * d
    out[0] += -hd2 * w
    out[1] += nx * d * w - hd2 * wx
    out[2] += ny * d * w - hd2 * wy
    out[3] += nz * d * w - hd2 * wz
    out[4] += -nx * ny * w + d * (nx * wy + ny * wx) - hd2 * wxy
    out[5] += -nx * nz * w + d * (nx * wz + nz * wx) - hd2 * wxz
    out[6] += -ny * nz * w + d * (ny * wz + nz * wy) - hd2 * wyz
    out[7] += (-(nx * ny * wz + nx * nz * wy + ny * nz * wx) + d * (nx * wyz + ny * wxz + nz * wxy) - hd2 * wxyz)


@njit(cache=True)
def full_field8(p, x: float, y: float, z: float, out: np.ndarray) -> None:
    """(U, Ux, Uy, Uz, Uxy, Uxz, Uyz, Uxyz) per unit G rho of the whole mesh: the Hermite node data.

    Uses U_xyz = sum_e E_e,xy dL_e/dz - sum_f n_x n_y dw_f/dz, so only z-derivatives are needed.
    """
    rv = _vertex_offsets(p, x, y, z)
    u = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    hxy = 0.0
    hxz = 0.0
    hyz = 0.0
    txyz = 0.0
    ed = p.edge_dyads
    for e in range(p.edges.shape[0]):
        i = p.edges[e, 0]
        j = p.edges[e, 1]
        ri = rv[i, 3]
        rj = rv[j, 3]
        le = p.edge_lengths[e]
        L = _edge_log(ri, rj, le)
        rx = rv[i, 0]
        ry = rv[i, 1]
        rz = rv[i, 2]
        ex = ed[e, 0] * rx + ed[e, 3] * ry + ed[e, 4] * rz
        ey = ed[e, 3] * rx + ed[e, 1] * ry + ed[e, 5] * rz
        ez = ed[e, 4] * rx + ed[e, 5] * ry + ed[e, 2] * rz
        u += (rx * ex + ry * ey + rz * ez) * L
        gx -= ex * L
        gy -= ey * L
        gz -= ez * L
        hxy += ed[e, 3] * L
        hxz += ed[e, 4] * L
        hyz += ed[e, 5] * L
        s = ri + rj
        den = s * s - le * le
        if den > 1e-300 and ri > 0.0 and rj > 0.0:
            txyz += ed[e, 3] * 2.0 * le / den * (rz / ri + rv[j, 2] / rj)
    uf = 0.0
    for f in range(p.faces.shape[0]):
        a = p.faces[f, 0]
        b = p.faces[f, 1]
        c = p.faces[f, 2]
        w = _solid_angle(rv[a, 0], rv[a, 1], rv[a, 2], rv[a, 3], rv[b, 0], rv[b, 1], rv[b, 2], rv[b, 3],
                         rv[c, 0], rv[c, 1], rv[c, 2], rv[c, 3])
        nx = p.face_normals[f, 0]
        ny = p.face_normals[f, 1]
        nz = p.face_normals[f, 2]
        d = p.face_offsets[f] - (nx * x + ny * y + nz * z)
        dw = d * w
        uf += d * dw
        gx += nx * dw
        gy += ny * dw
        gz += nz * dw
        hxy -= nx * ny * w
        hxz -= nx * nz * w
        hyz -= ny * nz * w
        wz = (_segment_z(rv, a, b) + _segment_z(rv, b, c) + _segment_z(rv, c, a))
        txyz -= nx * ny * wz
    out[0] = 0.5 * (u - uf)
    out[1] = gx
    out[2] = gy
    out[3] = gz
    out[4] = hxy
    out[5] = hxz
    out[6] = hyz
    out[7] = txyz


@njit(cache=True, inline="always")
def _segment_z(rv, a, b) -> float:
    """z-component of the Biot-Savart factor of segment a->b (vectors from the field point)."""
    ax = rv[a, 0]
    ay = rv[a, 1]
    az = rv[a, 2]
    ra = rv[a, 3]
    bx = rv[b, 0]
    by = rv[b, 1]
    bz = rv[b, 2]
    rb = rv[b, 3]
    den = ra * rb * (ra * rb + ax * bx + ay * by + az * bz)
    if den <= 1e-300:
        return 0.0
    return (ax * by - ay * bx) * (ra + rb) / den


@njit(cache=True)
def face_under(p, x: float, y: float, z: float) -> int:
    """The face that fills the largest solid angle of the view from the point, if above UNDER_SOLID_ANGLE; else -1.

    The rule :func:`near_terms` applies to its cell's faces (the face it finds is always among them)."""
    best = UNDER_SOLID_ANGLE
    under = -1
    for f in range(p.faces.shape[0]):
        w = _face_solid_angle(p, f, x, y, z)
        if w > best:
            best = w
            under = f
    return under


@njit(cache=True, inline="always")
def _continuation_terms(nx: float, ny: float, nz: float, height: float):
    """Potential and gradient (per unit G rho) that continue the exterior field through a face of normal n at
    ``height`` above its plane (< 0 below): 2 pi height^2 and 4 pi height n."""
    k = 4.0 * math.pi
    return 0.5 * k * height * height, k * height * nx, k * height * ny, k * height * nz


@njit(cache=True, inline="always")
def _continuation(p, f: int, height: float):
    """:func:`_continuation_terms` of face f."""
    return _continuation_terms(p.face_normals[f, 0], p.face_normals[f, 1], p.face_normals[f, 2], height)


@njit(cache=True)
def add_continuation(p, f: int, x: float, y: float, z: float, out: np.ndarray) -> None:
    """Turn the interior node data ``out`` (as full_field8, per unit G rho) at a point below face f into the
    exterior field continued through f: U + 2 pi d^2 with d the height above f's plane (d < 0 here).

    Inside, lap U = -4 pi; the added term has Laplacian +4 pi and vanishes with its gradient on the
    plane, so the sum is harmonic and joins the exterior field smoothly across the face.
    """
    nx = p.face_normals[f, 0]
    ny = p.face_normals[f, 1]
    nz = p.face_normals[f, 2]
    du, gx, gy, gz = _continuation(p, f, nx * x + ny * y + nz * z - p.face_offsets[f])
    k = 4.0 * math.pi
    out[0] += du
    out[1] += gx
    out[2] += gy
    out[3] += gz
    out[4] += k * nx * ny
    out[5] += k * nx * nz
    out[6] += k * ny * nz
