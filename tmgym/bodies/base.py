"""The interface every body offers: gravity, the rotating frame, surface geometry.

A body is a constant-density solid in uniform rotation about its body-frame +z axis (the
axis of maximum inertia). Everything is evaluated in the body-fixed frame, SI units.
Subclasses provide the compiled view (:meth:`Body.kernel_model`) and the surface geometry
that depends on the shape; the rest is shared here.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from functools import cached_property

import numpy as np

from ..constants import G
from . import kernel as _k


def as_points(points, name: str = "points") -> tuple[np.ndarray, bool]:
    """Return ``points`` as a C-contiguous (N, 3) float64 array and whether one point was given.

    Raises ValueError naming ``name`` for a wrong shape or non-finite values.
    """
    arr = np.asarray(points, dtype=np.float64)
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (3,) or (N, 3), got {np.shape(points)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or infinity)")
    return np.ascontiguousarray(arr), single


def _ret(arr: np.ndarray, single: bool) -> np.ndarray:
    return arr[0] if single else arr


def check_positive(value: float, name: str) -> float:
    """Return ``value`` as float if finite and > 0, else raise ValueError naming it."""
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def rotation_rate(rotation_period: float | None) -> float:
    """Spin rate (rad/s) from a period in seconds; ``None`` or ``inf`` means no rotation."""
    if rotation_period is None or rotation_period == math.inf:
        return 0.0
    return 2.0 * math.pi / check_positive(rotation_period, "rotation_period")


def local_frame(normal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """East, north and up unit vectors of the tangent plane whose outward normal is ``normal``.

    Up is the normal; east is z x up (towards increasing longitude); north completes the
    right-handed triad. At the poles, where z x up vanishes, east is taken as +y.
    Works on (3,) or (N, 3) normals.
    """
    up = np.atleast_2d(np.asarray(normal, dtype=float))
    up = up / np.linalg.norm(up, axis=1, keepdims=True)
    east = np.cross(np.array([0.0, 0.0, 1.0]), up)
    norm = np.linalg.norm(east, axis=1, keepdims=True)
    polar = norm[:, 0] < 1e-12
    east[polar] = np.array([0.0, 1.0, 0.0])
    norm[polar] = 1.0
    east = east / norm
    north = np.cross(up, east)
    if np.ndim(normal) == 1:
        return east[0], north[0], up[0]
    return east, north, up


def lat_lon_of(points) -> tuple[np.ndarray, np.ndarray]:
    """Planetocentric latitude and longitude (degrees) of body-frame points.

    Longitude is measured from +x towards +y in (-180, 180]; latitude from the x-y plane towards +z.
    """
    p, single = as_points(points)
    lon = np.degrees(np.arctan2(p[:, 1], p[:, 0]))
    lat = np.degrees(np.arctan2(p[:, 2], np.hypot(p[:, 0], p[:, 1])))
    if single:
        return lat[0], lon[0]
    return lat, lon


def direction_of(lat_deg, lon_deg) -> np.ndarray:
    """Unit vector(s) (N, 3) of planetocentric latitude/longitude in degrees."""
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    if not (np.all(np.isfinite(lat)) and np.all(np.isfinite(lon))):
        raise ValueError("lat_deg and lon_deg must be finite")
    if np.any(np.abs(np.degrees(lat)) > 90.0):
        raise ValueError(f"lat_deg must lie in [-90, 90], got {lat_deg!r}")
    cl = np.cos(lat)
    return np.stack([cl * np.cos(lon), cl * np.sin(lon), np.sin(lat)], axis=-1)


class Body(ABC):
    """A uniformly rotating constant-density body; all quantities in the body-fixed frame, SI."""

    density: float  # kg/m^3
    omega: float  # rad/s about +z

    # --- what a shape must provide -------------------------------------------------------
    @property
    @abstractmethod
    def volume(self) -> float:
        """Volume (m^3)."""

    @property
    @abstractmethod
    def bounding_radius(self) -> float:
        """Radius (m) of the smallest centred sphere that contains the body."""

    @abstractmethod
    def _make_kernel_model(self) -> _k.AnyModel:
        """Build the compiled view of this body."""

    @abstractmethod
    def surface_point(self, lat_deg, lon_deg) -> tuple[np.ndarray, np.ndarray]:
        """Surface point and outward unit normal at planetocentric latitude/longitude (degrees).

        On a non-convex body the point is the outermost crossing of the ray from the centre of mass.
        """

    # --- shared ---------------------------------------------------------------------------
    @property
    def mass(self) -> float:
        """Mass (kg)."""
        return self.density * self.volume

    @property
    def gm(self) -> float:
        """Gravitational parameter G*M (m^3/s^2)."""
        return G * self.mass

    @property
    def mean_radius(self) -> float:
        """Volume-equivalent radius (3V / 4 pi)^(1/3) in m."""
        return (3.0 * self.volume / (4.0 * math.pi)) ** (1.0 / 3.0)

    @property
    def rotation_period(self) -> float:
        """Rotation period (s); ``inf`` for a body at rest."""
        return math.inf if self.omega == 0.0 else 2.0 * math.pi / self.omega

    @cached_property
    def _kernel_model(self) -> _k.AnyModel:
        return self._make_kernel_model()

    def kernel_model(self) -> _k.AnyModel:
        """The plain-data view of the body used by compiled code (built once, cached)."""
        return self._kernel_model

    def acceleration(self, points) -> np.ndarray:
        """Gravitational acceleration grad U (m/s^2) at (3,) or (N, 3) points."""
        p, single = as_points(points)
        return _ret(_k.gravity_many(self.kernel_model(), p), single)

    def potential(self, points) -> np.ndarray:
        """Gravitational potential U (m^2/s^2; positive, GM/r far away) at points."""
        p, single = as_points(points)
        return _ret(_k.potential_many(self.kernel_model(), p), single)

    def centrifugal_acceleration(self, points) -> np.ndarray:
        """omega^2 (x, y, 0) (m/s^2) at points of the rotating frame."""
        p, single = as_points(points)
        out = self.omega**2 * p
        out[:, 2] = 0.0
        return _ret(out, single)

    def effective_gravity(self, points) -> np.ndarray:
        """Gravity plus centrifugal acceleration (m/s^2): what a marker at rest in the body frame feels."""
        p, single = as_points(points)
        return _ret(self.acceleration(p) + self.centrifugal_acceleration(p), single)

    def jacobi_integral(self, positions, velocities) -> np.ndarray:
        """Jacobi integral 1/2 v^2 - 1/2 omega^2 (x^2 + y^2) - U per unit mass (m^2/s^2)."""
        p, single = as_points(positions, "positions")
        v, _ = as_points(velocities, "velocities")
        j = 0.5 * np.sum(v * v, axis=1) - 0.5 * self.omega**2 * (p[:, 0] ** 2 + p[:, 1] ** 2)
        return _ret(j - self.potential(p), single)

    def surface_function(self, points) -> np.ndarray:
        """Continuous signed function (m) that is > 0 outside, < 0 inside and 0 on the surface."""
        p, single = as_points(points)
        return _ret(_k.surface_function_many(self.kernel_model(), p), single)

    def is_inside(self, points) -> np.ndarray:
        """True for points strictly inside the body."""
        return self.surface_function(points) < 0.0

    def normal(self, points) -> np.ndarray:
        """Outward unit normal of the surface at (or nearest to) points."""
        p, single = as_points(points)
        return _ret(_k.surface_normal_many(self.kernel_model(), p), single)

    def lat_lon(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Planetocentric latitude and longitude (degrees) of points."""
        return lat_lon_of(points)

    def surface_velocity(self, points) -> np.ndarray:
        """Inertial velocity omega x r (m/s) of body-fixed points, e.g. the surface speed due to spin."""
        p, single = as_points(points)
        out = np.zeros_like(p)
        out[:, 0] = -self.omega * p[:, 1]
        out[:, 1] = self.omega * p[:, 0]
        return _ret(out, single)
