"""Evenly spread landing sites on any body, with the local geometry and gravity at each.

Sites are laid on a Fibonacci (golden-angle) lattice of *directions* from the centre of mass;
each site is the outermost surface crossing of the ray along its direction, so the same code
serves an :class:`~tmgym.bodies.Ellipsoid` and a :class:`~tmgym.bodies.Polyhedron`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import Body, as_angles, lat_lon_of, local_frame

_GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))
#: Most lattice directions one call makes (72 MiB of float64): sites ~1 m apart on a 265 m body.
MAX_SITES = 3_000_000


def fibonacci_directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors of a golden-angle lattice: equal-area bands in z, longitudes turned by the golden angle."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_SITES:
        raise ValueError(f"n must be an integer in [1, {MAX_SITES:,}], got {n!r}")
    k = np.arange(n, dtype=float)
    z = 1.0 - (2.0 * k + 1.0) / n  # cell centres of n equal-area bands
    rho = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = _GOLDEN_ANGLE * k
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


def fibonacci_sites(body: Body, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Planetocentric (lat_deg, lon_deg), each (n,), of the surface points along the Fibonacci directions."""
    if not isinstance(body, Body):
        raise ValueError(f"body must be a tmgym Body, got {type(body).__name__}")
    lat, lon = lat_lon_of(fibonacci_directions(n))
    return np.atleast_1d(lat), np.atleast_1d(lon)


@dataclass(frozen=True)
class SiteProperties:
    """Geometry and gravity at N surface sites (arrays with N leading; SI units, body frame).

    normal_gravity is -normal . g_eff, the g of the paper's eq. (11); slope_deg is the angle
    between the outward normal and the local "down-hill up", -g_eff.
    """

    lat_deg: np.ndarray  # (N,)
    lon_deg: np.ndarray  # (N,)
    point: np.ndarray  # (N, 3) m
    normal: np.ndarray  # (N, 3) outward unit normal
    east: np.ndarray  # (N, 3)
    north: np.ndarray  # (N, 3)
    effective_gravity: np.ndarray  # (N, 3) m/s^2, gravity + centrifugal
    gravity_magnitude: np.ndarray  # (N,) m/s^2
    normal_gravity: np.ndarray  # (N,) m/s^2
    slope_deg: np.ndarray  # (N,) degrees in [0, 180]

    def __len__(self) -> int:
        return int(self.lat_deg.shape[0])


def site_properties(body: Body, lat_deg, lon_deg) -> SiteProperties:
    """Surface point, normal, local frame, effective gravity and slope at the given sites.

    Scalars in give arrays of length 1 out. Raises ValueError for non-finite or out-of-range
    latitudes (|lat| > 90) and for lat/lon arrays of different shapes.
    """
    if not isinstance(body, Body):
        raise ValueError(f"body must be a tmgym Body, got {type(body).__name__}")
    lat = np.atleast_1d(as_angles(lat_deg, "lat_deg")).ravel()
    lon = np.atleast_1d(as_angles(lon_deg, "lon_deg")).ravel()
    if lat.shape != lon.shape:
        raise ValueError(f"lat_deg and lon_deg must have the same shape, got {np.shape(lat_deg)} and {np.shape(lon_deg)}")
    point, normal = body.surface_point(lat, lon)
    point = np.atleast_2d(point)
    normal = np.atleast_2d(normal)
    east, north, _ = local_frame(normal)
    g_eff = np.atleast_2d(body.effective_gravity(point))
    g_mag = np.linalg.norm(g_eff, axis=1)
    normal_g = -np.einsum("ij,ij->i", normal, g_eff)
    cos_slope = np.clip(normal_g / g_mag, -1.0, 1.0)
    return SiteProperties(lat_deg=lat, lon_deg=lon, point=point, normal=normal, east=np.atleast_2d(east),
                          north=np.atleast_2d(north), effective_gravity=g_eff, gravity_magnitude=g_mag,
                          normal_gravity=normal_g, slope_deg=np.degrees(np.arccos(cos_slope)))
