"""Reading shape models and checking that they describe a solid: closed, outward, sane size.

Reads OBJ, PLY, STL and OFF through ``trimesh``, and the plain vertex/facet text tables of PDS
small-body shape models (``v``/``f`` records, or a count line followed by vertex rows and facet
rows, with or without a leading index column, 0- or 1-based). Validation raises
:class:`MeshError` (a ``ValueError``) naming what is wrong; repair happens only when asked.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh

#: Length units a shape file may be declared in, and their size in metres.
UNITS: dict[str, float] = {"m": 1.0, "km": 1000.0}
#: Plausible volume-equivalent radius of a modelled small body (m): Dimorphos (~80 m) to Ceres (~470 km).
#: Outside it the declared unit is probably wrong (a km file read as metres gives a few metres).
RADIUS_RANGE_M: tuple[float, float] = (10.0, 1.0e6)
TRIMESH_SUFFIXES = {".obj", ".ply", ".stl", ".off"}


class MeshError(ValueError):
    """A shape model that does not describe a valid closed, outward-wound solid."""


def unit_scale(unit: str) -> float:
    """Metres per ``unit``; ValueError naming the allowed units otherwise."""
    if unit not in UNITS:
        raise ValueError(f"unit must be one of {sorted(UNITS)}, got {unit!r}")
    return UNITS[unit]


def read_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float64 in the file's units, faces (F, 3) int64 0-based) of a shape file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"shape model not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".obj" and not _looks_like_plain_table(path):
        suffix = ".obj-trimesh"
    if suffix in TRIMESH_SUFFIXES or suffix == ".obj-trimesh":
        mesh = trimesh.load(str(path), process=False, force="mesh")
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise MeshError(f"{path}: trimesh found no triangle mesh in the file")
        if suffix == ".stl":  # STL stores each triangle's corners separately: sharing them is part of reading it
            mesh.merge_vertices()
        return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    return read_plain_table(path)


def _looks_like_plain_table(path: Path) -> bool:
    """OBJ files with only v/f records and comments go through the table reader (faster, exact)."""
    with open(path, "r", errors="replace") as fh:
        for line in fh:
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            tag = s.split(None, 1)[0]
            if tag not in ("v", "f"):
                return False
    return True


def read_plain_table(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Parse a PDS-style plain text shape table.

    Accepted layouts: ``v x y z`` / ``f i j k`` records; or an optional ``NV NF`` count line,
    NV vertex rows ``[index] x y z`` and NF facet rows ``[index] i j k``. Facet indices may be
    0- or 1-based (detected from their range). Comment lines start with ``#`` or ``/*``.
    """
    path = Path(path)
    rows: list[list[str]] = []
    tags: list[str] = []
    with open(path, "r", errors="replace") as fh:
        for line in fh:
            s = line.strip()
            if not s or s.startswith("#") or s.startswith("/*"):
                continue
            parts = s.replace(",", " ").split()
            if parts[0].lower() in ("v", "f"):
                tags.append(parts[0].lower())
                rows.append(parts[1:4])
            else:
                tags.append("")
                rows.append(parts)
    if not rows:
        raise MeshError(f"{path}: no vertex or facet records")
    if any(tags):
        if not all(tags):
            raise MeshError(f"{path}: mixes v/f records with untagged rows")
        verts = [r for t, r in zip(tags, rows) if t == "v"]
        facs = [r for t, r in zip(tags, rows) if t == "f"]
        faces = _parse_faces(path, [[tok.split("/")[0] for tok in r] for r in facs])
        return _finish(path, _parse_floats(path, verts), faces)
    start = 0
    nv = nf = None
    if len(rows[0]) == 2 and all(_is_int(t) for t in rows[0]):
        nv, nf = int(rows[0][0]), int(rows[0][1])
        start = 1
    body = rows[start:]
    if nv is None:
        # split at the first row whose entries are all integers
        nv = next((k for k, r in enumerate(body) if all(_is_int(t) for t in r)), len(body))
        nf = len(body) - nv
    if len(body) != nv + nf:
        raise MeshError(f"{path}: header says {nv} vertices and {nf} facets but {len(body)} rows follow")
    vrows = [r[-3:] for r in body[:nv]]
    frows = [r[-3:] for r in body[nv:]]
    return _finish(path, _parse_floats(path, vrows), _parse_faces(path, frows))


def _is_int(tok: str) -> bool:
    try:
        int(tok)
        return True
    except ValueError:
        return False


