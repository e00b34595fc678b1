"""Test-only derivative jets of the polyhedron field: U, grad U, the Hessian and the third derivatives.

:func:`full_field` gives all twenty for the whole mesh (direct sums), :func:`terms_jet` the same for a
subset of faces and edges (through per-term jets, with a scratch from :func:`make_scratch`). The tests use
them as an independent check of the eight-slot node data the precomputed field stores
(``tmgym.bodies._polyhedron_node_data``).

Exports: ``full_field``, ``terms_jet``, ``make_scratch``, ``H_IDX``, ``T_IDX``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from tmgym.bodies._polyhedron_direct import edge_log, face_solid_angle, segment_field_gradient, solid_angle, vertex_offsets


@njit(cache=True)
def full_field(p, x: float, y: float, z: float, out: np.ndarray) -> None:
    """U, grad U, the Hessian and the third-derivative tensor per unit G rho, direct sum.

    out[0] = U, out[1:4] = g, out[4:10] = H (xx, yy, zz, xy, xz, yz), out[10:20] = T
    (xxx, yyy, zzz, xxy, xxz, xyy, yyz, xzz, yzz, xyz). T = sum_e E_e (x) grad L_e - sum_f F_f (x) grad w_f,
    with grad L_e = 2 e (r^_i + r^_j) / ((r_i + r_j)^2 - e^2) and grad w_f the Biot-Savart sum over
    the face's edges. Used to build the precomputed field; off the surface only.
    """
    rv = vertex_offsets(p, x, y, z)
    for k in range(20):
        out[k] = 0.0
    ed = p.edge_dyads
    for e in range(p.edges.shape[0]):
        i = p.edges[e, 0]
        j = p.edges[e, 1]
        ri = rv[i, 3]
        rj = rv[j, 3]
        le = p.edge_lengths[e]
        L = edge_log(ri, rj, le)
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
        w = solid_angle(rv[a, 0], rv[a, 1], rv[a, 2], rv[a, 3], rv[b, 0], rv[b, 1], rv[b, 2], rv[b, 3],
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
    x1, y1, z1 = segment_field_gradient(rv[a, 0], rv[a, 1], rv[a, 2], rv[a, 3], rv[b, 0], rv[b, 1], rv[b, 2], rv[b, 3])
    x2, y2, z2 = segment_field_gradient(rv[b, 0], rv[b, 1], rv[b, 2], rv[b, 3], rv[c, 0], rv[c, 1], rv[c, 2], rv[c, 3])
    x3, y3, z3 = segment_field_gradient(rv[c, 0], rv[c, 1], rv[c, 2], rv[c, 3], rv[a, 0], rv[a, 1], rv[a, 2], rv[a, 3])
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
    w = face_solid_angle(p, f, x, y, z)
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
