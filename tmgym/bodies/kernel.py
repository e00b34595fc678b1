"""The one compiled view of a body that the engine sees.

Every body turns itself into a small NamedTuple of plain floats and arrays — an
:class:`EllipsoidModel` or a :class:`PolyhedronModel` — and the functions here pick the body's
kernels by the *type* of that model when numba compiles the caller. The integrator is written
once against them, so whatever runs on an :class:`~tmgym.bodies.Ellipsoid` runs on a
:class:`~tmgym.bodies.Polyhedron`, and each is compiled for its own kind: an ellipsoid run never
passes the (large) polyhedron arrays through its hot loop.

Both models carry ``gm`` (G*M, m^3/s^2), ``omega`` (spin rate about +z, rad/s) and
``bounding_radius`` (m, a centred sphere containing the body).
"""

from __future__ import annotations

from typing import NamedTuple, Union

import numpy as np
from numba import njit
from numba.extending import overload

from .._borrow import borrowed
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
    polyhedron_acceleration_on,
    polyhedron_normal,
    polyhedron_piece,
    polyhedron_step_piece,
    polyhedron_potential,
    polyhedron_surface_function,
)

KIND_ELLIPSOID = 0
KIND_POLYHEDRON = 1


class EllipsoidModel(NamedTuple):
    """Compiled view of a homogeneous ellipsoid; semi_axes is a (3,) float64 array (m)."""

    gm: float
    omega: float
    semi_axes: np.ndarray
    bounding_radius: float


class PolyhedronModel(NamedTuple):
    """Compiled view of a constant-density polyhedron (its table: ``_polyhedron_arrays``)."""

    gm: float
    omega: float
    poly: PolyhedronArrays
    bounding_radius: float


AnyModel = Union[EllipsoidModel, PolyhedronModel]


def make_kernel_model(kind: int, gm: float, omega: float, bounding_radius: float,
                      semi_axes: np.ndarray | None = None, poly: PolyhedronArrays | None = None) -> AnyModel:
    """The model of a body of the given kind (``KIND_ELLIPSOID`` needs semi_axes, ``KIND_POLYHEDRON`` poly)."""
    if kind == KIND_ELLIPSOID:
        return EllipsoidModel(float(gm), float(omega), np.ascontiguousarray(semi_axes, dtype=np.float64),
                              float(bounding_radius))
    if kind == KIND_POLYHEDRON:
        return PolyhedronModel(float(gm), float(omega), poly, float(bounding_radius))
    raise ValueError(f"kind must be KIND_ELLIPSOID (0) or KIND_POLYHEDRON (1), got {kind!r}")


def KernelModel(*, kind: int, gm: float, omega: float, bounding_radius: float,  # noqa: N802
                semi_axes: np.ndarray | None = None, poly: PolyhedronArrays | None = None) -> AnyModel:
    """Keyword form of :func:`make_kernel_model`."""
    return make_kernel_model(kind, gm, omega, bounding_radius, semi_axes=semi_axes, poly=poly)


def _is_ellipsoid(model_type) -> bool:
    return getattr(model_type, "instance_class", None) is EllipsoidModel


def _is_polyhedron(model_type) -> bool:
    return getattr(model_type, "instance_class", None) is PolyhedronModel


def gravity(model, x: float, y: float, z: float):
    """Gravitational acceleration (m/s^2) at a point of the body frame (compiled code only)."""
    raise NotImplementedError("call from numba-compiled code, or use Body.acceleration")


def field_piece(model, x: float, y: float, z: float) -> int:
    """Which smooth piece of the body's gravity field holds a point (compiled code only).

    A precomputed field is smooth within each grid cell and jumps by its interpolation error at the
    faces. An adaptive integrator evaluates all stages of a step with :func:`gravity_on` on the piece
    of the step's start, so it never differentiates across a jump. Analytic fields are one piece (0).
    """
    raise NotImplementedError("call from numba-compiled code")


def step_piece(model, piece: int, y, f, h: float):
    """(piece, step) for the next integration step from state y (derivative f), of at most h (compiled code only).

    The step ends before its predicted path leaves the returned piece (by a small margin), so that all its
    stages fall on one smooth formula; the piece may be another than the current one (the cell the path is
    about to enter, for instance), and then f must be evaluated on it. Analytic fields return (piece, h).
    """
    raise NotImplementedError("call from numba-compiled code")


def gravity_on(model, piece: int, x: float, y: float, z: float):
    """:func:`gravity` evaluated on the given piece (from :func:`field_piece`) near it (compiled code only)."""
    raise NotImplementedError("call from numba-compiled code")


def potential(model, x: float, y: float, z: float) -> float:
    """Gravitational potential U (m^2/s^2, positive) at a point (compiled code only)."""
    raise NotImplementedError("call from numba-compiled code, or use Body.potential")


def surface_function(model, x: float, y: float, z: float) -> float:
    """Continuous signed function (m), > 0 outside, < 0 inside, 0 on the surface (compiled code only).

    It is 1-Lipschitz (|f(p) - f(q)| <= |p - q|), so |f| never exceeds the distance to the surface: the engine
    relies on that to rule out a crossing within a step.
    """
    raise NotImplementedError("call from numba-compiled code, or use Body.surface_function")


