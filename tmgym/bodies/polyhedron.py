"""A constant-density closed triangle mesh in uniform rotation: real asteroid shape models.

Gravity is the exact Werner & Scheeres (1997) polyhedron field (:mod:`._polyhedron_direct`),
optionally served near the body by a precomputed, cached field (:mod:`.field_grid`) whose
error against the direct formula is measured when it is built. Contact queries use a
bounding-volume hierarchy of the facets.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh
from numba import njit

from .._parallel import run_chunked
from ..constants import G, SECONDS_PER_HOUR
from . import kernel as _k
from ._polyhedron_arrays import PolyhedronArrays, empty_polyhedron_arrays
from ._polyhedron_direct import direct_field, direct_laplacian
from ._polyhedron_spatial import LEAF_SIZE, build_bvh, ray_outermost, self_intersections
from .base import SIZE_RANGE_M, Body, as_flag, as_real, check_density, check_range, direction_of, rotation_rate
from .field_grid import FieldGridSpec, load_or_build
from .mesh_io import MeshError, mesh_source, read_mesh, unit_scale, validate_mesh

FieldKind = Literal["direct", "grid"]


def principal_frame(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centre of mass (3,), rotation R (3, 3)) with rows the principal axes, x min and z max inertia.

    Body-frame coordinates are ``(v - com) @ R.T``. Each axis keeps the sign closest to the
    file's axis of the same name, and R is a proper rotation (det +1).
    """
    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    com = np.asarray(mesh.center_mass, dtype=float)
    inertia = np.asarray(mesh.moment_inertia, dtype=float)
    w, vec = np.linalg.eigh(inertia)  # ascending: x = minimum, z = maximum moment
    axes = vec.T.copy()
    for k in (0, 2):
        if axes[k, k] < 0.0:
            axes[k] = -axes[k]
    axes[1] = np.cross(axes[2], axes[0])
    return com, axes


def build_arrays(vertices: np.ndarray, faces: np.ndarray, g_rho: float) -> PolyhedronArrays:
    """Per-face and per-edge precomputation of the Werner-Scheeres sums, pseudo-normals and the BVH."""
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cross = np.cross(b - a, c - a)
    normals = cross / np.linalg.norm(cross, axis=1, keepdims=True)
    offsets = np.einsum("ij,ij->i", normals, a)
    directed = f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # edge k of face i runs v_k -> v_{k+1}
    edges, inverse = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True)
    inverse = inverse.ravel()
    face_edges = inverse.reshape(-1, 3)
    seg = v[directed[:, 1]] - v[directed[:, 0]]
    n_rep = np.repeat(normals, 3, axis=0)
    edge_out = np.cross(seg, n_rep)
    edge_out /= np.linalg.norm(edge_out, axis=1, keepdims=True)
    dyad = np.einsum("ki,kj->kij", n_rep, edge_out)
    full = np.zeros((len(edges), 3, 3))
    np.add.at(full, inverse, dyad)
    asym = np.abs(full - full.transpose(0, 2, 1)).max()
    if asym > 1e-9:  # watertight, consistently wound meshes give symmetric edge dyads
        raise MeshError(f"edge dyads are not symmetric (max asymmetry {asym:.3g}); is the mesh closed and consistent?")
    full = 0.5 * (full + full.transpose(0, 2, 1))
    edge_dyads = np.stack([full[:, 0, 0], full[:, 1, 1], full[:, 2, 2], full[:, 0, 1], full[:, 0, 2], full[:, 1, 2]], 1)
    edge_pseudo = np.zeros((len(edges), 3))
    np.add.at(edge_pseudo, inverse, n_rep)
    # angle-weighted vertex pseudo-normals
    vertex_pseudo = np.zeros((len(v), 3))
    corners = [(a, b, c), (b, c, a), (c, a, b)]
    for k, (p0, p1, p2) in enumerate(corners):
        e1 = p1 - p0
        e2 = p2 - p0
        cosang = np.einsum("ij,ij->i", e1, e2) / (np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1))
        ang = np.arccos(np.clip(cosang, -1.0, 1.0))
        np.add.at(vertex_pseudo, f[:, k], normals * ang[:, None])
    tri = v[f]
    centroid = tri.mean(axis=1)
    spheres = np.concatenate([centroid, np.linalg.norm(tri - centroid[:, None, :], axis=2).max(axis=1)[:, None]], 1)
    lo, hi, child, rng, order = build_bvh(np.ascontiguousarray(tri.min(axis=1)),
                                          np.ascontiguousarray(tri.max(axis=1)), LEAF_SIZE)
    empty = empty_polyhedron_arrays()
    return empty._replace(
        g_rho=float(g_rho), vertices=v, faces=f, face_normals=np.ascontiguousarray(normals), face_offsets=offsets,
        face_edges=np.ascontiguousarray(face_edges, dtype=np.int64), edges=np.ascontiguousarray(edges, dtype=np.int64),
        edge_lengths=np.linalg.norm(v[edges[:, 1]] - v[edges[:, 0]], axis=1), edge_dyads=np.ascontiguousarray(edge_dyads),
        edge_pseudo=edge_pseudo, vertex_pseudo=vertex_pseudo, face_spheres=np.ascontiguousarray(spheres), bvh_lo=lo, bvh_hi=hi, bvh_child=child, bvh_range=rng,
        bvh_faces=order)


