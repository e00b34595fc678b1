"""A homogeneous triaxial ellipsoid in uniform rotation, with its exact exterior gravity."""

from __future__ import annotations

import math

import numpy as np

from ..constants import SECONDS_PER_HOUR
from . import kernel as _k
from .base import Body, check_positive, direction_of, rotation_rate


class Ellipsoid(Body):
    """Homogeneous ellipsoid x^2/a^2 + y^2/b^2 + z^2/c^2 <= 1 spinning about z.

    Parameters
    ----------
    semi_axes : (a, b, c) in m with a >= b >= c > 0 (x along the minimum, z along the maximum
        moment of inertia, as in the paper).
    density : kg/m^3, > 0.
    rotation_period : s, > 0; ``None`` or ``inf`` for a body at rest.
    """

    def __init__(self, semi_axes=(420.66, 210.33, 210.33), density: float = 3000.0,
                 rotation_period: float | None = 19.0 * SECONDS_PER_HOUR):
        axes = np.asarray(semi_axes, dtype=float)
        if axes.shape != (3,):
            raise ValueError(f"semi_axes must be three numbers (a, b, c), got {semi_axes!r}")
        for name, v in zip("abc", axes):
            check_positive(v, f"semi_axes[{name}]")
        if not (axes[0] >= axes[1] >= axes[2]):
            raise ValueError(f"semi_axes must be ordered a >= b >= c (x longest, z shortest), got {tuple(axes)}")
        self.semi_axes = tuple(float(v) for v in axes)
        self.density = check_positive(density, "density")
        self.omega = rotation_rate(rotation_period)

    @classmethod
    def nominal(cls) -> "Ellipsoid":
        """The paper's model of 1998 SF36: 2:1:1, mean radius 265 m, 3 g/cm^3, 19 h period."""
        return cls.from_shape_ratio((2.0, 1.0, 1.0), mean_radius=265.0)

    @classmethod
    def from_shape_ratio(cls, ratio=(2.0, 1.0, 1.0), mean_radius: float = 265.0, density: float = 3000.0,
                         rotation_period: float | None = 19.0 * SECONDS_PER_HOUR) -> "Ellipsoid":
        """Ellipsoid with axes in the given ratio and volume-equivalent radius (abc)^(1/3) = mean_radius."""
        r = np.asarray(ratio, dtype=float)
        check_positive(mean_radius, "mean_radius")
        if r.shape != (3,) or not np.all(r > 0):
            raise ValueError(f"ratio must be three positive numbers, got {ratio!r}")
        axes = r * mean_radius / np.prod(r) ** (1.0 / 3.0)
        return cls(tuple(axes), density=density, rotation_period=rotation_period)

    @classmethod
    def sphere(cls, radius: float = 265.0, density: float = 3000.0,
               rotation_period: float | None = None) -> "Ellipsoid":
        """A homogeneous sphere (a = b = c)."""
        return cls((radius, radius, radius), density=density, rotation_period=rotation_period)

    def __repr__(self) -> str:
        a, b, c = self.semi_axes
        return (f"Ellipsoid(semi_axes=({a:.6g}, {b:.6g}, {c:.6g}), density={self.density:.6g}, "
                f"rotation_period={self.rotation_period:.6g})")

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

    def surface_point(self, lat_deg, lon_deg) -> tuple[np.ndarray, np.ndarray]:
        """Surface point (m) and outward unit normal at planetocentric latitude/longitude (deg)."""
        d = direction_of(lat_deg, lon_deg)
        axes = np.asarray(self.semi_axes)
        t = 1.0 / np.sqrt(np.sum((d / axes) ** 2, axis=-1, keepdims=True))
        point = d * t
        n = point / axes**2
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
        return point, n