def surface_distance(model, x: float, y: float, z: float) -> float:
    """Signed distance estimate (m) to the surface (compiled code only)."""
    raise NotImplementedError("call from numba-compiled code")


def surface_normal(model, x: float, y: float, z: float):
    """Outward unit normal of the surface at (or nearest to) a point (compiled code only)."""
    raise NotImplementedError("call from numba-compiled code, or use Body.normal")


@overload(gravity, jit_options={"cache": True}, inline="always")
def _gravity(model, x, y, z):
    if _is_ellipsoid(model):
        return lambda model, x, y, z: ellipsoid_acceleration(model.semi_axes[0], model.semi_axes[1],
                                                             model.semi_axes[2], model.gm, x, y, z)
    if _is_polyhedron(model):
        return lambda model, x, y, z: polyhedron_acceleration(model.poly, x, y, z)
    return None


@overload(field_piece, jit_options={"cache": True}, inline="always")
def _field_piece(model, x, y, z):
    if _is_ellipsoid(model):
        return lambda model, x, y, z: 0
    if _is_polyhedron(model):
        return lambda model, x, y, z: polyhedron_piece(model.poly, x, y, z)
    return None


@overload(step_piece, jit_options={"cache": True}, inline="always")
def _step_piece(model, piece, y, f, h):
    if _is_ellipsoid(model):
        return lambda model, piece, y, f, h: (piece, h)
    if _is_polyhedron(model):
        return lambda model, piece, y, f, h: polyhedron_step_piece(model.poly, piece, y[0], y[1], y[2], f[0], f[1],
                                                                   f[2], f[3], f[4], f[5], h)
    return None


@overload(gravity_on, jit_options={"cache": True}, inline="always")
def _gravity_on(model, piece, x, y, z):
    if _is_ellipsoid(model):
        return lambda model, piece, x, y, z: ellipsoid_acceleration(model.semi_axes[0], model.semi_axes[1],
                                                                    model.semi_axes[2], model.gm, x, y, z)
    if _is_polyhedron(model):
        return lambda model, piece, x, y, z: polyhedron_acceleration_on(model.poly, piece, x, y, z)
    return None


@overload(potential, jit_options={"cache": True}, inline="always")
def _potential(model, x, y, z):
    if _is_ellipsoid(model):
        return lambda model, x, y, z: ellipsoid_potential(model.semi_axes[0], model.semi_axes[1],
                                                          model.semi_axes[2], model.gm, x, y, z)
    if _is_polyhedron(model):
        return lambda model, x, y, z: polyhedron_potential(model.poly, x, y, z)
    return None


@overload(surface_function, jit_options={"cache": True}, inline="always")
def _surface_function(model, x, y, z):
    if _is_ellipsoid(model):
        return lambda model, x, y, z: ellipsoid_surface_function(model.semi_axes[0], model.semi_axes[1],
                                                                 model.semi_axes[2], x, y, z)
    if _is_polyhedron(model):
        return lambda model, x, y, z: polyhedron_surface_function(model.poly, x, y, z)
    return None


@overload(surface_distance, jit_options={"cache": True}, inline="always")
def _surface_distance(model, x, y, z):
    if _is_ellipsoid(model):
        def impl(model, x, y, z):
            a = model.semi_axes[0]
            b = model.semi_axes[1]
            c = model.semi_axes[2]
            return ellipsoid_surface_function(a, b, c, x, y, z) / ellipsoid_surface_gradient_norm(a, b, c, x, y, z)
        return impl
    if _is_polyhedron(model):
        return lambda model, x, y, z: polyhedron_surface_function(model.poly, x, y, z)
    return None


@overload(surface_normal, jit_options={"cache": True})
def _surface_normal(model, x, y, z):
    if _is_ellipsoid(model):
        return lambda model, x, y, z: ellipsoid_normal(model.semi_axes[0], model.semi_axes[1],
                                                       model.semi_axes[2], x, y, z)
    if _is_polyhedron(model):
        return lambda model, x, y, z: polyhedron_normal(model.poly, x, y, z)
    return None


@njit(cache=True, nogil=True)
def _fill(body_model, what: int, points: np.ndarray, out: np.ndarray, lo: int, hi: int) -> None:
    model = borrowed(body_model)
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


def _many(model: AnyModel, what: int, points: np.ndarray, width: int) -> np.ndarray:
    out = np.empty((points.shape[0], width))
    run_chunked(lambda lo, hi: _fill(model, what, points, out, lo, hi), points.shape[0], chunk=4096)
    return out


def gravity_many(model: AnyModel, points: np.ndarray) -> np.ndarray:
    """Gravity (N, 3) at (N, 3) points."""
    return _many(model, 0, points, 3)


def potential_many(model: AnyModel, points: np.ndarray) -> np.ndarray:
    """Potential (N,) at (N, 3) points."""
    return _many(model, 1, points, 1)[:, 0]


def surface_function_many(model: AnyModel, points: np.ndarray) -> np.ndarray:
    """:func:`surface_function` (N,) at (N, 3) points."""
    return _many(model, 2, points, 1)[:, 0]


def surface_normal_many(model: AnyModel, points: np.ndarray) -> np.ndarray:
    """:func:`surface_normal` (N, 3) at (N, 3) points."""
    return _many(model, 3, points, 3)
