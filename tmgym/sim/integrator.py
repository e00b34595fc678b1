"""Dormand-Prince 5(4) steps in the rotating frame, compiled.

State y = (x, y, z, vx, vy, vz) in the body-fixed frame spinning at omega about +z. The
equations of motion are the paper's eqs. (15)-(17):

    x'' =  2 omega y' + omega^2 x + U_x,   y'' = -2 omega x' + omega^2 y + U_y,   z'' = U_z.

The embedded pair gives the error estimate; the cubic Hermite interpolant through the step's
end states and derivatives is the dense output used to locate surface crossings. Work arrays are
passed in so the hot loop never allocates.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..bodies.kernel import gravity_on

# Dormand & Prince (1980) RK5(4)7M tableau.
C2, C3, C4, C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63, A64, A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
B1, B3, B4, B5, B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
E1, E3, E4, E5, E6, E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0,
                          22.0 / 525.0, -1.0 / 40.0)


# The tableau as arrays, so a step is one loop over its stages (one inlined gravity call in the code).
# Row s: the weights of f0 and of k[0..4] in the state at which stage s + 2 is evaluated; the last row is the
# step's end y1 (first same as last: its derivative is the next step's f0).
_A = np.array([
    [A21, 0.0, 0.0, 0.0, 0.0, 0.0],
    [A31, A32, 0.0, 0.0, 0.0, 0.0],
    [A41, A42, A43, 0.0, 0.0, 0.0],
    [A51, A52, A53, A54, 0.0, 0.0],
    [A61, A62, A63, A64, A65, 0.0],
    [B1, 0.0, B3, B4, B5, B6],
])


@njit(cache=True, nogil=True, inline="always")
def _derivative(model, piece: int, y: np.ndarray, out: np.ndarray) -> None:
    """The body of :func:`derivative_on`, inlined into the step."""
    w = model.omega
    gx, gy, gz = gravity_on(model, piece, y[0], y[1], y[2])
    out[0] = y[3]
    out[1] = y[4]
    out[2] = y[5]
    out[3] = 2.0 * w * y[4] + w * w * y[0] + gx
    out[4] = -2.0 * w * y[3] + w * w * y[1] + gy
    out[5] = gz


@njit(cache=True, nogil=True)
def derivative_on(model, piece: int, y: np.ndarray, out: np.ndarray) -> None:
    """out = dy/dt in the rotating frame (gravity + centrifugal + Coriolis), with gravity from one piece of the
    body's field (see :func:`tmgym.bodies.kernel.field_piece`)."""
    _derivative(model, piece, y, out)


@njit(cache=True, nogil=True, _nrt=False)
def dopri5_step(model, piece: int, y0: np.ndarray, f0: np.ndarray, h: float, k: np.ndarray, tmp: np.ndarray,
                y1: np.ndarray, f1: np.ndarray, rtol: float, atol: float) -> float:
    """One step of size h from (y0, f0): writes y1 and f1 = f(y1), returns the scaled error norm.

    Every stage takes gravity from ``piece``, the piece of the field chosen for the step (y0 lies on it or within
    its margin: :func:`tmgym.bodies.kernel.step_piece`), which f0 must come from too (:func:`derivative_on`).
    k is a (5, 6) work array for stages 2-6; tmp is a (6,) work array.
    The stages are one loop around one inlined field evaluation: a compiled *call* that takes the body's
    model costs a reference-count call per array of it (~0.4 us for a polyhedron, more than its field).
    One call site, not six: several inlined copies in branches trip numba's IR inliner (issue #7802).
    """
    for stage in range(6):
        row = _A[stage]
        state = y1 if stage == 5 else tmp
        for i in range(6):
            acc = row[0] * f0[i]
            for j in range(1, stage + 1):
                acc += row[j] * k[j - 1, i]
            state[i] = y0[i] + h * acc
        _derivative(model, piece, state, f1 if stage == 5 else k[stage])
    acc = 0.0
    for i in range(6):
        err = h * (E1 * f0[i] + E3 * k[1, i] + E4 * k[2, i] + E5 * k[3, i] + E6 * k[4, i] + E7 * f1[i])
        sc = atol + rtol * max(abs(y0[i]), abs(y1[i]))
        acc += (err / sc) ** 2
    return math.sqrt(acc / 6.0)


@njit(cache=True, nogil=True)
def hermite_position(y0: np.ndarray, f0: np.ndarray, y1: np.ndarray, f1: np.ndarray, h: float, s: float):
    """Position at fraction s in [0, 1] of a step, from the cubic Hermite interpolant (dense output)."""
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = s3 - 2.0 * s2 + s
    h01 = -2.0 * s3 + 3.0 * s2
    h11 = s3 - s2
    return (
        h00 * y0[0] + h10 * h * f0[0] + h01 * y1[0] + h11 * h * f1[0],
        h00 * y0[1] + h10 * h * f0[1] + h01 * y1[1] + h11 * h * f1[1],
        h00 * y0[2] + h10 * h * f0[2] + h01 * y1[2] + h11 * h * f1[2],
    )