def _parse_floats(path: Path, rows: list[list[str]]) -> np.ndarray:
    try:
        arr = np.array([[float(t.replace("D", "E").replace("d", "e")) for t in r] for r in rows], dtype=np.float64)
    except ValueError as exc:
        raise MeshError(f"{path}: unreadable vertex row ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise MeshError(f"{path}: vertex rows must have three coordinates")
    return arr


def _parse_faces(path: Path, rows: list[list[str]]) -> np.ndarray:
    try:
        arr = np.array([[int(t) for t in r] for r in rows], dtype=np.int64)
    except ValueError as exc:
        raise MeshError(f"{path}: unreadable facet row ({exc}); only triangles are supported") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise MeshError(f"{path}: facet rows must have three vertex indices (triangles)")
    return arr


def _finish(path: Path, vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    nv = len(vertices)
    lo, hi = int(faces.min()), int(faces.max())
    if lo >= 1 and hi == nv:
        faces = faces - 1
    elif not (lo >= 0 and hi <= nv - 1):
        raise MeshError(f"{path}: facet indices span [{lo}, {hi}], not a 0- or 1-based range for {nv} vertices")
    return vertices, faces


_CANDIDATE_UNITS = {"millimetres": 1e-3, "centimetres": 1e-2, "metres": 1.0, "kilometres": 1000.0}


def check_scale(r_eq_m: float, unit: str) -> None:
    """Raise MeshError if the volume-equivalent radius (m) is implausible for a small body.

    The message names the unit the numbers seem to be in, when one makes the size plausible.
    """
    lo, hi = RADIUS_RANGE_M
    if lo <= r_eq_m <= hi:
        return
    raw = r_eq_m / unit_scale(unit)
    fits = [name for name, s in _CANDIDATE_UNITS.items() if lo <= raw * s <= hi]
    hint = f"; the numbers look like {fits[-1]}, declare that unit" if fits else ""
    raise MeshError(f"mesh volume-equivalent radius is {raw:.6g} {unit} = {r_eq_m:.6g} m, outside the "
                    f"plausible range [{lo:g}, {hi:g}] m for a small body{hint}")


def validate_mesh(vertices, faces, unit: str = "m", repair: bool = False,
                  check_scale_range: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Check (and, only if ``repair``, fix with ``trimesh.repair``) a mesh; return it in metres.

    Raises MeshError for: non-finite or badly shaped arrays, facet indices out of range,
    degenerate or duplicate facets, unused vertices, holes (not watertight), inconsistent
    winding, inward winding (negative signed volume) and an implausible size for ``unit``.
    """
    scale = unit_scale(unit)
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4:
        raise MeshError(f"vertices must have shape (V, 3) with V >= 4, got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) < 4:
        raise MeshError(f"faces must have shape (F, 3) with F >= 4 (triangles), got {f.shape}")
    if not np.issubdtype(f.dtype, np.integer):
        if not np.all(np.equal(np.mod(f, 1), 0)):
            raise MeshError("faces must hold integer vertex indices")
    f = f.astype(np.int64)
    if not np.all(np.isfinite(v)):
        raise MeshError("vertices must be finite")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"face indices must lie in [0, {len(v) - 1}], got [{f.min()}, {f.max()}]")
    v = v * scale
    mesh = trimesh.Trimesh(v, f, process=False, validate=False)
    if repair:
        mesh = _repair(mesh)
        v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    problems = mesh_problems(v, f)
    if problems:
        raise MeshError("invalid shape model: " + "; ".join(problems)
                        + ("" if repair else " (pass repair=True to let trimesh.repair try to fix it)"))
    if check_scale_range:
        r_eq = (3.0 * abs(mesh.volume) / (4.0 * math.pi)) ** (1.0 / 3.0)
        check_scale(r_eq, unit)
    return v, f


def mesh_problems(vertices: np.ndarray, faces: np.ndarray) -> list[str]:
    """Human-readable list of what keeps (vertices, faces) from being a closed outward solid."""
    out = []
    v, f = vertices, faces
    rep = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 0] == f[:, 2])
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    scale = np.ptp(v, axis=0).max() if len(v) else 1.0
    degenerate = rep | (area <= 1e-12 * scale**2)
    if degenerate.any():
        out.append(f"{int(degenerate.sum())} degenerate face(s) of zero area (first: {int(np.flatnonzero(degenerate)[0])})")
    srt = np.sort(f, axis=1)
    _, first, counts = np.unique(srt, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        out.append(f"{int((counts - 1).sum())} duplicate face(s)")
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    if not used.all():
        out.append(f"{int((~used).sum())} unused vertex(es)")
    mesh = trimesh.Trimesh(v, f, process=False, validate=False)
    if not mesh.is_watertight:
        edges = np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        _, cnt = np.unique(edges, axis=0, return_counts=True)
        out.append(f"not watertight: {int((cnt == 1).sum())} edge(s) on a hole, {int((cnt > 2).sum())} edge(s) "
                   "shared by more than two faces")
        return out
    if not mesh.is_winding_consistent:
        out.append("inconsistent winding: some faces are flipped relative to their neighbours")
        return out
    vol = float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0)
    if vol <= 0.0:
        out.append(f"faces are wound inward (signed volume {vol:.6g} m^3 <= 0); outward normals are required")
    return out


def _repair(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The standard trimesh fixes, applied only on request."""
    mesh = mesh.copy()
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    trimesh.repair.fill_holes(mesh)
    trimesh.repair.fix_normals(mesh)
    return mesh
