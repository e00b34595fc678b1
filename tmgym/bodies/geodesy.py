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

import numpy as np

from . import _geodesy_kernels as _gk
from .base import Body, as_points, check_range, lat_lon_of
from .ellipsoid import Ellipsoid

_TINY_ANGLE = 1e-12
#: Bounds of the polyline's resolution: segments subtend at least this angle (rad; 0.3 mm on a 265 m body)...
MIN_SEGMENT_ANGLE = 1e-6
#: ... and a path has at most this many (1.6 MB of points per path).
MAX_SEGMENTS = 65_536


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
    max_segment_angle : largest angle (rad, in [1e-6, 0.5]) a polyline segment may subtend at the centre.
    max_segments : cap on segments per path (in [1, 65536]); reached only for near-antipodal points at a
        fine ``max_segment_angle``.

    Returns a float or an (N,) array.
    """
    if not isinstance(body, Body):
        raise ValueError(f"body must be a tmgym Body, got {type(body).__name__}")
    a, single = as_points(points_a, "points_a")
    b, single_b = as_points(points_b, "points_b")
    if a.shape != b.shape:
        raise ValueError(f"points_a and points_b must have the same shape, got {a.shape} and {b.shape}")
    step = check_range(max_segment_angle, "max_segment_angle", MIN_SEGMENT_ANGLE, 0.5, "rad")
    if (isinstance(max_segments, bool) or not isinstance(max_segments, (int, np.integer))
            or not 1 <= max_segments <= MAX_SEGMENTS):
        raise ValueError(f"max_segments must be an integer in [1, {MAX_SEGMENTS}], got {max_segments!r}")

    if np.any(np.einsum("ij,ij->i", a, a) == 0.0) or np.any(np.einsum("ij,ij->i", b, b) == 0.0):
        raise ValueError("points_a and points_b must not be the centre of mass")
    k, dirs, offsets = _gk.plan_paths(a, b, step, int(max_segments), _TINY_ANGLE)
    pts = _surface_points(body, dirs) if dirs.shape[0] else dirs
    out = _gk.polyline_lengths(a, b, np.ascontiguousarray(pts, dtype=np.float64), k, offsets)
    return float(out[0]) if (single and single_b) else out
