"""Precomputed near-body gravity of a polyhedron: nested lattices, tricubic Hermite, exact near terms.

A marker spends up to an hour within ~100 m of the surface, and the direct Werner-Scheeres sum
costs O(faces) per call. This module tabulates the field around the body once and caches it to
disk, keyed by the mesh's hash and the grid options (not the density: values are per unit G rho).

* Level k is a lattice of spacing h_k = h_0 2^k, nested: its planes are planes of every finer level.
  Level 0 covers a band from ``inner_depth`` below the surface up to where level 1 takes over;
  level k >= 1 holds only cells at least m_k = ``far_margin`` h_k (h_k / h_0)^``far_growth`` clear
  of the surface (an interpolant's error grows with h_k / clearance and, at a given ratio, with h_k:
  the defaults keep every level near 5e-5 or below). A cell inside an active cell of a coarser level
  is left to that level, so the levels meet along the coarser cells' faces, each serves as close
  to the surface as its accuracy allows, and a falling marker crosses few cells (each crossing ends
  an integration step, see below). Every point up to ``max_height`` above the surface lies in one
  active cell; anything else (deep inside, far away) uses the direct sum.
* In a cell the potential is the tricubic Hermite interpolant of U, U_x, U_y, U_z, U_xy, U_xz,
  U_yz and U_xyz at its 8 corners (exact values from the analytic sums); the acceleration is that
  interpolant's exact gradient, so within a cell the field is conservative.
* Near the surface the field has edge and vertex singularities that no polynomial follows. In a
  level-0 cell that reaches within ``near_clearance`` of the surface (default 1.5 h_0; above that the
  plain interpolant errs by ~3e-5 at most) and whose centre has faces within ``near_radius``, those
  faces and those of their edges
  that pass within ``near_radius`` (an edge term is singular only on its own segment) are
  summed exactly at run time, and only the rest - smooth in the cell - is interpolated: the cell's
  corner data are the full values minus the exact derivatives of its near terms
  (:func:`tmgym.bodies._polyhedron_node_data.face_jet8` / ``edge_jet8``). The cut through the
  surface at the edge of the near patch leaves the interpolated remainder an error of about
  0.2 h^3 / near_radius^2 (per unit G rho), which sets the defaults. Just below a facet the near
  terms give the exterior field continued through it (see ``near_terms``): no jump of the Hessian
  at the surface, so a step that crosses it is not rejected for it (the exact fields then take
  ~2/3 of the steps they took with the interior field there).
* The same near lists make the surface function cheap: the signed distance, exact within
  ``sd_cap`` = near_radius - h_0 sqrt(3)/2 of the surface and clamped to +-sd_cap beyond. Each
  list is sorted by distance from the cell centre with a lower bound per entry, so a search
  stops after the first few faces.
* Within a cell the field is smooth; at a cell face it jumps by the difference of two interpolation
  errors. The integrator therefore evaluates every stage of a step on one cell (``grid_field_on``,
  up to ``PIECE_MARGIN`` of a cell outside it; :func:`measure_error` checks that error too) and
  ends the step where its predicted path leaves that cell (``grid_step_piece``): a step whose
  stages straddle a jump is rejected, several times over, until it fits in one cell.
* ``near_radius = 0`` gives the *smooth* field: no exact terms, and every cell interpolates the
  same node data, so the field is continuous from cell to cell (an adaptive integrator takes about
  half the steps). Below the surface the nodes hold the exterior field continued through the
  nearest facet f, U_in + 2 pi G rho d_f^2 (d_f the depth below f's plane): harmonic, and joined to
  the outside without the jump of the Hessian that the interior field has there, like the
  ellipsoid's analytic continuation. Only the exterior, where a marker flies, is physical.
  What no polynomial follows then is the logarithmic edge singularity: within a metre of sharp
  edges the error reaches ~6e-3 (median ~1e-4 there, ~1e-5 ten metres up).

The build measures the largest error against the direct formula at random points where a marker
can be (:func:`measure_error`, stored in ``FieldGrid.errors``); docs/benchmarks.md records it for
the real shape model.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
from numba import njit

from .._parallel import run_chunked
from ._polyhedron_arrays import PolyhedronArrays, empty_polyhedron_arrays
from ._polyhedron_direct import face_under
from ._polyhedron_grid import PIECE_MARGIN, face_edge_owners, grid_cell, grid_field, grid_field_on, grid_piece
from ._polyhedron_node_data import add_continuation, edge_jet8, face_jet8, full_field8
from ._polyhedron_spatial import faces_within, nearest_facet, pseudo_normal, signed_distance

FORMAT_VERSION = 7
#: the PolyhedronArrays fields a grid provides
_GRID_FIELDS = ("cell_sign", "grid_origin", "grid_h", "grid_dims", "grid_cell_offset", "grid_cell_slot", "cell_corners",
                "node_data", "cell_face_ptr", "cell_faces", "cell_face_reach", "cell_edge_ptr", "cell_edges")
_SQRT3_2 = math.sqrt(3.0) / 2.0
#: lattice origins sit this fraction of a cell off the mesh's box: an irrational shift keeps lattice planes off
#: axis-aligned facets
LATTICE_SHIFT = 0.1234567


class GridBody(Protocol):
    """What a build needs of a body: a :class:`tmgym.bodies.Polyhedron`, described here rather than imported, so
    that this module and the body's do not import each other."""

    mean_radius: float
    bounding_radius: float
    mesh_hash: str
    arrays: PolyhedronArrays
    vertices: np.ndarray

    def surface_point(self, lat_deg, lon_deg) -> tuple[np.ndarray, np.ndarray]: ...

    def surface_function(self, points) -> np.ndarray: ...


