"""Carlson's symmetric elliptic integrals R_F and R_D, compiled.

Duplication algorithm of Carlson (1995), "Numerical computation of real or complex elliptic
integrals", Numer. Algorithms 10, 13-26, with the fifth-order series that makes the
truncation error below double-precision rounding. ``scipy.special.elliprf/elliprd`` are the
test oracles; the engine needs versions it can call from compiled code.
"""

from __future__ import annotations

import math

from numba import njit

# Truncation thresholds: the series error is ~ tol^6, below 1e-16 for these values.
_RF_TOL = 0.0025
_RD_TOL = 0.0015


@njit(cache=True, fastmath=False)
def carlson_rf(x: float, y: float, z: float) -> float:
    """R_F(x, y, z) = 1/2 int_0^inf dt / sqrt((t+x)(t+y)(t+z)), for x, y, z >= 0, at most one zero."""
    for _ in range(60):
        sx = math.sqrt(x)
        sy = math.sqrt(y)
        sz = math.sqrt(z)
        lam = sx * (sy + sz) + sy * sz
        x = 0.25 * (x + lam)
        y = 0.25 * (y + lam)
        z = 0.25 * (z + lam)
        ave = (x + y + z) / 3.0
        dx = (ave - x) / ave
        dy = (ave - y) / ave
        dz = (ave - z) / ave
        if max(abs(dx), abs(dy), abs(dz)) < _RF_TOL:
            break
    e2 = dx * dy - dz * dz
    e3 = dx * dy * dz
    return (1.0 + (e2 / 24.0 - 0.1 - 3.0 * e3 / 44.0) * e2 + e3 / 14.0) / math.sqrt(ave)


@njit(cache=True, fastmath=False)
def carlson_rd(x: float, y: float, z: float) -> float:
    """R_D(x, y, z) = 3/2 int_0^inf dt / ((t+z) sqrt((t+x)(t+y)(t+z))), for x, y >= 0, z > 0."""
    acc = 0.0
    fac = 1.0
    for _ in range(60):
        sx = math.sqrt(x)
        sy = math.sqrt(y)
        sz = math.sqrt(z)
        lam = sx * (sy + sz) + sy * sz
        acc += fac / (sz * (z + lam))
        fac *= 0.25
        x = 0.25 * (x + lam)
        y = 0.25 * (y + lam)
        z = 0.25 * (z + lam)
        ave = 0.2 * (x + y + 3.0 * z)
        if max(abs(ave - x), abs(ave - y), abs(ave - z)) < _RD_TOL * ave:
            break
    return _rd_series(x, y, z, acc, fac)


@njit(cache=True, fastmath=False)
def carlson_rd_cyclic(x: float, y: float, z: float):
    """(R_D(y, z, x), R_D(x, z, y), R_D(x, y, z)) in one duplication loop.

    The duplication step is symmetric in its three arguments, so the three integrals that the
    ellipsoid's gravity needs share their sequence of (x, y, z) and differ only in the sums and
    the final series: one third of the square roots of three separate calls.
    """
    acc_x = 0.0
    acc_y = 0.0
    acc_z = 0.0
    fac = 1.0
    for _ in range(60):
        sx = math.sqrt(x)
        sy = math.sqrt(y)
        sz = math.sqrt(z)
        lam = sx * (sy + sz) + sy * sz
        acc_x += fac / (sx * (x + lam))
        acc_y += fac / (sy * (y + lam))
        acc_z += fac / (sz * (z + lam))
        fac *= 0.25
        x = 0.25 * (x + lam)
        y = 0.25 * (y + lam)
        z = 0.25 * (z + lam)
        mu = (x + y + z) / 3.0
        if max(abs(mu - x), abs(mu - y), abs(mu - z)) < 0.5 * _RD_TOL * mu:
            break
    return (_rd_series(y, z, x, acc_x, fac), _rd_series(x, z, y, acc_y, fac), _rd_series(x, y, z, acc_z, fac))


@njit(cache=True, inline="always")
def _rd_series(x: float, y: float, z: float, acc: float, fac: float) -> float:
    ave = 0.2 * (x + y + 3.0 * z)
    dx = (ave - x) / ave
    dy = (ave - y) / ave
    dz = (ave - z) / ave
    ea = dx * dy
    eb = dz * dz
    ec = ea - eb
    ed = ea - 6.0 * eb
    ee = ed + ec + ec
    series = 1.0 + ed * (-3.0 / 14.0 + 9.0 / 88.0 * ed - 9.0 / 52.0 * dz * ee) + dz * (
        ee / 6.0 + dz * (-9.0 / 22.0 * ec + dz * 3.0 / 26.0 * ea)
    )
    return 3.0 * acc + fac * series / (ave * math.sqrt(ave))
