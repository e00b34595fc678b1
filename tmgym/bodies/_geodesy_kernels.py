"""Compiled halves of :func:`tmgym.bodies.geodesy.surface_distance` (plain arrays in and out).

Each pair is handled on its own in a fixed order, so a pair's length never depends on the other
pairs of the batch.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def plan_paths(a, b, step, max_segments, tiny_angle):
    """Segment counts k (0: use the chord), ray directions of all interior samples, their offsets."""
    n = a.shape[0]
    k = np.zeros(n, dtype=np.int64)
    theta = np.zeros(n)
    ua = np.empty((n, 3))
    w = np.empty((n, 3))
    for i in range(n):
        ra = math.sqrt(a[i, 0] ** 2 + a[i, 1] ** 2 + a[i, 2] ** 2)
        rb = math.sqrt(b[i, 0] ** 2 + b[i, 1] ** 2 + b[i, 2] ** 2)
        c = 0.0
        for j in range(3):
            ua[i, j] = a[i, j] / ra
        for j in range(3):
            c += ua[i, j] * b[i, j] / rb
        for j in range(3):
            w[i, j] = b[i, j] / rb - c * ua[i, j]
        wn = math.sqrt(w[i, 0] ** 2 + w[i, 1] ** 2 + w[i, 2] ** 2)
        t = math.atan2(wn, c)
        if t <= tiny_angle:
            continue
        if wn < 1e-9:  # B along -A: the plane through A and the z axis (y axis for A on the z axis)
            ax = np.array([0.0, 0.0, 1.0]) if abs(ua[i, 2]) < 0.9 else np.array([0.0, 1.0, 0.0])
            d = ax[0] * ua[i, 0] + ax[1] * ua[i, 1] + ax[2] * ua[i, 2]
            for j in range(3):
                w[i, j] = ax[j] - d * ua[i, j]
            wn = math.sqrt(w[i, 0] ** 2 + w[i, 1] ** 2 + w[i, 2] ** 2)
        for j in range(3):
            w[i, j] /= wn
        theta[i] = t
        k[i] = min(max_segments, max(1, int(math.ceil(t / step))))
    offsets = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        offsets[i + 1] = offsets[i] + max(k[i] - 1, 0)
    dirs = np.empty((offsets[n], 3))
    for i in range(n):
        for m in range(1, k[i]):
            phi = theta[i] * m / k[i]
            cp, sp = math.cos(phi), math.sin(phi)
            row = offsets[i] + m - 1
            for j in range(3):
                dirs[row, j] = cp * ua[i, j] + sp * w[i, j]
    return k, dirs, offsets


@njit(cache=True)
def polyline_lengths(a, b, pts, k, offsets):
    """Length of each polyline A, pts[offsets_i : offsets_i+1], B, summed in order; the chord where k = 0."""
    n = a.shape[0]
    out = np.empty(n)
    for i in range(n):
        px, py, pz = a[i, 0], a[i, 1], a[i, 2]
        total = 0.0
        for m in range(max(k[i] - 1, 0) + 1):
            if m < k[i] - 1:
                row = offsets[i] + m
                qx, qy, qz = pts[row, 0], pts[row, 1], pts[row, 2]
            else:
                qx, qy, qz = b[i, 0], b[i, 1], b[i, 2]
            total += math.sqrt((qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2)
            px, py, pz = qx, qy, qz
        out[i] = total
    return out
