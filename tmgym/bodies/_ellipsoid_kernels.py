"""Compiled exterior field of a homogeneous triaxial ellipsoid (and its analytic continuation).

With lambda the largest root of x^2/(a^2+l) + y^2/(b^2+l) + z^2/(c^2+l) = 1 and
A, B, C = a^2+l, b^2+l, c^2+l (MacMillan 1930; Scheeres 1994):

    U   = 3/2 GM R_F(A, B, C) - 1/2 GM [x^2 R_D(B,C,A) + y^2 R_D(A,C,B) + z^2 R_D(A,B,C)]
    g_x = -GM x R_D(B, C, A)   (and cyclically),   g = grad U, U > 0.

On and outside the surface lambda >= 0. For points just below the surface we keep the
*largest* root, which then lies in (-c^2, 0): that is the analytic continuation of the exterior
field, smooth across the surface, which trial integration steps need (the true interior field
has a kink in its gradient at the surface).

The continuation is singular on the focal ellipse of the confocal family (z = 0,
x^2/(a^2-c^2) + y^2/(b^2-c^2) <= 1, where lambda reaches -c^2): g_z changes sign across it, and
for b = c the field diverges on the focal segment. So within the thin confocal lens
C = c^2 + lambda < ``LENS`` c^2 around it (semi-thickness sqrt(LENS) c; at the tip of the a axis
it begins (1 - LENS) c^2 / (2a) below the surface) the kernels return the true interior field
(lambda = 0) instead: finite everywhere, with a jump at the lens that only trial stages deep
inside the body ever see (the integrator rejects such a step and shortens it).
"""

from __future__ import annotations

import math

from numba import njit

from .carlson import carlson_rd_cyclic, carlson_rf

#: below this fraction of c^2, C = c^2 + lambda is inside the lens around the focal ellipse: interior field there
LENS = 0.01


@njit(cache=True)
def _on_focal_set(a2: float, b2: float, c2: float, x2: float, y2: float, z2: float) -> bool:
    """True where the largest root is <= -c^2: z = 0 (and y = 0 when b = c), inside the focal ellipse."""
    if z2 != 0.0:
        return False
    s = 0.0
    if b2 > c2:
        s += y2 / (b2 - c2)
    elif y2 != 0.0:
        return False
    if a2 > c2:
        s += x2 / (a2 - c2)
    elif x2 != 0.0:
        return False
    return s <= 1.0


@njit(cache=True)
def _field_lambda(a2: float, b2: float, c2: float, x: float, y: float, z: float) -> float:
    """lambda of the formula used at (x, y, z): the confocal root, or 0 (interior field) inside the lens."""
    lam = confocal_lambda(a2, b2, c2, x, y, z)
    if c2 + lam < LENS * c2:
        return 0.0
    return lam


@njit(cache=True)
def confocal_lambda(a2: float, b2: float, c2: float, x: float, y: float, z: float) -> float:
    """Largest root lambda > -c^2 of sum x_i^2 / (a_i^2 + lambda) = 1 (safeguarded Newton)."""
    x2 = x * x
    y2 = y * y
    z2 = z * z
    if _on_focal_set(a2, b2, c2, x2, y2, z2):
        return -c2  # no root above -c^2: F(l) -> F(-c^2) <= 0 as l -> -c^2
    r2 = x2 + y2 + z2
    s2 = x2 / a2 + y2 / b2 + z2 / c2
    # Lower and upper bounds of the root: r^2 - a^2 <= lambda <= r^2 - c^2, and lambda > -c^2.
    lo = max(r2 - a2, -c2)
    hi = r2 - c2
    if s2 >= 1.0:
        lam = max(0.0, r2 - a2)  # a lower bound: Newton on the convex F climbs monotonically
    else:
        lam = 0.0  # an upper bound for interior points; overshoots are caught by the bracket
    tol = 1e-15 * a2
    for _ in range(100):
        ia = 1.0 / (a2 + lam)
        ib = 1.0 / (b2 + lam)
        ic = 1.0 / (c2 + lam)
        f = x2 * ia + y2 * ib + z2 * ic - 1.0
        if f > 0.0:
            lo = max(lo, lam)
        else:
            hi = min(hi, lam)
        df = -(x2 * ia * ia + y2 * ib * ib + z2 * ic * ic)
        if df == 0.0:
            break
        step = f / df
        if abs(step) <= tol * (1.0 + abs(lam) / a2):
            lam -= step
            break
        new = lam - step
        if new <= max(lo, -c2) or new >= hi:
            # Newton left the bracket (an overshoot from an interior point): bisect instead.
            new = 0.5 * (max(lo, -c2) + min(hi, lam))
        lam = new
    return lam


@njit(cache=True)
def ellipsoid_acceleration(a: float, b: float, c: float, gm: float, x: float, y: float, z: float):
    """Gravitational acceleration (m/s^2) of the ellipsoid at (x, y, z): exterior formula, continued below the
    surface (the interior field inside the lens around the focal ellipse)."""
    a2 = a * a
    b2 = b * b
    c2 = c * c
    lam = _field_lambda(a2, b2, c2, x, y, z)
    A = a2 + lam
    B = b2 + lam
    C = c2 + lam
    rd_x, rd_y, rd_z = carlson_rd_cyclic(A, B, C)
    return -gm * x * rd_x, -gm * y * rd_y, -gm * z * rd_z


@njit(cache=True)
def ellipsoid_potential(a: float, b: float, c: float, gm: float, x: float, y: float, z: float) -> float:
    """Gravitational potential U (m^2/s^2, positive) of the ellipsoid at (x, y, z)."""
    a2 = a * a
    b2 = b * b
    c2 = c * c
    lam = _field_lambda(a2, b2, c2, x, y, z)
    A = a2 + lam
    B = b2 + lam
    C = c2 + lam
    rd_x, rd_y, rd_z = carlson_rd_cyclic(A, B, C)
    quad = x * x * rd_x + y * y * rd_y + z * z * rd_z
    return gm * (1.5 * carlson_rf(A, B, C) - 0.5 * quad)


@njit(cache=True)
def ellipsoid_surface_function(a: float, b: float, c: float, x: float, y: float, z: float) -> float:
    """Signed altitude-like function (m): c * (sqrt(sum x_i^2/a_i^2) - 1); > 0 outside, 0 on the surface."""
    s = math.sqrt(x * x / (a * a) + y * y / (b * b) + z * z / (c * c))
    return c * (s - 1.0)


@njit(cache=True)
def ellipsoid_surface_gradient_norm(a: float, b: float, c: float, x: float, y: float, z: float) -> float:
    """|grad| of :func:`ellipsoid_surface_function`, to turn its value into a distance (1 at the centre, whose
    distance to the surface is c = -surface function)."""
    s = math.sqrt(x * x / (a * a) + y * y / (b * b) + z * z / (c * c))
    if s == 0.0:
        return 1.0
    gx = x / (a * a)
    gy = y / (b * b)
    gz = z / (c * c)
    return c * math.sqrt(gx * gx + gy * gy + gz * gz) / s


@njit(cache=True)
def ellipsoid_normal(a: float, b: float, c: float, x: float, y: float, z: float):
    """Outward unit normal of the ellipsoid level surface through (x, y, z); at the centre, that of the nearest
    surface point (0, 0, c): +z."""
    nx = x / (a * a)
    ny = y / (b * b)
    nz = z / (c * c)
    n = math.sqrt(nx * nx + ny * ny + nz * nz)
    if n == 0.0:
        return 0.0, 0.0, 1.0
    return nx / n, ny / n, nz / n
