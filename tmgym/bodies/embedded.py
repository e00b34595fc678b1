"""An irregular body made by code, so irregular-body runs work without any shape file.

A contact binary: two unequal lobes joined by a narrow neck, with a broad ridge running around
the larger lobe - the features that scatter markers on Castalia (the paper's Fig. 5). It is a
star-shaped radial displacement of an icosphere, so it is watertight, outward-wound and free of
self-intersections by construction (all three are still checked on load).
"""

from __future__ import annotations

import numpy as np
import trimesh

from ..constants import SECONDS_PER_HOUR
from .polyhedron import Polyhedron


def _radius(d: np.ndarray) -> np.ndarray:
    """Radius (in units of the mean radius, before rescaling) along unit directions d (N, 3)."""
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    base = 1.0 / np.sqrt((x / 1.55) ** 2 + (y / 0.95) ** 2 + (z / 0.80) ** 2)  # elongated along x
    neck = 1.0 - 0.32 * np.exp(-((x - 0.12) / 0.30) ** 2)  # waist between the lobes, off centre
    lobe = 1.0 + 0.10 * np.tanh(-x / 0.25)  # the -x lobe is the larger
    ridge_axis = np.array([0.55, 0.0, 0.835])
    ridge_axis /= np.linalg.norm(ridge_axis)
    ridge = 1.0 + 0.07 * np.exp(-((d @ ridge_axis) / 0.16) ** 2) * (x < 0.2)
    return base * neck * lobe * ridge


def embedded_irregular_mesh(subdivisions: int = 3) -> trimesh.Trimesh:
    """The embedded contact-binary mesh in metres-like units (scaled to 265 m by :func:`embedded_irregular`)."""
    if isinstance(subdivisions, bool) or not isinstance(subdivisions, int) or not 1 <= subdivisions <= 6:
        raise ValueError(f"subdivisions must be an integer in [1, 6], got {subdivisions!r}")
    ico = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    d = np.asarray(ico.vertices) / np.linalg.norm(ico.vertices, axis=1, keepdims=True)
    return trimesh.Trimesh(d * _radius(d)[:, None] * 265.0, np.asarray(ico.faces), process=False)


def embedded_irregular(mean_radius: float = 265.0, density: float = 3000.0,
                       rotation_period: float | None = 19.0 * SECONDS_PER_HOUR, subdivisions: int = 3,
                       **kwargs) -> Polyhedron:
    """The shipped irregular body: a ridged contact binary of the given volume-equivalent radius (m),
    on its principal axes (x minimum, z maximum moment of inertia). ``subdivisions`` 3 gives 1,280
    faces (~40 m edges at 265 m), 4 gives 5,120. Other keywords go to :class:`Polyhedron` (e.g. ``field="grid"``,
    ``retrograde=True`` for spin about -z)."""
    mesh = embedded_irregular_mesh(subdivisions)
    kwargs.setdefault("name", "embedded_irregular")
    return Polyhedron(mesh.vertices, mesh.faces, density=density, rotation_period=rotation_period, unit="m",
                      mean_radius=mean_radius, principal_axes=True, **kwargs)
