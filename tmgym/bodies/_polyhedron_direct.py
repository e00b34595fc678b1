"""The exact gravity of a constant-density closed triangle mesh: the Werner & Scheeres (1997) direct sums.

With r_i = v_i - x for every vertex, L_e = ln((r_i + r_j + e_ij) / (r_i + r_j - e_ij)) per edge and the
signed solid angle w_f of every face seen from x (sum 4 pi inside, 0 outside):

    U      =  1/2 G rho sum_e r_e.E_e.r_e L_e  -  1/2 G rho sum_f (n_f.r_f)^2 w_f
    grad U = -G rho sum_e E_e.r_e L_e          +  G rho sum_f n_f (n_f.r_f) w_f
    H      =  G rho sum_e E_e L_e              -  G rho sum_f n_f n_f^T w_f
    lap U  = -G rho sum_f w_f

E_e = n_A n_A,e^T + n_B n_B,e^T is the (symmetric) edge dyad of the two faces meeting at edge e,
n_X,e the outward in-plane normal of face X at that edge. Everything per edge and face that does
not depend on x is precomputed in :class:`~._polyhedron_arrays.PolyhedronArrays`. Also here: the
continuation of the exterior field through a facet (what an integrator's trial stages below the
surface get), and the per-term pieces the precomputed field and its node data reuse.

Exports: ``direct_field``, ``direct_sum``, ``direct_laplacian`` (whole-mesh sums); ``edge_log``,
``fast_atan2``, ``solid_angle``, ``face_solid_angle``, ``vertex_offsets``, ``segment_field_gradient``
(single terms); ``UNDER_SOLID_ANGLE``, ``face_under``, ``continuation_terms``, ``continuation`` (the
continuation below a facet).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def edge_log(ri: float, rj: float, le: float) -> float:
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
def solid_angle(ax, ay, az, ra, bx, by, bz, rb, cx, cy, cz, rc) -> float:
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
def face_solid_angle(p, f: int, x: float, y: float, z: float) -> float:
    ax, ay, az, bx, by, bz, cx, cy, cz = _face_offsets(p, f, x, y, z)
    return solid_angle(ax, ay, az, math.sqrt(ax * ax + ay * ay + az * az), bx, by, bz,
                        math.sqrt(bx * bx + by * by + bz * bz), cx, cy, cz, math.sqrt(cx * cx + cy * cy + cz * cz))


@njit(cache=True, inline="always")
def vertex_offsets(p, x, y, z):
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
    return direct_sum(p.vertices, p.faces, p.face_normals, p.face_offsets, p.edges, p.edge_lengths, p.edge_dyads,
                       p.g_rho, x, y, z, False)


@njit(cache=True)
def direct_sum(vertices, faces, face_normals, face_offsets, edges, edge_lengths, edge_dyads, g_rho, x, y, z,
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
        L = edge_log(rv[i, 3], rv[j, 3], edge_lengths[e])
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
        w = solid_angle(rv[a, 0], rv[a, 1], rv[a, 2], rv[a, 3], rv[b, 0], rv[b, 1], rv[b, 2], rv[b, 3],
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
        cu, cx, cy, cz = continuation_terms(face_normals[f_under, 0], face_normals[f_under, 1],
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
    rv = vertex_offsets(p, x, y, z)
    s = 0.0
    for f in range(p.faces.shape[0]):
        a = p.faces[f, 0]
        b = p.faces[f, 1]
        c = p.faces[f, 2]
        s += solid_angle(rv[a, 0], rv[a, 1], rv[a, 2], rv[a, 3], rv[b, 0], rv[b, 1], rv[b, 2], rv[b, 3],
                          rv[c, 0], rv[c, 1], rv[c, 2], rv[c, 3])
    return -p.g_rho * s


@njit(cache=True, inline="always")
def segment_field_gradient(ax, ay, az, ra, bx, by, bz, rb):
    """Biot-Savart factor of segment a->b: (a x b)(|a| + |b|) / (|a||b|(|a||b| + a.b)); 0 on the segment line."""
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    den = ra * rb * (ra * rb + ax * bx + ay * by + az * bz)
    if den <= 1e-300:
        return 0.0, 0.0, 0.0
    s = (ra + rb) / den
    return cx * s, cy * s, cz * s


#: A point sees the face it lies just below under a solid angle near 2 pi (a half-plane: 2 (pi - phi) at
#: angle phi from it). Where the largest one exceeds pi the point is below that face, within 90 degrees of
#: its plane, which is inside the body wherever the mesh's edges have interior angles of 90 degrees or more.
UNDER_SOLID_ANGLE = math.pi


@njit(cache=True)
def face_under(p, x: float, y: float, z: float) -> int:
    """The face that fills the largest solid angle of the view from the point, if above UNDER_SOLID_ANGLE; else -1.

    The rule :func:`near_terms` applies to its cell's faces (the face it finds is always among them)."""
    best = UNDER_SOLID_ANGLE
    under = -1
    for f in range(p.faces.shape[0]):
        w = face_solid_angle(p, f, x, y, z)
        if w > best:
            best = w
            under = f
    return under


@njit(cache=True, inline="always")
def continuation_terms(nx: float, ny: float, nz: float, height: float):
    """Potential and gradient (per unit G rho) that continue the exterior field through a face of normal n at
    ``height`` above its plane (< 0 below): 2 pi height^2 and 4 pi height n."""
    k = 4.0 * math.pi
    return 0.5 * k * height * height, k * height * nx, k * height * ny, k * height * nz


@njit(cache=True, inline="always")
def continuation(p, f: int, height: float):
    """:func:`continuation_terms` of face f."""
    return continuation_terms(p.face_normals[f, 0], p.face_normals[f, 1], p.face_normals[f, 2], height)
