"""Exact node data of the precomputed field: U and the derivatives a tricubic Hermite cell stores.

A cell corner stores (U, Ux, Uy, Uz, Uxy, Uxz, Uyz, Uxyz) per unit G rho. :func:`full_field8` gives
them for the whole mesh; :func:`edge_jet8` and :func:`face_jet8` for single edge and face terms, which a
cell with exact near terms subtracts from its corners (their derivatives do not cancel the way the
full sums' do); :func:`add_continuation` turns interior data into the exterior field continued through
a facet. Build time only (:mod:`tmgym.bodies.field_grid`).

Exports: ``full_field8``, ``edge_jet8``, ``face_jet8``, ``add_continuation``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._polyhedron_direct import continuation, edge_log, solid_angle, vertex_offsets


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
    w = solid_angle(ax, ay, az, math.sqrt(ax * ax + ay * ay + az * az), bx, by, bz,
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
    rv = vertex_offsets(p, x, y, z)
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
        L = edge_log(ri, rj, le)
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
        w = solid_angle(rv[a, 0], rv[a, 1], rv[a, 2], rv[a, 3], rv[b, 0], rv[b, 1], rv[b, 2], rv[b, 3],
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
def add_continuation(p, f: int, x: float, y: float, z: float, out: np.ndarray) -> None:
    """Turn the interior node data ``out`` (as full_field8, per unit G rho) at a point below face f into the
    exterior field continued through f: U + 2 pi d^2 with d the height above f's plane (d < 0 here).

    Inside, lap U = -4 pi; the added term has Laplacian +4 pi and vanishes with its gradient on the
    plane, so the sum is harmonic and joins the exterior field smoothly across the face.
    """
    nx = p.face_normals[f, 0]
    ny = p.face_normals[f, 1]
    nz = p.face_normals[f, 2]
    du, gx, gy, gz = continuation(p, f, nx * x + ny * y + nz * z - p.face_offsets[f])
    k = 4.0 * math.pi
    out[0] += du
    out[1] += gx
    out[2] += gy
    out[3] += gz
    out[4] += k * nx * ny
    out[5] += k * nx * nz
    out[6] += k * ny * nz