@dataclass(frozen=True)
class FieldGridSpec:
    """Options of the precomputed field. Lengths in metres; None picks a default from the body.

    spacing: level-0 lattice spacing h_0 (default mean_radius / 64). near_radius: faces this close
    to a level-0 cell centre are summed exactly at run time (default 3.2 h_0 sqrt(64 h_0 / R), at least the
    cell half-diagonal: 3.2 h_0 at the default spacing, 4.5 h_0 at R/32). The error goes as h_0^3 / near_radius^2,
    so the default keeps it near 1e-4 at any spacing: measured 7.2e-5 (R/64) and 9.0e-5 (R/32 with 4.7 h_0) at
    20,000 random flight points; spacing = R/32 takes half the memory and ~3x the time per trajectory
    (docs/benchmarks.md).
    0 selects the *smooth* field instead: no exact terms, one interpolant shared by neighbouring
    cells and continued smoothly below the surface — faster per call and with fewer
    integration steps, but off by up to ~3e-3 (R/64; ~5e-3 at R/32) within a metre of sharp mesh edges.
    distance_cap: with near_radius = 0, the surface function is the exact signed distance up to this
    far from the surface and clamped beyond (default 3 h_0); with exact near terms it is set to
    near_radius - h_0 sqrt(3)/2 and may not be given. The grid never uses more than the clearance
    of level 1.
    inner_depth: how far below the
    surface level 0 reaches (default h_0 / 4). near_clearance: level-0 cells whose every point is this far
    above the surface interpolate the full field, without near terms (default 1.5 h_0). far_margin,
    far_growth: clearance of the coarser levels from the surface, far_margin h_k (h_k / h_0)^far_growth
    (default far_growth 1 and far_margin 0.7 (64 h_0 / R)^far_growth, at least 2^-far_growth: the same clearance
    for cells of a given size at any h_0, 46 m for cells of R/16 and 185 m for cells of R/8 at R = 265 m).
    max_height: how far above the surface the grid reaches (default 1.2 mean radii); beyond it the direct sum is used.
    verify_points: random points at which the build measures its error. cache: read and write the
    disk cache (``$TMGYM_CACHE_DIR`` or ``~/.cache/tmgym``).
    """

    spacing: float | None = None
    near_radius: float | None = None
    distance_cap: float | None = None
    inner_depth: float | None = None
    near_clearance: float | None = None
    far_margin: float | None = None
    far_growth: float = 1.0
    max_height: float | None = None
    verify_points: int = 4000
    cache: bool = True

    def resolved(self, body: GridBody) -> "FieldGridSpec":
        """The spec with every default filled in and every value checked (ValueError names the option)."""
        h_default = body.mean_radius / 64.0
        h0 = h_default if self.spacing is None else _positive(self.spacing, "spacing")
        coarseness = h0 / h_default  # the measured defaults below hold at h_default and scale from there
        rn = max(3.2 * h0 * math.sqrt(coarseness), _SQRT3_2 * h0) if self.near_radius is None \
            else float(self.near_radius)
        if not (math.isfinite(rn) and (rn == 0.0 or rn >= _SQRT3_2 * h0)):
            raise ValueError(f"near_radius must be 0 (smooth field) or at least the cell half-diagonal "
                             f"{_SQRT3_2 * h0:.4g} m, got {self.near_radius!r}")
        if rn > 0.0 and self.distance_cap is not None and self.distance_cap != rn - _SQRT3_2 * h0:  # resolved twice
            raise ValueError("distance_cap applies to the smooth field (near_radius=0) only; with exact near terms "
                             f"the surface function is exact up to near_radius - {_SQRT3_2 * h0:.4g} m (the cell "
                             f"half-diagonal), got distance_cap={self.distance_cap!r}")
        if rn > 0.0:
            cap = rn - _SQRT3_2 * h0
        else:
            cap = 3.0 * h0 if self.distance_cap is None else _positive(self.distance_cap, "distance_cap")
        din = 0.25 * h0 if self.inner_depth is None else _positive(self.inner_depth, "inner_depth")
        top = 1.2 * body.mean_radius if self.max_height is None else _positive(self.max_height, "max_height")
        if not (math.isfinite(self.far_growth) and 0.0 <= self.far_growth <= 1.0):
            raise ValueError(f"far_growth must lie in [0, 1], got {self.far_growth!r}")
        fm = max(0.7 * coarseness**self.far_growth, 2.0**-self.far_growth) if self.far_margin is None \
            else float(self.far_margin)
        if not (math.isfinite(fm) and fm * 2.0**self.far_growth >= 1.0):
            raise ValueError(f"far_margin must be a number >= 2**-far_growth = {2.0 ** -self.far_growth:.3g} (level 1 "
                             f"at least one of its cells clear of the surface), got {self.far_margin!r}")
        nc = 1.5 * h0 if self.near_clearance is None else float(self.near_clearance)
        if not (math.isfinite(nc) and nc >= 0.0):
            raise ValueError(f"near_clearance must be a number >= 0 (m), got {self.near_clearance!r}")
        if not (isinstance(self.verify_points, int) and self.verify_points >= 0):
            raise ValueError(f"verify_points must be an integer >= 0, got {self.verify_points!r}")
        if h0 > body.bounding_radius:
            raise ValueError(f"spacing must be below the bounding radius {body.bounding_radius:.6g} m, got {h0!r}")
        return FieldGridSpec(spacing=h0, near_radius=rn, distance_cap=cap, inner_depth=din, far_margin=fm,
                             far_growth=float(self.far_growth), max_height=top, verify_points=self.verify_points,
                             cache=self.cache, near_clearance=nc)


