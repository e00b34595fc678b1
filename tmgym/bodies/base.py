"""The interface every body offers: gravity, the rotating frame, surface geometry.

A body is a constant-density solid in uniform rotation about its body-frame z axis (the axis of
maximum inertia): about +z, counter-clockwise seen from +z, or, for a *retrograde* body, about -z.
Everything is evaluated in the body-fixed frame, SI units. Subclasses provide the compiled view
(:meth:`Body.kernel_model`) and the surface geometry that depends on the shape; the rest is shared here.

Every public entry point checks its arguments here, in Python, before compiled code runs: a bad
value is a ValueError that names the parameter and the allowed range.
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from functools import cached_property

import numpy as np

from ..constants import G
from . import kernel as _k

#: Shortest rotation period accepted (s). The fastest-spinning asteroids known turn in a few seconds
#: (2024 BX1: 2.6 s); a much shorter period is a unit mistake, and at ~1e-150 s omega^2 overflows.
MIN_ROTATION_PERIOD_S = 1.0
#: Bulk densities (kg/m^3) accepted: below the most porous comet nuclei (~300) to above iron (7,870)
#: and osmium (22,590). Outside this the number is a unit mistake (g/cm^3 given as kg/m^3, ...).
DENSITY_RANGE_KG_M3 = (100.0, 25_000.0)
#: Sizes (m) accepted for a semi-axis or a volume-equivalent radius: a boulder to the largest asteroids.
SIZE_RANGE_M = (1.0, 1.0e6)
#: Farthest point (m) from the centre of mass at which a body's field or geometry is evaluated
#: (about 7 au). Squares of much larger coordinates overflow: a point at 1e154 m gave NaN gravity.
MAX_POINT_DISTANCE_M = 1.0e12


def as_real(value, name: str) -> float:
    """``value`` as a float if it is a real number (not a bool, string, None or complex), else ValueError naming it."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    return float(value)