class Polyhedron(Body):
    """Homogeneous closed triangle mesh spinning about its body-frame +z axis.

    Parameters
    ----------
    vertices, faces : the mesh, in ``unit``; faces are 0-based triangles wound counter-clockwise
        seen from outside.
    density : kg/m^3, in [100, 25000].
    rotation_period : s, >= 1; ``None`` or ``inf`` for a body at rest.
    retrograde : spin about -z (clockwise seen from +z) instead of +z; the period stays positive and
        :attr:`omega` carries the sign.
    unit : "m" or "km", the unit of ``vertices``.
    mean_radius : if given, scale the mesh to this volume-equivalent radius (m, in [1, 1e6]).
    center : move the origin to the centre of mass (implied by ``principal_axes``).
    principal_axes : rotate onto the principal axes: x minimum, z maximum moment of inertia.
    field : "direct" (the Werner-Scheeres sum everywhere) or "grid" (precomputed near-body field,
        built or read from the disk cache; see :mod:`tmgym.bodies.field_grid`).
    grid : options for :class:`tmgym.bodies.field_grid.FieldGridSpec` when ``field="grid"``.
    repair : let ``trimesh.repair`` fix holes, winding, degenerate and duplicate faces.
    check_self_intersection : look for crossing facets (exact segment-triangle tests on a BVH).
    check_scale : reject sizes implausible for a small body in ``unit`` (10 m to 1000 km radius),
        which catches a kilometre file declared in metres, and warn (unless ``mean_radius`` sets the size)
        outside 50 m to 100 km, where metres declared as km land; turn off for small test shapes.

    A mesh must be one closed, outward-wound, edge-connected surface; see :func:`.mesh_io.validate_mesh`.
    """

    def __init__(self, vertices, faces, density: float = 3000.0,
                 rotation_period: float | None = 19.0 * SECONDS_PER_HOUR, *, unit: str = "m",
                 mean_radius: float | None = None, center: bool = True, principal_axes: bool = True,
                 field: FieldKind = "direct", grid: dict | None = None, repair: bool = False,
                 check_self_intersection: bool = True, check_scale: bool = True, name: str | None = None,
                 retrograde: bool = False):
        self.density = check_density(density)
        self.omega = rotation_rate(rotation_period, retrograde)
        unit_scale(unit)
        center, principal_axes, repair, check_self_intersection, check_scale = (
            as_flag(val, key) for key, val in (("center", center), ("principal_axes", principal_axes),
                                               ("repair", repair), ("check_self_intersection", check_self_intersection),
                                               ("check_scale", check_scale)))
        if mean_radius is not None:
            check_range(mean_radius, "mean_radius", *SIZE_RANGE_M, "m")
        if name is not None and not isinstance(name, str):
            raise ValueError(f"name must be a string or None, got {name!r}")
        if field not in ("direct", "grid"):
            raise ValueError(f"field must be 'direct' or 'grid', got {field!r}")
        spec = _grid_spec(grid) if field == "grid" else None
        if field == "direct" and grid is not None:
            _grid_spec(grid)  # kept for a later with_field("grid"): checked now
        v, f = validate_mesh(vertices, faces, unit=unit, repair=repair, check_scale_range=check_scale,
                             warn_scale=mean_radius is None)
        if principal_axes or center:
            com, axes = principal_frame(v, f)
            v = v - com
            if principal_axes:
                v = v @ axes.T
        if mean_radius is not None:
            vol = _signed_volume(v, f)
            v = v * (mean_radius / ((3.0 * vol / (4.0 * math.pi)) ** (1.0 / 3.0)))
        self._vertices = np.ascontiguousarray(v)
        self._faces = np.ascontiguousarray(f, dtype=np.int64)
        self._vertices.setflags(write=False)
        self._faces.setflags(write=False)
        # the mesh is read-only, so these never change (and simulate() asks for them on every call)
        self._volume = _signed_volume(self._vertices, self._faces)
        self._bounding_radius = float(np.linalg.norm(self._vertices, axis=1).max())
        self.name = name
        self.field = field
        self._grid_options = dict(grid or {})
        if spec is not None:
            spec = spec.resolved(self)  # every option checked against the body, before anything is built
        self._arrays = build_arrays(self._vertices, self._faces, G * self.density)
        if check_self_intersection:
            pairs = self_intersections(self._arrays, 10)
            if len(pairs):
                raise MeshError(f"self-intersecting mesh: facets {pairs[0, 0]} and {pairs[0, 1]} cross"
                                f"{' (and more)' if len(pairs) > 1 else ''}")
        self._field_grid = None
        if spec is not None:
            self._use_field_grid(load_or_build(self, spec))

    # --- construction ------------------------------------------------------------------------
    @classmethod
    def from_file(cls, path: str | Path, unit: str = "km", density: float = 3000.0,
                  rotation_period: float | None = 19.0 * SECONDS_PER_HOUR, mean_radius: float | None = None,
                  principal_axes: bool = True, **kwargs) -> "Polyhedron":
        """Load a shape model (OBJ, PLY, STL, OFF or a PDS vertex/facet table); see the class for options.

        Errors and warnings about the mesh name the file (and, for a malformed record, its line).
        """
        v, f = read_mesh(path)
        kwargs.setdefault("name", Path(path).stem)
        with mesh_source(path):
            return cls(v, f, density=density, rotation_period=rotation_period, unit=unit, mean_radius=mean_radius,
                       principal_axes=principal_axes, **kwargs)

    @classmethod
    def from_trimesh(cls, mesh: trimesh.Trimesh, **kwargs) -> "Polyhedron":
        """From a ``trimesh.Trimesh`` (its vertices in ``unit``, default metres)."""
        if not isinstance(mesh, trimesh.Trimesh):
            raise ValueError(f"mesh must be a trimesh.Trimesh, got {type(mesh).__name__}")
        return cls(np.asarray(mesh.vertices), np.asarray(mesh.faces), **kwargs)

    def with_field(self, field: FieldKind, **grid) -> "Polyhedron":
        """The same body (mesh, density, spin) with another gravity evaluation: "direct" or "grid".

        "direct" is the exact sum everywhere, inside the body too (the simulator's steps take it continued below
        a facet, as the grid's is). "grid" (options: ``FieldGridSpec``) is the
        precomputed field: outside within its measured error; just below the surface it stands for the exterior
        field continued through the facet above, which is what an integrator's trial stages there need.
        """
        new = object.__new__(type(self))
        new.__dict__.update({k: val for k, val in self.__dict__.items() if k != "_kernel_model"})
        if field not in ("direct", "grid"):
            raise ValueError(f"field must be 'direct' or 'grid', got {field!r}")
        new.field = field
        new._grid_options = dict(grid) if grid else dict(self._grid_options)
        spec = _grid_spec(new._grid_options)
        new._field_grid = None
        if field == "grid":
            new._use_field_grid(load_or_build(new, spec))
        return new

    def _use_field_grid(self, grid) -> None:
        """Serve gravity from ``grid`` from now on. A build evaluates the body's direct field through its kernel
        model, which caches that grid-less model; it is dropped here, so the process that builds a field uses it."""
        self._field_grid = grid
        self.__dict__.pop("_kernel_model", None)

    # --- the mesh ----------------------------------------------------------------------------
    @property
    def vertices(self) -> np.ndarray:
        """(V, 3) vertex positions in the body frame (m), read-only."""
        return self._vertices

    @property
    def faces(self) -> np.ndarray:
        """(F, 3) 0-based vertex indices, counter-clockwise seen from outside, read-only."""
        return self._faces

    @property
    def arrays(self) -> PolyhedronArrays:
        """The plain arrays compiled code uses (without the precomputed field)."""
        return self._arrays

    @property
    def field_grid(self):
        """The :class:`~tmgym.bodies.field_grid.FieldGrid` in use, or None for the direct field."""
        return self._field_grid

    def to_trimesh(self) -> trimesh.Trimesh:
        return trimesh.Trimesh(self._vertices.copy(), self._faces.copy(), process=False)

    @property
    def mesh_hash(self) -> str:
        """SHA-256 of the body-frame mesh (vertices in m, faces) - the key of the field cache."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self._vertices, dtype="<f8").tobytes())
        h.update(np.ascontiguousarray(self._faces, dtype="<i8").tobytes())
        return h.hexdigest()

    def __repr__(self) -> str:
        return (f"Polyhedron(name={self.name!r}, faces={len(self._faces)}, mean_radius={self.mean_radius:.6g}, "
                f"density={self.density:.6g}, {self._spin_repr()}, field={self.field!r})")

    # --- Body -----------------------------------------------------------------------------------
    @property
    def volume(self) -> float:
        return self._volume

    @property
    def bounding_radius(self) -> float:
        return self._bounding_radius

    @property
    def center_of_mass(self) -> np.ndarray:
        """Centre of mass (m) in the body frame (the origin unless ``center=False``)."""
        return np.asarray(self.to_trimesh().center_mass)

    @property
    def inertia_tensor(self) -> np.ndarray:
        """Inertia tensor (kg m^2) about the centre of mass, body-frame axes."""
        return np.asarray(self.to_trimesh().moment_inertia) * self.density

    def _make_kernel_model(self) -> _k.KernelModel:
        poly = self._arrays
        if self._field_grid is not None:
            poly = self._field_grid.attach(poly)
        return _k.KernelModel(kind=_k.KIND_POLYHEDRON, gm=self.gm, omega=self.omega, semi_axes=np.zeros(3),
                              poly=poly, bounding_radius=self.bounding_radius)

    def direct_field(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(potential (N,), acceleration (N, 3)) from the exact Werner-Scheeres sum, whatever ``field`` is."""
        p, single = self._points(points)
        out = np.empty((len(p), 4))
        run_chunked(lambda lo, hi: _direct_many(self._arrays, p, out, lo, hi), len(p), chunk=256)
        if single:
            return out[0, 0], out[0, 1:]
        return out[:, 0], out[:, 1:]

    def laplacian(self, points) -> np.ndarray:
        """Laplacian of U (1/s^2): -4 pi G rho inside, 0 outside (the solid-angle sum)."""
        p, single = self._points(points)
        out = np.empty(len(p))
        run_chunked(lambda lo, hi: _laplacian_many(self._arrays, p, out, lo, hi), len(p), chunk=256)
        return out[0] if single else out

    def winding_number(self, points) -> np.ndarray:
        """Generalised winding number sum_f w_f / 4 pi: 1 inside, 0 outside, 1/2 on a face."""
        return -self.laplacian(points) / (4.0 * math.pi * G * self.density)

    def surface_point(self, lat_deg, lon_deg) -> tuple[np.ndarray, np.ndarray]:
        """Outermost crossing of the ray from the origin at planetocentric lat/lon (deg), and its facet normal."""
        d = direction_of(lat_deg, lon_deg)
        dd = np.ascontiguousarray(d.reshape(-1, 3))
        pts = np.empty_like(dd)
        nrm = np.empty_like(dd)
        run_chunked(lambda lo, hi: _rays_many(self._arrays, dd, pts, nrm, lo, hi), len(dd), chunk=256)
        if not np.all(np.isfinite(pts)):
            raise ValueError("some rays from the origin miss the mesh; is the origin outside the body?")
        return pts.reshape(d.shape), nrm.reshape(d.shape)


