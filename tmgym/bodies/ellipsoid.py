"""A homogeneous triaxial ellipsoid in uniform rotation, with its exact exterior gravity."""

from __future__ import annotations

import math

import numpy as np

from ..constants import SECONDS_PER_HOUR
from . import kernel as _k
from .base import SIZE_RANGE_M, Body, as_real, check_density, check_range, direction_of, rotation_rate

#: Smallest axis ratio c/a accepted: 1000:1, far flatter or longer than any small body (the most
#: elongated known are ~10:1).
MIN_AXIS_RATIO = 1e-3


def _check_semi_axes(semi_axes) -> tuple[float, float, float]:
    """(a, b, c) in m: three real numbers in :data:`SIZE_RANGE_M`, a >= b >= c, c / a >= MIN_AXIS_RATIO."""
    try:
        values = list(semi_axes)
    except TypeError:
        raise ValueError(f"semi_axes must be three numbers (a, b, c) in m, got {semi_axes!r}") from None
    if len(values) != 3:
        raise ValueError(f"semi_axes must be three numbers (a, b, c) in m, got {semi_axes!r}")
    axes = tuple(check_range(v, f"semi_axes[{name}]", *SIZE_RANGE_M, "m") for name, v in zip("abc", values))
    if not (axes[0] >= axes[1] >= axes[2]):
        raise ValueError(f"semi_axes must be ordered a >= b >= c (x longest, z shortest), got {axes}")
    if axes[2] < MIN_AXIS_RATIO * axes[0]:
        raise ValueError(f"semi_axes: c / a must be at least {MIN_AXIS_RATIO:g}, got {axes[2] / axes[0]:.3g} for "
                         f"{axes}")
    return axes


class Ellipsoid(Body):
    """Homogeneous ellipsoid x^2/a^2 + y^2/b^2 + z^2/c^2 <= 1 spinning about z.

    Parameters
    ----------
    semi_axes : (a, b, c) in m with a >= b >= c, each in [1 m, 1000 km] and c / a >= 1e-3 (x along the
        minimum, z along the maximum moment of inertia, as in the paper).
    density : kg/m^3, in [100, 25000].
    rotation_period : s, >= 1; ``None`` or ``inf`` for a body at rest.
    retrograde : spin about -z (clockwise seen from +z) instead of +z: the mirror image (y -> -y) of the
        prograde body. The period stays a positive duration; :attr:`omega` carries the sign.
    """

    def __init__(self, semi_axes=(420.66, 210.33, 210.33), density: float = 3000.0,
                 rotation_period: float | None = 19.0 * SECONDS_PER_HOUR, *, retrograde: bool = False):
        self.semi_axes = _check_semi_axes(semi_axes)
        self.density = check_density(density)
        self.omega = rotation_rate(rotation_period, retrograde)

    @classmethod
    def nominal(cls, *, retrograde: bool = False) -> "Ellipsoid":
        """The paper's model of 1998 SF36: 2:1:1, mean radius 265 m, 3 g/cm^3, 19 h period."""
        return cls.from_shape_ratio((2.0, 1.0, 1.0), mean_radius=265.0, retrograde=retrograde)

    @classmethod
    def from_shape_ratio(cls, ratio=(2.0, 1.0, 1.0), mean_radius: float = 265.0, density: float = 3000.0,
                         rotation_period: float | None = 19.0 * SECONDS_PER_HOUR, *,
                         retrograde: bool = False) -> "Ellipsoid":
        """Ellipsoid with axes in the given ratio and volume-equivalent radius (abc)^(1/3) = mean_radius."""
        check_range(mean_radius, "mean_radius", *SIZE_RANGE_M, "m")
        try:
            r = [as_real(v, f"ratio[{i}]") for i, v in enumerate(ratio)]
        except TypeError:
            raise ValueError(f"ratio must be three positive numbers, got {ratio!r}") from None
        if len(r) != 3 or not all(math.isfinite(v) and v > 0 for v in r):
            raise ValueError(f"ratio must be three positive finite numbers, got {ratio!r}")
        arr = np.array(r)
        axes = arr * float(mean_radius) / np.prod(arr) ** (1.0 / 3.0)
        return cls(tuple(axes), density=density, rotation_period=rotation_period, retrograde=retrograde)

    @classmethod
    def sphere(cls, radius: float = 265.0, density: float = 3000.0,
               rotation_period: float | None = None, *, retrograde: bool = False) -> "Ellipsoid":
        """A homogeneous sphere (a = b = c)."""
        return cls((radius, radius, radius), density=density, rotation_period=rotation_period, retrograde=retrograde)

    def __repr__(self) -> str:
        a, b, c = self.semi_axes
        return f"Ellipsoid(semi_axes=({a:.6g}, {b:.6g}, {c:.6g}), density={self.density:.6g}, {self._spin_repr()})"

    @property
    def volume(self) -> float:
        a, b, c = self.semi_axes
        return 4.0 / 3.0 * math.pi * a * b * c

    @property
    def bounding_radius(self) -> float:
        return self.semi_axes[0]

    def _make_kernel_model(self) -> _k.AnyModel:
        return _k.make_kernel_model(_k.KIND_ELLIPSOID, self.gm, self.omega, self.bounding_radius,
                                    semi_axes=np.array(self.semi_axes))

    def _check_normal_points(self, p: np.ndarray) -> None:
        """The normal is the gradient direction of the level surfaces, (x/a^2, y/b^2, z/c^2): none at the centre.

        The test repeats the compiled code's arithmetic, so it refuses exactly the points whose gradient
        underflows to zero (within ~1e-150 m of the centre) and would divide by zero there.
        """
        a, b, c = self.semi_axes
        nx, ny, nz = p[:, 0] / (a * a), p[:, 1] / (b * b), p[:, 2] / (c * c)
        zero = (nx * nx + ny * ny + nz * nz) == 0.0
        if zero.any():
            i = int(np.flatnonzero(zero)[0])
            raise ValueError(f"points[{i}] = {p[i].tolist()} is at the centre of the ellipsoid, where the surface "
                             "normal is not defined")

    def surface_point(self, lat_deg, lon_deg) -> tuple[np.ndarray, np.ndarray]:
        """Surface point (m) and outward unit normal at planetocentric latitude/longitude (deg)."""
        d = direction_of(lat_deg, lon_deg)
        axes = np.asarray(self.semi_axes)
        t = 1.0 / np.sqrt(np.sum((d / axes) ** 2, axis=-1, keepdims=True))
        point = d * t
        n = point / axes**2
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
        return point, n