def as_flag(value, name: str) -> bool:
    """``value`` if it is a bool (Python's or numpy's), else ValueError naming it: 1, "yes" or None are refused."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r} ({type(value).__name__})")
    return bool(value)


def check_positive(value, name: str) -> float:
    """Return ``value`` as float if it is a finite real number > 0, else raise ValueError naming it."""
    v = as_real(value, name)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def check_range(value, name: str, lo: float, hi: float, unit: str) -> float:
    """Return ``value`` as float if it is a real number in [lo, hi], else ValueError naming it and the range."""
    v = as_real(value, name)
    if not (lo <= v <= hi):  # also refuses NaN
        raise ValueError(f"{name} must lie in [{lo:g}, {hi:g}] {unit}, got {value!r}")
    return v


def check_density(density) -> float:
    """The bulk density (kg/m^3), checked against :data:`DENSITY_RANGE_KG_M3`."""
    return check_range(density, "density", *DENSITY_RANGE_KG_M3, "kg/m^3")


def rotation_rate(rotation_period: float | None, retrograde: bool = False) -> float:
    """Signed spin rate omega (rad/s) about +z from a period in seconds; ``None`` or ``inf`` means no rotation.

    The period is a positive duration, at least :data:`MIN_ROTATION_PERIOD_S`; ``retrograde=True`` spins the
    body about -z (clockwise seen from +z), which makes omega negative.
    """
    retro = as_flag(retrograde, "retrograde")
    if rotation_period is None:
        return 0.0
    p = as_real(rotation_period, "rotation_period")
    if p == math.inf:
        return 0.0
    if not (MIN_ROTATION_PERIOD_S <= p < math.inf):
        raise ValueError(f"rotation_period must be a duration in [{MIN_ROTATION_PERIOD_S:g} s, inf] (None or inf: "
                         f"at rest; for spin about -z pass retrograde=True), got {rotation_period!r}")
    w = 2.0 * math.pi / p
    return -w if retro else w


def _real_array(raw: np.ndarray, name: str, given) -> np.ndarray:
    """``raw`` as float64 if every entry is a real number; ValueError naming ``name`` for bools, complex numbers,
    text or None (numpy would turn None into NaN and True into 1 without a word)."""
    if raw.dtype.kind == "O":
        if not all(isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)) for x in raw.ravel()):
            raise ValueError(f"{name} must hold real numbers, got {given!r}")
        return raw.astype(np.float64)
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold real numbers, got an array of {raw.dtype} (bool, complex and text are "
                         "refused)")
    return raw.astype(np.float64, copy=False)


def as_points(points, name: str = "points", max_distance: float | None = None) -> tuple[np.ndarray, bool]:
    """Return ``points`` as a C-contiguous (N, 3) float64 array and whether one point was given.

    Raises ValueError naming ``name`` for a wrong shape, a non-numeric, boolean or complex array, non-finite
    values, or (when ``max_distance`` is given) a point farther than that from the origin.
    """
    try:
        raw = np.asarray(points)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise ValueError(f"{name} must be an array of shape (3,) or (N, 3), got {points!r} ({exc})") from None
    arr = _real_array(raw, name, points)
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (3,) or (N, 3), got {np.shape(points)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or infinity)")
    if max_distance is not None and len(arr):
        r = np.sqrt(np.max(np.einsum("ij,ij->i", arr, arr)))
        if r > max_distance:
            raise ValueError(f"{name} must lie within {max_distance:g} m of the centre of mass, got a point "
                             f"{r:.6g} m away")
    return np.ascontiguousarray(arr), single


def _ret(arr: np.ndarray, single: bool) -> np.ndarray:
    return arr[0] if single else arr


def local_frame(normal) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """East, north and up unit vectors of the tangent plane whose outward normal is ``normal``.

    Up is the normal; east is z x up (towards increasing longitude, whatever the sense of the spin); north
    completes the right-handed triad. At the poles, where z x up vanishes, east is taken as +y.
    Works on (3,) or (N, 3) non-zero normals.
    """
    up, single = as_points(normal, "normal")
    length = np.linalg.norm(up, axis=1, keepdims=True)
    if np.any(length == 0.0):
        raise ValueError(f"normal must be non-zero; row {int(np.flatnonzero(length[:, 0] == 0.0)[0])} is zero")
    up = up / length
    east = np.cross(np.array([0.0, 0.0, 1.0]), up)
    norm = np.linalg.norm(east, axis=1, keepdims=True)
    polar = norm[:, 0] < 1e-12
    east[polar] = np.array([0.0, 1.0, 0.0])
    norm[polar] = 1.0
    east = east / norm
    north = np.cross(up, east)
    if single:
        return east[0], north[0], up[0]
    return east, north, up


def lat_lon_of(points) -> tuple[np.ndarray, np.ndarray]:
    """Planetocentric latitude and longitude (degrees) of body-frame points (not the centre, which has neither).

    Longitude is measured from +x towards +y in (-180, 180]; latitude from the x-y plane towards +z.
    """
    p, single = as_points(points)
    at_centre = ~np.any(p != 0.0, axis=1)
    if at_centre.any():
        raise ValueError(f"points[{int(np.flatnonzero(at_centre)[0])}] is the centre of mass, which has no "
                         "latitude or longitude")
    lon = np.degrees(np.arctan2(p[:, 1], p[:, 0]))
    lat = np.degrees(np.arctan2(p[:, 2], np.hypot(p[:, 0], p[:, 1])))
    if single:
        return lat[0], lon[0]
    return lat, lon


def as_angles(values, name: str) -> np.ndarray:
    """An array of real, finite angles (degrees), ValueError naming ``name`` otherwise."""
    try:
        raw = np.asarray(values)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number or an array of numbers, got {values!r} ({exc})") from None
    out = _real_array(raw, name, values)
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be finite")
    return out


def direction_of(lat_deg, lon_deg) -> np.ndarray:
    """Unit vector(s) (..., 3) of planetocentric latitude/longitude in degrees (broadcast against each other).

    Latitude must lie in [-90, 90] and longitude in [-360, 360] (either convention, -180..180 or 0..360).
    """
    lat = as_angles(lat_deg, "lat_deg")
    lon = as_angles(lon_deg, "lon_deg")
    if np.any(np.abs(lat) > 90.0):
        raise ValueError(f"lat_deg must lie in [-90, 90], got {lat_deg!r}")
    if np.any(np.abs(lon) > 360.0):
        raise ValueError(f"lon_deg must lie in [-360, 360], got {lon_deg!r}")
    try:
        lat, lon = np.broadcast_arrays(lat, lon)
    except ValueError:
        raise ValueError(f"lat_deg and lon_deg must have the same shape (or one be a scalar), got shapes "
                         f"{lat.shape} and {lon.shape}") from None
    la = np.radians(lat)
    lo = np.radians(lon)
    cl = np.cos(la)
    return np.stack([cl * np.cos(lo), cl * np.sin(lo), np.sin(la)], axis=-1)


class Body(ABC):
    """A uniformly rotating constant-density body; all quantities in the body-fixed frame, SI."""

    density: float  # kg/m^3
    omega: float  # rad/s, signed: > 0 spin about +z, < 0 about -z (retrograde), 0 at rest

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

    def _check_normal_points(self, p: np.ndarray) -> None:
        """Raise ValueError for points at which the shape has no normal (none, unless a shape says so)."""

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
        """Rotation period (s), positive whatever the sense of the spin; ``inf`` for a body at rest."""
        return math.inf if self.omega == 0.0 else 2.0 * math.pi / abs(self.omega)

    @property
    def retrograde(self) -> bool:
        """True when the body spins about -z (clockwise seen from +z): omega < 0."""
        return self.omega < 0.0

    def _spin_repr(self) -> str:
        return f"rotation_period={self.rotation_period:.6g}" + (", retrograde=True" if self.retrograde else "")

    @cached_property
    def _kernel_model(self) -> _k.AnyModel:
        return self._make_kernel_model()

    def kernel_model(self) -> _k.AnyModel:
        """The plain-data view of the body used by compiled code (built once, cached)."""
        return self._kernel_model

    def _points(self, points, name: str = "points") -> tuple[np.ndarray, bool]:
        """:func:`as_points` within :data:`MAX_POINT_DISTANCE_M` of the centre of mass."""
        return as_points(points, name, MAX_POINT_DISTANCE_M)

    def acceleration(self, points) -> np.ndarray:
        """Gravitational acceleration grad U (m/s^2) at (3,) or (N, 3) points."""
        p, single = self._points(points)
        return _ret(_k.gravity_many(self.kernel_model(), p), single)

    def potential(self, points) -> np.ndarray:
        """Gravitational potential U (m^2/s^2; positive, GM/r far away) at points."""
        p, single = self._points(points)
        return _ret(_k.potential_many(self.kernel_model(), p), single)

    def centrifugal_acceleration(self, points) -> np.ndarray:
        """omega^2 (x, y, 0) (m/s^2) at points of the rotating frame (the same for either sense of spin)."""
        p, single = self._points(points)
        out = self.omega**2 * p
        out[:, 2] = 0.0
        return _ret(out, single)

    def effective_gravity(self, points) -> np.ndarray:
        """Gravity plus centrifugal acceleration (m/s^2): what a marker at rest in the body frame feels."""
        p, single = self._points(points)
        return _ret(self.acceleration(p) + self.centrifugal_acceleration(p), single)

    def jacobi_integral(self, positions, velocities) -> np.ndarray:
        """Jacobi integral 1/2 v^2 - 1/2 omega^2 (x^2 + y^2) - U per unit mass (m^2/s^2)."""
        p, single = self._points(positions, "positions")
        v, _ = as_points(velocities, "velocities")
        if v.shape != p.shape:
            raise ValueError(f"velocities must have the shape of positions, got {v.shape} and {p.shape}")
        j = 0.5 * np.sum(v * v, axis=1) - 0.5 * self.omega**2 * (p[:, 0] ** 2 + p[:, 1] ** 2)
        return _ret(j - self.potential(p), single)

    def surface_function(self, points) -> np.ndarray:
        """Continuous signed function (m) that is > 0 outside, < 0 inside and 0 on the surface."""
        p, single = self._points(points)
        return _ret(_k.surface_function_many(self.kernel_model(), p), single)

    def is_inside(self, points) -> np.ndarray:
        """True for points strictly inside the body."""
        return self.surface_function(points) < 0.0

    def normal(self, points) -> np.ndarray:
        """Outward unit normal of the surface at (or nearest to) points."""
        p, single = self._points(points)
        self._check_normal_points(p)
        return _ret(_k.surface_normal_many(self.kernel_model(), p), single)

    def lat_lon(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Planetocentric latitude and longitude (degrees) of points."""
        return lat_lon_of(points)

    def surface_velocity(self, points) -> np.ndarray:
        """Inertial velocity omega x r (m/s) of body-fixed points, e.g. the surface speed due to spin.

        Its sign follows the spin: towards +y at +x for a prograde body, towards -y for a retrograde one.
        """
        p, single = self._points(points)
        out = np.zeros_like(p)
        out[:, 0] = -self.omega * p[:, 1]
        out[:, 1] = self.omega * p[:, 0]
        return _ret(out, single)
