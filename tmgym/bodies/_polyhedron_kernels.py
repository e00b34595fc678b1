"""Compiled polyhedron field and contact kernels (issue #3 fills this module).

Contract with :mod:`tmgym.bodies.kernel`: a ``PolyhedronArrays`` NamedTuple of plain arrays,
``empty_polyhedron_arrays()`` returning one of identical dtypes and ranks, and the njit
functions below with these signatures.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit


class PolyhedronArrays(NamedTuple):
    vertices: np.ndarray  # (V, 3) float64


def empty_polyhedron_arrays() -> PolyhedronArrays:
    return PolyhedronArrays(vertices=np.zeros((0, 3)))


@njit(cache=True)
def polyhedron_acceleration(p, x: float, y: float, z: float):
    return 0.0, 0.0, 0.0


@njit(cache=True)
def polyhedron_potential(p, x: float, y: float, z: float) -> float:
    return 0.0


@njit(cache=True)
def polyhedron_surface_function(p, x: float, y: float, z: float) -> float:
    return 1.0


@njit(cache=True)
def polyhedron_normal(p, x: float, y: float, z: float):
    return 0.0, 0.0, 1.0