def _positive(v, name: str) -> float:
    x = float(v)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"{name} must be a finite number > 0 (m), got {v!r}")
    return x


@dataclass
class FieldGrid:
    """The tabulated field of one mesh (per unit G rho, so any density can use it) and its measured error."""

    spec: FieldGridSpec
    mesh_hash: str
    arrays: dict[str, np.ndarray]
    errors: dict[str, float] = field(default_factory=dict)
    build_seconds: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)

    def attach(self, poly: PolyhedronArrays) -> PolyhedronArrays:
        """``poly`` with this field switched on."""
        arrays = {k: v for k, v in self.arrays.items() if k != "sd_cap"}
        bound = float(np.linalg.norm(poly.vertices, axis=1).max())
        owns = face_edge_owners(arrays["cell_face_ptr"], arrays["cell_faces"], arrays["cell_edge_ptr"],
                                arrays["cell_edges"], poly.face_edges, poly.edges.shape[0])
        return poly._replace(grid_on=1, sd_cap=float(self.arrays["sd_cap"]), grid_bound=bound, cell_face_owns=owns,
                             **arrays)

    @property
    def n_cells(self) -> int:
        return int(self.arrays["cell_corners"].shape[0])

    @property
    def n_near_cells(self) -> int:
        """Cells whose nearby faces and edges are summed exactly (none in the smooth field)."""
        ptr = self.arrays["cell_edge_ptr"]
        return int(np.count_nonzero(np.diff(ptr)))

    @property
    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in self.arrays.values()))

    def summary(self) -> str:
        h = self.arrays["grid_h"]
        return (f"FieldGrid({len(h)} levels, h0={h[0]:.4g} m, {self.n_cells} cells ({self.n_near_cells} with exact "
                f"near terms), {self.nbytes / 2**20:.1f} MiB, max rel. error |g| {self.errors.get('g_rel_max', float('nan')):.2e}, "
                f"U {self.errors.get('u_rel_max', float('nan')):.2e}, built in {self.build_seconds:.1f} s)")


# ---------------------------------------------------------------------------------------------
# cache
# ---------------------------------------------------------------------------------------------


def cache_dir() -> Path:
    """Where field grids are cached: ``$TMGYM_CACHE_DIR`` or ``~/.cache/tmgym``, subfolder ``field``."""
    root = os.environ.get("TMGYM_CACHE_DIR")
    base = Path(root) if root else Path.home() / ".cache" / "tmgym"
    return base / "field"


def cache_key(mesh_hash: str, spec: FieldGridSpec) -> str:
    """Hash of the mesh, the resolved options that shape the grid, and the format version."""
    d = asdict(spec)
    d.pop("cache")
    d.pop("verify_points")
    payload = json.dumps({"mesh": mesh_hash, "spec": d, "version": FORMAT_VERSION}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:32]


def load_or_build(body: GridBody, spec: FieldGridSpec | None = None) -> FieldGrid:
    """The body's field grid from the disk cache, or built (and cached) if absent."""
    spec = (spec or FieldGridSpec()).resolved(body)
    key = cache_key(body.mesh_hash, spec)
    path = cache_dir() / f"{key}.npz"
    if spec.cache and path.is_file():
        grid = _load(path, spec, body.mesh_hash)
        if grid is not None:
            return grid
    grid = build_field_grid(body, spec)
    if spec.cache:
        _save(path, grid)
    return grid


def _save(path: Path, grid: FieldGrid) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp.npz")
    meta = json.dumps({"mesh": grid.mesh_hash, "errors": grid.errors, "build_seconds": grid.build_seconds,
                       "version": FORMAT_VERSION})
    np.savez(tmp, __meta__=np.array(meta), **grid.arrays)
    os.replace(tmp, path)


