"""Distances along the surface of any body: how far a marker settled from where it was aimed.

Method (works for every :class:`~tmgym.bodies.Body`): the path between surface points A and B
is the plane section through the centre of mass, A and B. Directions d(phi) = cos(phi) a + sin(phi) w
(a = A/|A|, w the unit part of B/|B| orthogonal to a) are sampled at equal angles from 0 to the
angle theta between A and B, each is projected onto the surface with ``body.surface_point``
(the outermost crossing of the ray, so non-convex bodies work too), and the length of the
polyline A, p_1, ..., p_{K-1}, B is returned.

Accuracy: an inscribed polyline of a smooth curve is short by about (kappa ds)^2 / 24 of its
length, with kappa the curvature and ds the segment length; segments subtend at most
``max_segment_angle`` (default 0.01 rad), which bounds the error at 4e-6 relative on a sphere
and below 1e-4 on the paper's 2:1:1 ellipsoid (curvature radius 105 m at the long ends). The
error falls as the square of the segment angle; ``tests/envs/test_geodesy.py`` checks both
against arc lengths integrated with ``scipy.integrate.quad``. On a polyhedron the section is
piecewise straight and the polyline converges to it the same way.

This plane-section length is not the shortest surface path (the geodesic) on a non-spherical
body, but at the tens-of-metres separations of a marker's miss the two agree closely, and the
section is unambiguous and cheap. Antipodal points (theta = pi) have no unique plane: the one
containing A and the body's z axis (or y axis, for A on the z axis) is used.
"""

from __future__ import annotations

import math

import numpy as np

from .base import Body, as_points, lat_lon_of
from .ellipsoid import Ellipsoid

_TINY_ANGLE = 1e-12


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", v, v))


def _surface_points(body: Body, dirs: np.ndarray) -> np.ndarray:
    """Outermost surface crossings of the rays along unit ``dirs`` (M, 3)."""
    if type(body) is Ellipsoid:  # the same ray-ellipsoid formula as surface_point, without the lat/lon round trip
        axes = np.asarray(body.semi_axes)
        return dirs / np.sqrt(np.einsum("ij,ij->i", dirs / axes, dirs / axes))[:, None]
    lat, lon = lat_lon_of(dirs)
    pts, _ = body.surface_point(lat, lon)
    return np.asarray(pts).reshape(-1, 3)


def surface_distance(body: Body, points_a, points_b, max_segment_angle: float = 0.01,
                     max_segments: int = 1024) -> np.ndarray:
    """Length (m) of the surface path between surface points A and B (see the module docstring).

    Parameters
    ----------
    body : any Body.
    points_a, points_b : (3,) or (N, 3) body-frame points (m) on the surface.
    max_segment_angle : largest angle (rad, in (0, 0.5]) a polyline segment may subtend at the centre.
    max_segments : cap on segments per path (>= 1); reached only for near-antipodal points at a
        fine ``max_segment_angle``.

    Returns a float or an (N,) array.
    """
    if not isinstance(body, Body):
        raise ValueError(f"body must be a tmgym Body, got {type(body).__name__}")
    a, single = as_points(points_a, "points_a")
    b, single_b = as_points(points_b, "points_b")
    if a.shape != b.shape:
        raise ValueError(f"points_a and points_b must have the same shape, got {a.shape} and {b.shape}")
    step = float(max_segment_angle)
    if not (math.isfinite(step) and 0.0 < step <= 0.5):
        raise ValueError(f"max_segment_angle must lie in (0, 0.5] rad, got {max_segment_angle!r}")
    if isinstance(max_segments, bool) or not isinstance(max_segments, (int, np.integer)) or max_segments < 1:
        raise ValueError(f"max_segments must be an integer >= 1, got {max_segments!r}")

    ra = _norm(a)
    rb = _norm(b)
    if np.any(ra == 0.0) or np.any(rb == 0.0):
        raise ValueError("points_a and points_b must not be the centre of mass")
    ua = a / ra[:, None]
    ub = b / rb[:, None]
    cos_t = np.einsum("ij,ij->i", ua, ub)
    # w: unit vector in the section plane, orthogonal to a, on B's side; |w| before scaling is sin(theta).
    w = ub - cos_t[:, None] * ua
    wn = _norm(w)
    theta = np.arctan2(wn, cos_t)
    degenerate = wn < 1e-9
    if np.any(degenerate):  # B along +-A: fall back on the plane through A and the z (or y) axis
        axis = np.where(np.abs(ua[degenerate, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[0.0, 1.0, 0.0]])
        w_fb = axis - np.einsum("ij,ij->i", axis, ua[degenerate])[:, None] * ua[degenerate]
        w[degenerate] = w_fb
        wn[degenerate] = _norm(w_fb)
    w = w / wn[:, None]

    out = _norm(b - a)  # exact for coincident directions (theta ~ 0)
    far = np.flatnonzero(theta > _TINY_ANGLE)
    if far.size:
        # each pair gets its own segment count k, so its length never depends on the rest of the batch
        k = np.clip(np.ceil(theta[far] / step), 1, max_segments).astype(np.int64)
        n_inner = k - 1
        start = np.concatenate([[0], np.cumsum(k + 1)[:-1]])  # pair i's polyline: path[start_i : start_i + k_i + 1]
        path = np.empty((int(np.sum(k + 1)), 3))
        path[start] = a[far]
        path[start + k] = b[far]
        if n_inner.sum():
            rows = np.repeat(np.arange(far.size), n_inner)
            j = np.arange(rows.size) - np.repeat(np.cumsum(n_inner) - n_inner, n_inner) + 1  # 1 .. k_i - 1
            phi = theta[far][rows] * j / k[rows]
            dirs = np.cos(phi)[:, None] * ua[far][rows] + np.sin(phi)[:, None] * w[far][rows]
            path[start[rows] + j] = _surface_points(body, dirs)
        seg = np.diff(path, axis=0)
        lengths = np.append(np.sqrt(np.einsum("ij,ij->i", seg, seg)), 0.0)
        lengths[start[1:] - 1] = 0.0  # the joins between consecutive polylines
        out[far] = np.add.reduceat(lengths, start)  # every slice: k_i segments and one zero
    return out[0] if (single and single_b) else out
