"""The one compiled view of a body that the engine sees.

Every body turns itself into a :class:`KernelModel` (plain floats and arrays), and the
functions here dispatch on ``model.kind``. The integrator is written once against them, so
whatever runs on an :class:`~tmgym.bodies.Ellipsoid` runs on a
:class:`~tmgym.bodies.Polyhedron`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .._parallel import run_chunked

from ._ellipsoid_kernels import (
    ellipsoid_acceleration,
    ellipsoid_normal,
    ellipsoid_potential,
    ellipsoid_surface_function,
    ellipsoid_surface_gradient_norm,
)
from ._polyhedron_kernels import (
    PolyhedronArrays,
    polyhedron_acceleration,
    polyhedron_normal,
    polyhedron_potential,
    polyhedron_surface_function,
)

KIND_ELLIPSOID = 0
KIND_POLYHEDRON = 1


class KernelModel(NamedTuple):
    """Plain-data description of a body for compiled code.

    kind: ``KIND_ELLIPSOID`` or ``KIND_POLYHEDRON``; gm: G*M (m^3/s^2); omega: spin rate about +z
    (rad/s); semi_axes: (a, b, c) in m (ellipsoid only); poly: polyhedron arrays (empty for an
    ellipsoid); bounding_radius: radius (m) of a centred sphere that contains the body.
    """

    kind: int
    gm: float
    omega: float
    semi_axes: np.ndarray  # (3,) float64
    poly: PolyhedronArrays
    bounding_radius: float


@njit(cache=True)
def gravity(model, x: float, y: float, z: float):
    """Gravitational acceleration (m/s^2) at a point of the body frame."""
    if model.kind == KIND_ELLIPSOID:
        a = model.semi_axes[0]
        b = model.semi_axes[1]
        c = model.semi_axes[2]
        return ellipsoid_acceleration(a, b, c, model.gm, x, y, z)
    return polyhedron_acceleration(model.poly, x, y, z)


@njit(cache=True)
def potential(model, x: float, y: float, z: float) -> float:
    """Gravitational potential U (m^2/s^2, positive) at a point of the body frame."""
    if model.kind == KIND_ELLIPSOID:
        a = model.semi_axes[0]
        b = model.semi_axes[1]
        c = model.semi_axes[2]
        return ellipsoid_potential(a, b, c, model.gm, x, y, z)
    return polyhedron_potential(model.poly, x, y, z)


@njit(cache=True)
def surface_function(model, x: float, y: float, z: float) -> float:
    """Continuous signed function (m), > 0 outside, < 0 inside, 0 exactly on the surface."""
    if model.kind == KIND_ELLIPSOID:
        a = model.semi_axes[0]
        b = model.semi_axes[1]
        c = model.semi_axes[2]
        return ellipsoid_surface_function(a, b, c, x, y, z)
    return polyhedron_surface_function(model.poly, x, y, z)


@njit(cache=True)
def surface_distance(model, x: float, y: float, z: float) -> float:
    """Signed distance estimate (m) to the surface, from :func:`surface_function` and its gradient."""
    f = surface_function(model, x, y, z)
    if model.kind == KIND_ELLIPSOID:
        a = model.semi_axes[0]
        b = model.semi_axes[1]
        c = model.semi_axes[2]
        return f / ellipsoid_surface_gradient_norm(a, b, c, x, y, z)
    return f


@njit(cache=True)
def surface_normal(model, x: float, y: float, z: float):
    """Outward unit normal of the surface at (or nearest to) a point."""
    if model.kind == KIND_ELLIPSOID:
        a = model.semi_axes[0]
        b = model.semi_axes[1]
        c = model.semi_axes[2]
        return ellipsoid_normal(a, b, c, x, y, z)
    return polyhedron_normal(model.poly, x, y, z)


@njit(cache=True, nogil=True)
def _fill(model, what: int, points: np.ndarray, out: np.ndarray, lo: int, hi: int) -> None:
    for i in range(lo, hi):
        x = points[i, 0]
        y = points[i, 1]
        z = points[i, 2]
        if what == 0:
            out[i, 0], out[i, 1], out[i, 2] = gravity(model, x, y, z)
        elif what == 1:
            out[i, 0] = potential(model, x, y, z)
        elif what == 2:
            out[i, 0] = surface_function(model, x, y, z)
        else:
            out[i, 0], out[i, 1], out[i, 2] = surface_normal(model, x, y, z)


def _many(model: KernelModel, what: int, points: np.ndarray, width: int) -> np.ndarray:
    out = np.empty((points.shape[0], width))
    run_chunked(lambda lo, hi: _fill(model, what, points, out, lo, hi), points.shape[0], chunk=4096)
    return out


def gravity_many(model: KernelModel, points: np.ndarray) -> np.ndarray:
    """Gravity (N, 3) at (N, 3) points."""
    return _many(model, 0, points, 3)


def potential_many(model: KernelModel, points: np.ndarray) -> np.ndarray:
    """Potential (N,) at (N, 3) points."""
    return _many(model, 1, points, 1)[:, 0]


def surface_function_many(model: KernelModel, points: np.ndarray) -> np.ndarray:
    """:func:`surface_function` (N,) at (N, 3) points."""
    return _many(model, 2, points, 1)[:, 0]


def surface_normal_many(model: KernelModel, points: np.ndarray) -> np.ndarray:
    """:func:`surface_normal` (N, 3) at (N, 3) points."""
    return _many(model, 3, points, 3)