def _load(path: Path, spec: FieldGridSpec, mesh_hash: str) -> FieldGrid | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["__meta__"]))
            arrays = {k: z[k] for k in z.files if k != "__meta__"}
    except (OSError, ValueError, KeyError):
        return None
    if meta.get("mesh") != mesh_hash or meta.get("version") != FORMAT_VERSION:
        return None
    ref = empty_polyhedron_arrays()
    if set(arrays) != set(_GRID_FIELDS) | {"sd_cap"}:
        return None
    for k, a in arrays.items():
        if k == "sd_cap":
            continue
        want = getattr(ref, k)
        if a.dtype != want.dtype or a.ndim != want.ndim:
            return None
    return FieldGrid(spec=spec, mesh_hash=mesh_hash, arrays=arrays, errors=meta.get("errors", {}),
                     build_seconds=meta.get("build_seconds", 0.0))


# ---------------------------------------------------------------------------------------------
# build
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LevelSpec:
    """One lattice: spacing h (m); cells whose centre's signed distance s satisfies lo <= s -+ hd <= hi are active
    (hd the half-diagonal; level 0 takes lo - hd <= s <= hi + hd, the others lo <= s - hd <= hi)."""

    h: float
    lo: float
    hi: float


def plan_levels(body: GridBody, spec: FieldGridSpec) -> list[LevelSpec]:
    """The lattices for ``spec`` (resolved): level 0 across the surface, coarser ones clear of it."""
    h0 = spec.spacing
    levels: list[LevelSpec] = []
    k = 0
    while True:
        h = h0 * 2.0**k
        lo = -spec.inner_depth if k == 0 else _margin(spec, h)
        nxt = _margin(spec, 2.0 * h) + math.sqrt(3.0) * 2.0 * h
        hi = min(nxt, spec.max_height)
        levels.append(LevelSpec(h=h, lo=lo, hi=hi))
        if hi >= spec.max_height:
            return levels
        k += 1


def _margin(spec: FieldGridSpec, h: float) -> float:
    """Clearance (m) from the surface a level of spacing h needs: spec.far_margin * h * (h / h0)^far_growth."""
    return spec.far_margin * h * (h / spec.spacing) ** spec.far_growth