def _grid_spec(options: dict | None):
    """A FieldGridSpec from the ``grid`` options; ValueError naming an unknown option or a value of the wrong kind
    (its ranges are checked by ``FieldGridSpec.resolved``)."""
    if options is None:
        options = {}
    if not isinstance(options, dict):
        raise ValueError(f"grid must be a dict of FieldGridSpec options or None, got {options!r}")
    known = [f.name for f in dataclasses.fields(FieldGridSpec)]
    unknown = sorted(set(options) - set(known), key=str)
    if unknown:
        raise ValueError(f"grid: unknown option(s) {unknown}; FieldGridSpec takes {known}")
    for key, val in options.items():
        if key == "cache":
            as_flag(val, "grid['cache']")
        elif key == "verify_points":
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)):
                raise ValueError(f"grid['verify_points'] must be an integer >= 0, got {val!r}")
        elif val is not None or key == "far_growth":
            as_real(val, f"grid[{key!r}]")
    return FieldGridSpec(**options)


def _signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    return float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0)


@njit(cache=True, nogil=True)
def _direct_many(p, pts, out, lo, hi):
    for i in range(lo, hi):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = direct_field(p, pts[i, 0], pts[i, 1], pts[i, 2])


@njit(cache=True, nogil=True)
def _laplacian_many(p, pts, out, lo, hi):
    for i in range(lo, hi):
        out[i] = direct_laplacian(p, pts[i, 0], pts[i, 1], pts[i, 2])


@njit(cache=True, nogil=True)
def _rays_many(p, d, pts, nrm, lo, hi):
    for i in range(lo, hi):
        t, f = ray_outermost(p, 0.0, 0.0, 0.0, d[i, 0], d[i, 1], d[i, 2])
        if f < 0:
            for k in range(3):
                pts[i, k] = np.nan
                nrm[i, k] = np.nan
            continue
        for k in range(3):
            pts[i, k] = t * d[i, k]
            nrm[i, k] = p.face_normals[f, k]
