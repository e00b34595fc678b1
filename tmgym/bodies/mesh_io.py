"""Reading shape models and checking that they describe a solid: closed, outward, one piece, sane size.

OBJ files and the plain vertex/facet text tables of PDS small-body shape models (``v``/``f`` records,
or a count line followed by vertex rows and facet rows, with or without a leading index column, 0- or
1-based) are read here, line by line, so that a malformed record is reported with its file and line.
PLY, STL and OFF go through ``trimesh``. Validation raises :class:`MeshError` (a ``ValueError``) naming
what is wrong; repair happens only when asked. A size that is legal but more likely a unit mistake
gives a :class:`MeshScaleWarning`.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import warnings
from pathlib import Path

import numpy as np
import trimesh

#: Length units a shape file may be declared in, and their size in metres.
UNITS: dict[str, float] = {"m": 1.0, "km": 1000.0}
#: Plausible volume-equivalent radius of a modelled small body (m): Dimorphos (~80 m) to Ceres (~470 km).
#: Outside it the declared unit is probably wrong (a km file read as metres gives a few metres).
RADIUS_RANGE_M: tuple[float, float] = (10.0, 1.0e6)
#: Volume-equivalent radii (m) of the bodies a marker is released on, from Dimorphos (~75 m) to Eros (8.4 km)
#: with margin. Inside RADIUS_RANGE_M but outside this, a mesh is 1000x a typical body in the next unit down
#: or up: legal (Vesta, a boulder), but more often metres declared as km or km as metres, so it warns.
TYPICAL_RADIUS_M: tuple[float, float] = (50.0, 1.0e5)
#: Farthest vertex (m) a mesh may have from the origin of its file (the same bound as points: about 7 au).
MAX_VERTEX_DISTANCE_M = 1.0e12
TRIMESH_SUFFIXES = {".ply", ".stl", ".off"}
#: OBJ records that carry nothing a solid body needs; they are skipped. Any other record but v and f is refused.
OBJ_IGNORED = {"vn", "vt", "vp", "o", "g", "s", "usemtl", "mtllib"}

_SOURCE: contextvars.ContextVar[str | None] = contextvars.ContextVar("mesh_source", default=None)


class MeshError(ValueError):
    """A shape model that does not describe a valid closed, outward-wound solid."""


class MeshScaleWarning(UserWarning):
    """A mesh whose size is legal but more likely a unit mistake (metres declared as km, or the reverse)."""


class ZeroBasedObjWarning(UserWarning):
    """An OBJ file whose face indices start at 0 (the format's start at 1): read as 0-based."""


def unit_scale(unit: str) -> float:
    """Metres per ``unit``; ValueError naming the allowed units otherwise."""
    if not isinstance(unit, str) or unit not in UNITS:
        raise ValueError(f"unit must be one of {sorted(UNITS)}, got {unit!r}")
    return UNITS[unit]


@contextlib.contextmanager
def mesh_source(path: str | Path):
    """Within this block, MeshErrors and scale warnings about a mesh name the file it came from."""
    token = _SOURCE.set(str(path))
    try:
        yield
    except MeshError as exc:
        text = str(exc)
        if text.startswith(str(path)):
            raise
        raise MeshError(f"{path}: {text}") from None
    finally:
        _SOURCE.reset(token)


def read_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float64 in the file's units, faces (F, 3) int64 0-based) of a shape file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"shape model not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".obj":
        return read_obj(path)
    if suffix in TRIMESH_SUFFIXES:
        return _read_with_trimesh(path, suffix)
    return read_plain_table(path)


def _read_with_trimesh(path: Path, suffix: str) -> tuple[np.ndarray, np.ndarray]:
    """PLY, STL or OFF through trimesh; its errors become a MeshError naming the file."""
    try:
        mesh = trimesh.load(str(path), process=False, force="mesh")
    except Exception as exc:  # trimesh raises many kinds (IndexError, KeyError, ValueError, ...) on a broken file
        raise MeshError(f"{path}: trimesh could not read this {suffix[1:].upper()} file ({type(exc).__name__}: "
                        f"{exc})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshError(f"{path}: trimesh found no triangle mesh in the file")
    if suffix == ".stl":  # STL stores each triangle's corners separately: sharing them is part of reading it
        mesh.merge_vertices()
    v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"{path}: face indices span [{f.min()}, {f.max()}] for {len(v)} vertices")
    return v, f


def _records(path: Path):
    """(line number, tokens) of each non-blank, non-comment line (``#`` and ``/*`` comments; commas as blanks)."""
    with open(path, "r", encoding="utf-8", errors="replace") as fh:
        for number, line in enumerate(fh, start=1):
            s = line.split("#", 1)[0].strip()
            if not s or s.startswith("/*"):
                continue
            yield number, s.replace(",", " ").split()


def _float(path: Path, line: int, tok: str) -> float:
    try:
        v = float(tok.replace("D", "E").replace("d", "e"))  # Fortran exponents (1.0D+03) occur in PDS tables
    except ValueError:
        raise MeshError(f"{path}:{line}: {tok!r} is not a number") from None
    if not math.isfinite(v):
        raise MeshError(f"{path}:{line}: vertex coordinate {tok!r} is not finite")
    return v


def _vertex(path: Path, line: int, toks: list[str]) -> list[float]:
    """x y z of a vertex record (an OBJ ``w`` or colour after them must be numbers too, and is dropped)."""
    if len(toks) < 3:
        raise MeshError(f"{path}:{line}: a vertex needs three coordinates x y z, got {' '.join(toks)!r}")
    values = [_float(path, line, t) for t in toks]
    return values[:3]


def _index(path: Path, line: int, tok: str) -> int:
    head = tok.split("/", 1)[0]  # OBJ v/vt/vn: the vertex index comes first
    try:
        return int(head)
    except ValueError:
        raise MeshError(f"{path}:{line}: face index {tok!r} is not an integer") from None


def read_obj(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and 0-based triangles of a Wavefront OBJ file (``v`` and ``f`` records).

    Polygons are split into triangles around their first corner; negative (relative) indices are
    resolved as the format says. A file whose face indices run from 0 to V - 1 is read as 0-based,
    with a :class:`ZeroBasedObjWarning` (OBJ counts from 1: index 0 is otherwise meaningless).
    Normals, texture coordinates, groups and materials are skipped; curves, surfaces, lines and
    points are refused.
    """
    path = Path(path)
    verts: list[list[float]] = []
    faces: list[list[int]] = []
    lines: list[int] = []
    relative_line = 0
    for line, toks in _records(path):
        tag = toks[0]
        if tag == "v":
            verts.append(_vertex(path, line, toks[1:]))
        elif tag == "f":
            if len(toks) < 4:
                raise MeshError(f"{path}:{line}: a face needs at least three vertices, got {' '.join(toks)!r}")
            idx = []
            for tok in toks[1:]:
                k = _index(path, line, tok)
                if k < 0:  # relative: -1 is the last vertex read so far
                    relative_line = relative_line or line
                    k += len(verts) + 1
                    if k < 1:
                        raise MeshError(f"{path}:{line}: relative face index {tok!r} points before the first vertex "
                                        f"({len(verts)} read so far)")
                idx.append(k)
            for j in range(1, len(idx) - 1):
                faces.append([idx[0], idx[j], idx[j + 1]])
                lines.append(line)
        elif tag not in OBJ_IGNORED:
            raise MeshError(f"{path}:{line}: unsupported OBJ record {tag!r}: tmgym reads v and f records (and skips "
                            f"{', '.join(sorted(OBJ_IGNORED))})")
    v, f = _require_records(path, verts, faces)
    if relative_line and (f == 0).any():
        zero = int(np.asarray(lines)[np.flatnonzero((f == 0).any(axis=1))[0]])
        raise MeshError(f"{path}:{zero}: face index 0 in a file that also uses relative (negative) indices "
                        f"(line {relative_line}): OBJ indices start at 1")
    return v, _zero_base(path, f, np.asarray(lines), len(v), obj=True)


def _require_records(path: Path, verts: list, faces: list) -> tuple[np.ndarray, np.ndarray]:
    if not verts or not faces:
        raise MeshError(f"{path}: no {'vertex' if not verts else 'facet'} records")
    return np.array(verts, dtype=np.float64), np.array(faces, dtype=np.int64)


def _zero_base(path: Path, faces: np.ndarray, lines: np.ndarray, nv: int, obj: bool) -> np.ndarray:
    """0-based faces from 1-based (or, detected by an index 0, 0-based) ones; MeshError with the line otherwise."""
    lo = int(faces.min())
    if lo == 0 and int(faces.max()) == nv:
        zero = int(lines[np.flatnonzero((faces == 0).any(axis=1))[0]])
        top = int(lines[np.flatnonzero((faces == nv).any(axis=1))[0]])
        raise MeshError(f"{path}:{zero}: face index 0 here and {nv} at line {top}: for {nv} vertices the indices are "
                        f"neither 0-based (0..{nv - 1}) nor 1-based (1..{nv})")
    if lo == 0:
        top = nv - 1
        if obj:
            first = int(lines[np.flatnonzero((faces == 0).any(axis=1))[0]])
            if faces.max() <= top:
                warnings.warn(ZeroBasedObjWarning(
                    f"{path}: face indices run from 0 (line {first}) to {int(faces.max())} for {nv} vertices: read as "
                    "0-based, although OBJ indices start at 1"), stacklevel=3)
        shift = 0
    else:
        top, shift = nv, 1
    bad = (faces < 0) | (faces > top) | ((faces == 0) if shift else False)
    if bad.any():
        row = int(np.flatnonzero(bad.any(axis=1))[0])
        k = int(faces[row][bad[row]][0])
        base = f"1..{nv} (1-based)" if shift else f"0..{nv - 1} (0-based, as index 0 elsewhere says)"
        raise MeshError(f"{path}:{int(lines[row])}: face index {k} is out of range: the file has {nv} vertices, "
                        f"indices {base}")
    return faces - shift


def read_plain_table(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Parse a PDS-style plain text shape table.

    Accepted layouts: ``v x y z`` / ``f i j k`` records; or an optional ``NV NF`` count line,
    NV vertex rows ``[index] x y z`` and NF facet rows ``[index] i j k``. Facet indices may be
    0- or 1-based (0-based when an index 0 occurs). Comment lines start with ``#`` or ``/*``.
    """
    path = Path(path)
    records = list(_records(path))
    if not records:
        raise MeshError(f"{path}: no vertex or facet records")
    tagged = [toks[0].lower() in ("v", "f") for _, toks in records]
    if any(tagged):
        if not all(tagged):
            line = records[tagged.index(False)][0]
            raise MeshError(f"{path}:{line}: mixes v/f records with untagged rows")
        verts = [_vertex(path, line, toks[1:]) for line, toks in records if toks[0].lower() == "v"]
        frows = [(line, toks[1:]) for line, toks in records if toks[0].lower() == "f"]
    else:
        start = 0
        first = records[0][1]
        if len(first) == 2 and all(_is_int(t) for t in first):
            nv, nf = int(first[0]), int(first[1])
            start = 1
            if len(records) - 1 != nv + nf:
                raise MeshError(f"{path}:{records[0][0]}: header says {nv} vertices and {nf} facets but "
                                f"{len(records) - 1} rows follow")
        else:  # split at the first row whose entries are all integers
            nv = next((k for k, (_, r) in enumerate(records) if all(_is_int(t) for t in r)), len(records))
        body = records[start:]
        for line, toks in body:
            if len(toks) not in (3, 4):
                raise MeshError(f"{path}:{line}: a row must hold three values, or an index and three values; got "
                                f"{' '.join(toks)!r}")
        verts = [_vertex(path, line, toks[-3:]) for line, toks in body[:nv]]
        frows = [(line, toks[-3:]) for line, toks in body[nv:]]
    faces = []
    lines = []
    for line, toks in frows:
        if len(toks) != 3:
            raise MeshError(f"{path}:{line}: facet rows must have three vertex indices (only triangles are "
                            f"supported), got {' '.join(toks)!r}")
        faces.append([_index(path, line, t) for t in toks])
        lines.append(line)
    v, f = _require_records(path, verts, faces)
    return v, _zero_base(path, f, np.asarray(lines), len(v), obj=False)


def _is_int(tok: str) -> bool:
    try:
        int(tok)
        return True
    except ValueError:
        return False


_CANDIDATE_UNITS = {"millimetres": 1e-3, "centimetres": 1e-2, "metres": 1.0, "kilometres": 1000.0}


def _where() -> str:
    source = _SOURCE.get()
    return f"{source}: " if source else ""


def check_scale(r_eq_m: float, unit: str, warn: bool = True) -> None:
    """Raise MeshError if the volume-equivalent radius (m) is implausible for a small body; warn if it is unusual.

    Outside :data:`RADIUS_RANGE_M` is an error; inside it but outside :data:`TYPICAL_RADIUS_M` a
    :class:`MeshScaleWarning` (when ``warn``). The message names the unit the numbers seem to be in, when one
    makes the size plausible.
    """
    lo, hi = RADIUS_RANGE_M
    raw = r_eq_m / unit_scale(unit)
    if lo <= r_eq_m <= hi:
        t_lo, t_hi = TYPICAL_RADIUS_M
        if warn and not (t_lo <= r_eq_m <= t_hi):
            fits = [name for name, s in _CANDIDATE_UNITS.items() if t_lo <= raw * s <= t_hi and s != unit_scale(unit)]
            hint = f"; if the numbers are {fits[-1]}, declare that unit" if fits else ""
            warnings.warn(MeshScaleWarning(
                f"{_where()}mesh volume-equivalent radius is {raw:.6g} {unit} = {r_eq_m:.6g} m, outside the "
                f"[{t_lo:g}, {t_hi:g}] m of the bodies markers are released on{hint} (pass mean_radius to set "
                "the size, or check_scale=False to silence this)"), stacklevel=4)
        return
    fits = [name for name, s in _CANDIDATE_UNITS.items() if lo <= raw * s <= hi]
    hint = f"; the numbers look like {fits[-1]}, declare that unit" if fits else ""
    raise MeshError(f"mesh volume-equivalent radius is {raw:.6g} {unit} = {r_eq_m:.6g} m, outside the "
                    f"plausible range [{lo:g}, {hi:g}] m for a small body{hint}")


def validate_mesh(vertices, faces, unit: str = "m", repair: bool = False,
                  check_scale_range: bool = True, warn_scale: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Check (and, only if ``repair``, fix with ``trimesh.repair``) a mesh; return it in metres.

    Raises MeshError for: non-finite or badly shaped arrays, vertices beyond :data:`MAX_VERTEX_DISTANCE_M`,
    facet indices out of range, degenerate or duplicate facets, unused vertices, holes (not watertight),
    inconsistent winding, several disconnected parts, inward winding (negative signed volume) and an
    implausible size for ``unit``; warns (``warn_scale``) about an unusual one.
    """
    scale = unit_scale(unit)
    try:
        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"vertices and faces must be numeric arrays ({exc})") from None
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4:
        raise MeshError(f"vertices must have shape (V, 3) with V >= 4, got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) < 4:
        raise MeshError(f"faces must have shape (F, 3) with F >= 4 (triangles), got {f.shape}")
    if f.dtype.kind == "b" or not (np.issubdtype(f.dtype, np.integer) or np.issubdtype(f.dtype, np.floating)):
        raise MeshError(f"faces must hold integer vertex indices, got an array of {f.dtype}")
    if not np.issubdtype(f.dtype, np.integer):
        if not (np.all(np.isfinite(f)) and np.all(np.equal(np.mod(f, 1), 0))):
            raise MeshError("faces must hold integer vertex indices")
    f = f.astype(np.int64)
    if not np.all(np.isfinite(v)):
        raise MeshError("vertices must be finite")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"face indices must lie in [0, {len(v) - 1}], got [{f.min()}, {f.max()}]")
    v = v * scale
    far = float(np.sqrt(np.max(np.einsum("ij,ij->i", v, v))))
    if not far <= MAX_VERTEX_DISTANCE_M:
        raise MeshError(f"vertices must lie within {MAX_VERTEX_DISTANCE_M:g} m of the origin, got one {far:.6g} m away")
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
        check_scale(r_eq, unit, warn=warn_scale)
    return v, f


def connected_parts(faces: np.ndarray) -> list[np.ndarray]:
    """Face indices of each edge-connected part of the mesh, largest first."""
    adjacency = trimesh.graph.face_adjacency(faces=faces)
    parts = trimesh.graph.connected_components(adjacency, nodes=np.arange(len(faces)), min_len=1)
    return sorted((np.asarray(p) for p in parts), key=len, reverse=True)


def mesh_problems(vertices: np.ndarray, faces: np.ndarray) -> list[str]:
    """Human-readable list of what keeps (vertices, faces) from being a closed outward solid in one piece."""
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
    parts = connected_parts(f)
    if len(parts) > 1:
        sizes = ", ".join(str(len(p)) for p in parts[:6]) + (", ..." if len(parts) > 6 else "")
        out.append(f"{len(parts)} disconnected parts (faces per part: {sizes}); a body must be one closed surface "
                   "(load each part as its own body)")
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