def build_field_grid(body: GridBody, spec: FieldGridSpec | None = None,
                     levels: list[LevelSpec] | None = None) -> FieldGrid:
    """Tabulate the field of ``body`` (see the module docstring) and measure its error."""
    t0 = time.perf_counter()
    spec = (spec or FieldGridSpec()).resolved(body)
    levels = plan_levels(body, spec) if levels is None else levels
    p = body.arrays._replace(g_rho=1.0)
    lo_box = body.vertices.min(axis=0)
    hi_box = body.vertices.max(axis=0)
    lattices = []
    origin0 = lo_box - (max(levels[0].hi, 0.0) + 2.0 * levels[0].h) - LATTICE_SHIFT * levels[0].h
    shift = 0  # level k's origin is origin0 - shift * h_k: its planes are planes of every finer level
    for k, lv in enumerate(levels):
        h = lv.h
        pad = max(lv.hi, 0.0) + 2.0 * h
        if k > 0:
            shift = max(int(math.ceil(np.max(origin0 - (lo_box - pad)) / h)), (shift + 1) // 2)
        origin = origin0 - shift * h
        dims = np.ceil((hi_box + pad - origin) / h).astype(np.int64)
        centres = _cell_centres(origin, h, dims)
        sd = _signed_distances(p, centres)
        hd = _SQRT3_2 * h
        if k == 0:
            active = (sd >= lv.lo - hd) & (sd <= lv.hi + hd)
        else:
            active = (sd - hd >= lv.lo) & (sd - hd <= lv.hi)
        lattices.append([origin, h, dims, active, centres, sd, shift])
    _leave_to_coarser(lattices)
    lattices = [(o, h, d, a, c, sd[a]) for o, h, d, a, c, sd, _ in lattices]

    # active cells -> slots; corners -> node rows per level
    slot_arrays = []
    cell_corners = []
    node_pos = []
    n_cells = 0
    n_nodes = 0
    cent_of_cell = []
    for lev, (origin, h, dims, active, centres, _) in enumerate(lattices):
        nx, ny, nz = (int(d) for d in dims)
        slot = np.full(nx * ny * nz, -1, dtype=np.int32)
        ids = np.flatnonzero(active)
        slot[ids] = np.arange(n_cells, n_cells + len(ids), dtype=np.int32)
        slot_arrays.append(slot)
        ix = ids % nx
        iy = (ids // nx) % ny
        iz = ids // (nx * ny)
        corner_nodes = np.empty((len(ids), 8), dtype=np.int64)
        for c in range(8):
            a, b, cc = c & 1, (c >> 1) & 1, (c >> 2) & 1
            corner_nodes[:, c] = ((iz + cc) * (ny + 1) + (iy + b)) * (nx + 1) + (ix + a)
        uniq, inv = np.unique(corner_nodes.ravel(), return_inverse=True)
        cell_corners.append((inv.reshape(-1, 8) + n_nodes).astype(np.int32))
        jx = uniq % (nx + 1)
        jy = (uniq // (nx + 1)) % (ny + 1)
        jz = uniq // ((nx + 1) * (ny + 1))
        node_pos.append(origin + h * np.stack([jx, jy, jz], axis=1))
        n_cells += len(ids)
        n_nodes += len(uniq)
        cent_of_cell.append(centres[ids])
    corners = np.concatenate(cell_corners)
    nodes = np.ascontiguousarray(np.concatenate(node_pos))
    t_nodes = time.perf_counter()
    node_data = _full_at(p, nodes)
    t_nodes = time.perf_counter() - t_nodes

    sd_cent = np.concatenate([lt[5] for lt in lattices])
    hd_cell = np.concatenate([np.full(np.count_nonzero(lt[3]), _SQRT3_2 * lt[1]) for lt in lattices])
    cent = np.ascontiguousarray(np.concatenate(cent_of_cell))
    level0 = np.arange(n_cells) < len(lattices[0][5])
    t_near = time.perf_counter()
    n_inside = 0
    cap = min([spec.distance_cap] + [lv.lo for lv in levels[1:]])
    if spec.near_radius > 0.0:
        # exact near terms: faces within near_radius of a level-0 cell centre, and all their edges
        want = np.flatnonzero(level0)
        radius = np.full(len(want), spec.near_radius)
    else:
        # smooth: below the surface, the continuation of the exterior field (see the module docstring); the
        # lists only serve the surface function: the faces that can be nearest to a point of the cell
        n_inside = _continue_inside(p, nodes, node_data)
        want = np.flatnonzero(np.abs(sd_cent) - hd_cell <= cap)
        radius = np.minimum(np.abs(sd_cent[want]) + 2.0 * hd_cell[want], cap + hd_cell[want])
    face_ptr_w, faces_near, face_dist = _faces_near(p, np.ascontiguousarray(cent[want]), radius)
    reach = np.empty(len(faces_near))
    _sort_lists(hd_cell[want], face_ptr_w, faces_near, face_dist, reach)
    counts = np.zeros(n_cells, dtype=np.int64)
    counts[want] = np.diff(face_ptr_w)
    face_ptr = np.zeros(n_cells + 1, dtype=np.int64)
    face_ptr[1:] = np.cumsum(counts)
    faces_near = faces_near.astype(np.int32)
    edge_ptr = np.zeros(n_cells + 1, dtype=np.int64)
    edges_near = np.zeros(0, dtype=np.int32)
    if spec.near_radius > 0.0:
        edge_counts = np.zeros(n_cells, dtype=np.int64)
        edge_lists = []
        near_cells = np.flatnonzero((counts > 0) & (sd_cent - hd_cell < spec.near_clearance))
        for c in near_cells:
            el = _near_edges(p, cent[c], p.face_edges[faces_near[face_ptr[c]:face_ptr[c + 1]]].ravel(),
                             spec.near_radius)
            edge_lists.append(el)
            edge_counts[c] = len(el)
        edge_ptr[1:] = np.cumsum(edge_counts)
        if edge_lists:
            edges_near = np.concatenate(edge_lists).astype(np.int32)
        # private corner rows for near cells: full values minus the exact near-term jets
        if len(near_cells):
            priv = np.empty((len(near_cells) * 8, 8))
            _near_corner_data(p, near_cells, corners, nodes, node_data, face_ptr, faces_near, edge_ptr, edges_near,
                              priv)
            corners[near_cells] = np.arange(n_nodes, n_nodes + len(priv), dtype=np.int32).reshape(-1, 8)
            node_data = np.concatenate([node_data, priv])
    t_near = time.perf_counter() - t_near
    cell_sign = np.where(sd_cent >= 0.0, 1, -1).astype(np.int8)
    cell_sign[np.abs(sd_cent) <= hd_cell] = 0  # the cell may straddle the surface
    arrays = dict(
        sd_cap=np.array(cap),
        cell_sign=cell_sign,
        grid_origin=np.ascontiguousarray(np.array([lt[0] for lt in lattices], dtype=np.float64)),
        grid_h=np.array([lt[1] for lt in lattices], dtype=np.float64),
        grid_dims=np.ascontiguousarray(np.array([lt[2] for lt in lattices], dtype=np.int64)),
        grid_cell_offset=np.cumsum([0] + [len(s) for s in slot_arrays[:-1]]).astype(np.int64),
        grid_cell_slot=np.concatenate(slot_arrays),
        cell_corners=np.ascontiguousarray(corners, dtype=np.int32),
        node_data=np.ascontiguousarray(node_data, dtype=np.float32),
        cell_face_ptr=face_ptr,
        cell_faces=faces_near,
        cell_face_reach=reach,
        cell_edge_ptr=edge_ptr,
        cell_edges=edges_near,
    )
    grid = FieldGrid(spec=spec, mesh_hash=body.mesh_hash, arrays=arrays)
    grid.timings = {"nodes": t_nodes, "near": t_near, "n_nodes": float(n_nodes), "n_inside_nodes": float(n_inside)}
    if spec.verify_points:
        grid.errors = measure_error(body, grid, spec.verify_points)
    grid.build_seconds = time.perf_counter() - t0
    return grid


def _leave_to_coarser(lattices: list[list]) -> None:
    """Deactivate (in place) every cell that lies inside an active cell of a coarser level, or inside one that a
    still coarser level holds, so that each point is served by the coarsest level that may serve it and the levels
    meet along the coarser cells' faces. ``lattices`` rows: origin, h, dims, active, centres, sd, shift (the
    nested origin's offset, in cells of that level)."""
    covered = None  # cells of the current level that coarser levels hold
    for k in range(len(lattices) - 1, -1, -1):
        dims, active, shift = lattices[k][2], lattices[k][3], lattices[k][6]
        region = active if covered is None else active | covered
        if covered is not None:
            lattices[k][3] = active & ~covered
        if k == 0:
            return
        fine_dims, fine_shift = lattices[k - 1][2], lattices[k - 1][6]
        off = 2 * shift - fine_shift  # (finer origin - this origin) / finer spacing
        nx, ny, nz = (int(d) for d in fine_dims)
        ids = np.arange(nx * ny * nz)
        px = (ids % nx + off) // 2
        py = ((ids // nx) % ny + off) // 2
        pz = (ids // (nx * ny) + off) // 2
        inside = (px < dims[0]) & (py < dims[1]) & (pz < dims[2])
        covered = np.zeros(nx * ny * nz, dtype=bool)
        covered[inside] = region[(pz[inside] * dims[1] + py[inside]) * dims[0] + px[inside]]


def _near_edges(p, centre: np.ndarray, candidates: np.ndarray, radius: float) -> np.ndarray:
    """The edges among ``candidates`` (the near faces' edges) whose segment passes within ``radius`` of the cell
    centre, and at least the nearest one: it marks the cell as one with near terms.

    An edge term is singular only on its own segment, so a near face's edge beyond the near radius is as smooth
    in the cell as the far faces' edges are, and stays in the interpolated remainder."""
    el = np.unique(candidates)
    a = p.vertices[p.edges[el, 0]]
    ab = p.vertices[p.edges[el, 1]] - a
    q = centre - a
    t = np.clip(np.einsum("ij,ij->i", q, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    d = np.linalg.norm(q - t[:, None] * ab, axis=1)
    keep = d <= radius
    keep[np.argmin(d)] = True
    return el[keep]


def sample_flight_points(body: GridBody, n: int, max_height: float, inner_depth: float,
                         seed: int = 12345) -> np.ndarray:
    """Random points where a marker (or a trial step) can be: above random surface points at log-uniform
    heights from 1 mm to ``max_height``, and a share just below the surface down to ``inner_depth``."""
    rng = np.random.default_rng(seed)
    from .sites import fibonacci_directions  # noqa: PLC0415

    d = fibonacci_directions(max(n, 1))[rng.permutation(max(n, 1))[:n]]
    d = d + rng.normal(scale=0.05, size=d.shape)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    lat = np.degrees(np.arcsin(np.clip(d[:, 2], -1, 1)))
    lon = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    pts, nrm = body.surface_point(lat, lon)
    heights = np.exp(rng.uniform(math.log(1e-3), math.log(max_height), size=n))
    below = rng.random(n) < 0.15
    heights[below] = -rng.uniform(0.0, inner_depth, size=int(below.sum()))
    # move along random directions off the normal too, so edges and vertices are approached
    jitter = rng.normal(size=(n, 3))
    jitter -= np.einsum("ij,ij->i", jitter, nrm)[:, None] * nrm
    jitter *= (0.5 * np.abs(heights))[:, None]
    return np.ascontiguousarray(pts + nrm * heights[:, None] + jitter)


CONTINUATIONS = ("nearest", "under")


def exterior_field(body: GridBody, points: np.ndarray,
                   through: str = "nearest") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(U, g, continued) of the exterior field, exact: the direct sum outside the body, and below the surface its
    continuation through one facet, which the precomputed fields stand for there: ``"nearest"``, the nearest
    facet (the smooth field's nodes), or ``"under"``, the facet the point lies just below
    (:func:`._polyhedron_direct.face_under`; the exact near terms). ``continued`` flags the points continued."""
    if through not in CONTINUATIONS:
        raise ValueError(f"through must be one of {CONTINUATIONS}, got {through!r}")
    pts = np.ascontiguousarray(points, dtype=np.float64)
    p = body.arrays._replace(g_rho=1.0)
    data = _full_at(p, pts)
    flags = np.zeros(len(pts), dtype=np.int8)
    under = through == "under"
    run_chunked(lambda lo, hi: _continue_fill(p, pts, data, flags, lo, hi, under), len(pts), chunk=1024)
    k = body.arrays.g_rho
    return k * data[:, 0], k * np.ascontiguousarray(data[:, 1:4]), flags.astype(bool)


def measure_error(body: GridBody, grid: FieldGrid, n: int, points: np.ndarray | None = None) -> dict[str, float]:
    """Largest relative errors of |g| (|g_grid - g| / |g|) and of U against the field the grid stands for (the
    direct sum outside; below the surface its continuation, :func:`exterior_field`), over covered points: all of
    them (``g_rel_max``), those outside the body where a marker flies (``g_rel_max_outside``) and those below
    the surface (``g_rel_max_inside``)."""
    spec = grid.spec
    if points is None:
        points = sample_flight_points(body, n, spec.max_height, spec.inner_depth)
    p_grid = grid.attach(body.arrays)
    u_g, g_g, covered = _grid_many(p_grid, points)
    if spec.near_radius > 0.0:  # exact near terms: the true field inside, continued just below a facet
        u_d, g_d, _ = exterior_field(body, points, through="under")
        inside = body.surface_function(points) < 0.0
    else:
        u_d, g_d, inside = exterior_field(body, points)
    cov = covered.astype(bool)
    if not cov.any():
        return {"g_rel_max": float("nan"), "u_rel_max": float("nan"), "covered_fraction": 0.0, "points": float(n)}
    g_err = np.linalg.norm(g_g - g_d, axis=1) / np.linalg.norm(g_d, axis=1)
    # the integrator evaluates a step's stages on the cell of its start, up to PIECE_MARGIN of that cell outside it
    rng = np.random.default_rng(4321)
    shifts = rng.uniform(-1.0, 1.0, points.shape)
    g_n = _grid_on_neighbour(p_grid, np.ascontiguousarray(points), shifts)
    n_err = np.linalg.norm(g_n - g_d, axis=1) / np.linalg.norm(g_d, axis=1)
    u_err = np.abs(u_g - u_d) / np.abs(u_d)
    out_ = cov & ~inside
    in_ = cov & inside
    return {"g_rel_max": float(g_err[cov].max()), "g_rel_median": float(np.median(g_err[cov])),
            "g_rel_max_outside": float(g_err[out_].max(initial=0.0)),
            "g_rel_max_inside": float(g_err[in_].max(initial=0.0)),
            "g_rel_max_outside_neighbour": float(n_err[out_].max(initial=0.0)),
            "u_rel_max": float(u_err[cov].max()), "covered_fraction": float(cov.mean()), "points": float(len(points))}


def _grid_many(p, points):
    n = len(points)
    out = np.empty((n, 5))
    run_chunked(lambda lo, hi: _grid_fill(p, points, out, lo, hi), n, chunk=512)
    return out[:, 1], np.ascontiguousarray(out[:, 2:5]), out[:, 0]


@njit(cache=True, nogil=True)
def _grid_fill(p, pts, out, lo, hi):
    for i in range(lo, hi):
        ok, u, gx, gy, gz = grid_field(p, pts[i, 0], pts[i, 1], pts[i, 2])
        out[i, 0] = 1.0 if ok else 0.0
        out[i, 1] = u
        out[i, 2] = gx
        out[i, 3] = gy
        out[i, 4] = gz


def _grid_on_neighbour(p, points: np.ndarray, shifts: np.ndarray) -> np.ndarray:
    """g (per the grid) at ``points``, each evaluated on the piece holding the point moved by ``shifts`` (in
    [-1, 1] per axis) times PIECE_MARGIN times the spacing of the point's own level."""
    out = np.empty((len(points), 3))
    run_chunked(lambda lo, hi: _grid_on_fill(p, points, shifts, out, lo, hi), len(points), chunk=512)
    return out


@njit(cache=True, nogil=True)
def _grid_on_fill(p, pts, shifts, out, lo, hi):
    for i in range(lo, hi):
        _, lev, _, _, _ = grid_cell(p, pts[i, 0], pts[i, 1], pts[i, 2])
        d = PIECE_MARGIN * p.grid_h[max(lev, 0)]
        piece = grid_piece(p, pts[i, 0] + d * shifts[i, 0], pts[i, 1] + d * shifts[i, 1],
                           pts[i, 2] + d * shifts[i, 2])
        _, _, gx, gy, gz = grid_field_on(p, piece, pts[i, 0], pts[i, 1], pts[i, 2])
        out[i, 0] = gx
        out[i, 1] = gy
        out[i, 2] = gz


def _cell_centres(origin: np.ndarray, h: float, dims: np.ndarray) -> np.ndarray:
    nx, ny, nz = (int(d) for d in dims)
    ids = np.arange(nx * ny * nz)
    ix = ids % nx
    iy = (ids // nx) % ny
    iz = ids // (nx * ny)
    return np.ascontiguousarray(origin + h * (np.stack([ix, iy, iz], axis=1) + 0.5))


def _signed_distances(p, pts: np.ndarray) -> np.ndarray:
    out = np.empty(len(pts))
    run_chunked(lambda lo, hi: _sd_fill(p, pts, out, lo, hi), len(pts), chunk=4096)
    return out


@njit(cache=True, nogil=True)
def _sd_fill(p, pts, out, lo, hi):
    for i in range(lo, hi):
        out[i] = signed_distance(p, pts[i, 0], pts[i, 1], pts[i, 2])


def _full_at(p, nodes: np.ndarray) -> np.ndarray:
    out = np.empty((len(nodes), 8))
    run_chunked(lambda lo, hi: _full_fill(p, nodes, out, lo, hi), len(nodes), chunk=256)
    return out


@njit(cache=True, nogil=True)
def _full_fill(p, nodes, out, lo, hi):
    for i in range(lo, hi):
        full_field8(p, nodes[i, 0], nodes[i, 1], nodes[i, 2], out[i])


def _faces_near(p, centres: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR lists of the faces within ``radius`` of each centre: (ptr, faces, their distances)."""
    n = len(centres)
    counts = np.zeros(n, dtype=np.int64)
    cap = 64
    buf = np.empty((n, cap), dtype=np.int64)
    dist = np.empty((n, cap))
    while True:
        run_chunked(lambda lo, hi: _near_fill(p, centres, radius, buf, dist, counts, lo, hi), n, chunk=2048)
        if counts.max(initial=0) <= cap:
            break
        cap = int(counts.max())
        buf = np.empty((n, cap), dtype=np.int64)
        dist = np.empty((n, cap))
    ptr = np.zeros(n + 1, dtype=np.int64)
    ptr[1:] = np.cumsum(counts)
    mask = np.arange(cap)[None, :] < counts[:, None]
    return ptr, buf[mask], dist[mask]


@njit(cache=True, nogil=True)
def _near_fill(p, centres, radius, buf, dist, counts, lo, hi):
    for i in range(lo, hi):
        counts[i] = faces_within(p, centres[i, 0], centres[i, 1], centres[i, 2], radius[i], buf[i], dist[i])


@njit(cache=True)
def _sort_lists(half_diagonal, ptr, faces, dist, reach):
    """Order each cell's faces by their distance ``dist`` from the cell centre, and store in ``reach`` a lower
    bound of the distance from any point of the cell to each face (so a search can stop at the first that cannot
    win)."""
    for i in range(half_diagonal.shape[0]):
        a = ptr[i]
        b = ptr[i + 1]
        d = dist[a:b]
        order = np.argsort(d)
        seg = faces[a:b].copy()
        for m in range(b - a):
            faces[a + m] = seg[order[m]]
            reach[a + m] = max(d[order[m]] - half_diagonal[i], 0.0) * (1.0 - 1e-12)


def _near_corner_data(p, near_cells, corners, nodes, node_data, face_ptr, faces, edge_ptr, edges, out):
    run_chunked(lambda lo, hi: _near_corner_fill(p, near_cells, corners, nodes, node_data, face_ptr, faces,
                                                 edge_ptr, edges, out, lo, hi), len(near_cells), chunk=64)


@njit(cache=True, nogil=True)
def _near_corner_fill(p, near_cells, corners, nodes, node_data, face_ptr, faces, edge_ptr, edges, out, lo, hi):
    jet = np.empty(8)
    for m in range(lo, hi):
        c = near_cells[m]
        for k in range(8):
            row = corners[c, k]
            x = nodes[row, 0]
            y = nodes[row, 1]
            z = nodes[row, 2]
            jet[:] = 0.0
            for j in range(edge_ptr[c], edge_ptr[c + 1]):
                edge_jet8(p, edges[j], x, y, z, jet)
            for j in range(face_ptr[c], face_ptr[c + 1]):
                face_jet8(p, faces[j], x, y, z, jet)
            for q in range(8):
                out[8 * m + k, q] = node_data[row, q] - jet[q]


def _continue_inside(p, nodes: np.ndarray, data: np.ndarray) -> int:
    """Replace the data of nodes below the surface by the exterior field's continuation; returns their count."""
    flags = np.zeros(len(nodes), dtype=np.int8)
    run_chunked(lambda lo, hi: _continue_fill(p, nodes, data, flags, lo, hi), len(nodes), chunk=4096)
    return int(flags.sum())


@njit(cache=True, nogil=True)
def _continue_fill(p, nodes, data, flags, lo, hi, under=False):
    """Continue the exterior field at the nodes inside the body, through the nearest facet or (``under``) the
    facet the node lies just below (none if no facet fills more than UNDER_SOLID_ANGLE of the view)."""
    for i in range(lo, hi):
        x = nodes[i, 0]
        y = nodes[i, 1]
        z = nodes[i, 2]
        f, cx, cy, cz, feat, d2 = nearest_facet(p, x, y, z)
        nx, ny, nz = pseudo_normal(p, f, feat)
        if d2 == 0.0 or (x - cx) * nx + (y - cy) * ny + (z - cz) * nz >= 0.0:
            continue  # outside the body the field stays the direct sum
        if under:
            f = face_under(p, x, y, z)
            if f < 0:
                continue
        add_continuation(p, f, x, y, z, data[i])
        flags[i] = 1
