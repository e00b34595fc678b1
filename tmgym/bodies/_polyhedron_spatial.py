"""Spatial queries on a mesh's facets: a bounding-volume hierarchy and one walk of it under every query.

:func:`build_bvh` builds a median-split BVH of the facets' boxes; :func:`bvh_walk` is the one
traversal, parametrised by a prune test, a child order and a visit of each leaf face. On it:
the nearest facet (best-first), the signed distance (signed with angle-weighted pseudo-normals,
Baerentzen & Aanaes 2005), the outermost ray hit (Moller-Trumbore), the faces within a radius (the
precomputed field's near lists) and the crossing facets of a self-intersecting mesh.

Exports: ``LEAF_SIZE``, ``build_bvh``, ``bvh_walk``, ``closest_point_triangle``, ``nearest_facet``,
``pseudo_normal``, ``feature_normal``, ``signed_distance``, ``ray_outermost``, ``faces_within``,
``segment_hits_triangle``, ``self_intersections``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


LEAF_SIZE = 4


_STACK = 128


@njit(cache=True)
def build_bvh(tri_lo: np.ndarray, tri_hi: np.ndarray, leaf_size: int):
    """Median-split BVH over boxes; returns (lo, hi, child, range, order)."""
    n = tri_lo.shape[0]
    cap = max(1, 2 * n)
    lo = np.empty((cap, 3))
    hi = np.empty((cap, 3))
    child = -np.ones((cap, 2), dtype=np.int64)
    rng = np.zeros((cap, 2), dtype=np.int64)
    order = np.arange(n)
    cent = 0.5 * (tri_lo + tri_hi)
    stack = np.empty((cap, 3), dtype=np.int64)  # node, start, end
    top = 0
    n_nodes = 1
    stack[0, 0] = 0
    stack[0, 1] = 0
    stack[0, 2] = n
    top = 1
    while top > 0:
        top -= 1
        node = stack[top, 0]
        s = stack[top, 1]
        t = stack[top, 2]
        for k in range(3):
            lo[node, k] = np.inf
            hi[node, k] = -np.inf
        clo = np.full(3, np.inf)
        chi = np.full(3, -np.inf)
        for m in range(s, t):
            f = order[m]
            for k in range(3):
                lo[node, k] = min(lo[node, k], tri_lo[f, k])
                hi[node, k] = max(hi[node, k], tri_hi[f, k])
                clo[k] = min(clo[k], cent[f, k])
                chi[k] = max(chi[k], cent[f, k])
        if t - s <= leaf_size:
            rng[node, 0] = s
            rng[node, 1] = t - s
            continue
        axis = 0
        ext = chi[0] - clo[0]
        for k in range(1, 3):
            if chi[k] - clo[k] > ext:
                ext = chi[k] - clo[k]
                axis = k
        keys = np.empty(t - s)
        for m in range(s, t):
            keys[m - s] = cent[order[m], axis]
        srt = np.argsort(keys, kind="mergesort")
        seg = order[s:t].copy()
        for m in range(t - s):
            order[s + m] = seg[srt[m]]
        mid = (s + t) // 2
        left = n_nodes
        right = n_nodes + 1
        n_nodes += 2
        child[node, 0] = left
        child[node, 1] = right
        stack[top, 0] = right
        stack[top, 1] = mid
        stack[top, 2] = t
        top += 1
        stack[top, 0] = left
        stack[top, 1] = s
        stack[top, 2] = mid
        top += 1
    return lo[:n_nodes].copy(), hi[:n_nodes].copy(), child[:n_nodes].copy(), rng[:n_nodes].copy(), order


@njit(cache=True, inline="always")
def _box_d2(bvh_lo, bvh_hi, node, x, y, z) -> float:
    d2 = 0.0
    v = bvh_lo[node, 0] - x
    if v > 0.0:
        d2 += v * v
    v = x - bvh_hi[node, 0]
    if v > 0.0:
        d2 += v * v
    v = bvh_lo[node, 1] - y
    if v > 0.0:
        d2 += v * v
    v = y - bvh_hi[node, 1]
    if v > 0.0:
        d2 += v * v
    v = bvh_lo[node, 2] - z
    if v > 0.0:
        d2 += v * v
    v = z - bvh_hi[node, 2]
    if v > 0.0:
        d2 += v * v
    return d2


@njit(cache=True)
def closest_point_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point of triangle abc to p and its feature: 0 face, 1-3 vertex a/b/c, 4-6 edge ab/bc/ca.

    Ericson, Real-Time Collision Detection (2005), sec. 5.1.5.
    """
    abx = bx - ax
    aby = by - ay
    abz = bz - az
    acx = cx - ax
    acy = cy - ay
    acz = cz - az
    apx = px - ax
    apy = py - ay
    apz = pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, 1
    bpx = px - bx
    bpy = py - by
    bpz = pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, 4
    cpx = px - cx
    cpy = py - cy
    cpz = pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, 3
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, 6
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), 5
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, 0


@njit(cache=True, inline="always")
def bvh_walk(bvh_child, bvh_range, bvh_faces, query, state, skip, left_first, visit) -> bool:
    """Depth-first walk of a BVH, the one traversal under every query of this module.

    ``skip(node, query, state)`` prunes a node (and its subtree), ``left_first(left, right, query, state)``
    picks which child to open first, ``visit(face, query, state)`` handles each face of a leaf that is not
    skipped and returns True to end the walk. ``state`` is what the callbacks update (arrays). Returns True if
    a visit ended the walk. Inlined into each query: passed to a compiled call, the callbacks would be run-time
    values, which numba cannot cache.
    """
    stack = np.empty(_STACK, dtype=np.int64)
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if skip(node, query, state):
            continue
        l = bvh_child[node, 0]
        if l < 0:
            s = bvh_range[node, 0]
            for m in range(s, s + bvh_range[node, 1]):
                if visit(bvh_faces[m], query, state):
                    return True
            continue
        r = bvh_child[node, 1]
        if top + 2 > _STACK:  # cannot happen for a balanced tree of < 2^60 faces
            continue
        if left_first(l, r, query, state):
            stack[top] = r
            stack[top + 1] = l
        else:
            stack[top] = l
            stack[top + 1] = r
        top += 2
    return False


@njit(cache=True)
def _right_first(left, right, query, state) -> bool:
    return False


@njit(cache=True)
def nearest_facet(p, x: float, y: float, z: float):
    """(face, closest x, y, z, feature, squared distance) of the facet nearest to the point.

    Among facets at the same distance (the closest point on a shared edge or vertex) it keeps the
    one whose plane the point lies highest above, so the normal is the facet "under" the point.
    A best-first walk: the nearer child first, a node skipped once its box is farther than the best so far.
    """
    query = (x, y, z, p.bvh_lo, p.bvh_hi, p.faces, p.vertices, p.face_normals)
    best = np.empty(7)  # squared distance, score, face, closest x, y, z, feature
    best[0] = np.inf
    best[1] = -np.inf
    best[2] = -1.0
    best[3] = 0.0
    best[4] = 0.0
    best[5] = 0.0
    best[6] = 0.0
    bvh_walk(p.bvh_child, p.bvh_range, p.bvh_faces, query, best, _nearest_skip, _nearest_left_first, _nearest_visit)
    return int(best[2]), best[3], best[4], best[5], int(best[6]), best[0]


@njit(cache=True)
def _nearest_skip(node, q, best) -> bool:
    return _box_d2(q[3], q[4], node, q[0], q[1], q[2]) > best[0] * (1.0 + 1e-12)


@njit(cache=True)
def _nearest_left_first(left, right, q, best) -> bool:
    return _box_d2(q[3], q[4], left, q[0], q[1], q[2]) <= _box_d2(q[3], q[4], right, q[0], q[1], q[2])


@njit(cache=True)
def _nearest_visit(f, q, best) -> bool:
    """Keep face f if it is nearer than the best so far, or as near with the point higher above its plane."""
    x, y, z, faces, vt, normals = q[0], q[1], q[2], q[5], q[6], q[7]
    a = faces[f, 0]
    b = faces[f, 1]
    c = faces[f, 2]
    cx, cy, cz, feat = closest_point_triangle(x, y, z, vt[a, 0], vt[a, 1], vt[a, 2], vt[b, 0], vt[b, 1],
                                              vt[b, 2], vt[c, 0], vt[c, 1], vt[c, 2])
    dx = x - cx
    dy = y - cy
    dz = z - cz
    d2 = dx * dx + dy * dy + dz * dz
    score = dx * normals[f, 0] + dy * normals[f, 1] + dz * normals[f, 2]
    tie = abs(d2 - best[0]) <= 1e-12 * max(best[0], 1e-300)
    if d2 < best[0] and not tie or (tie and score > best[1]):
        if d2 < best[0]:
            best[0] = d2
        best[1] = score
        best[2] = f
        best[3] = cx
        best[4] = cy
        best[5] = cz
        best[6] = feat
    return False


@njit(cache=True)
def ray_outermost(p, ox, oy, oz, dx, dy, dz):
    """Largest t >= 0 with o + t d on the mesh and the face hit there (-1 if none). Moller-Trumbore."""
    inv = np.empty(3)
    for k, dk in enumerate((dx, dy, dz)):
        inv[k] = 1.0 / dk if dk != 0.0 else np.inf
    query = (ox, oy, oz, dx, dy, dz, inv, p.bvh_lo, p.bvh_hi, p.faces, p.vertices)
    best = np.empty(2)  # t, face
    best[0] = -1.0
    best[1] = -1.0
    bvh_walk(p.bvh_child, p.bvh_range, p.bvh_faces, query, best, _ray_skip, _right_first, _ray_visit)
    return best[0], int(best[1])


@njit(cache=True)
def _ray_skip(node, q, best) -> bool:
    """Slab test: the ray misses the node's box, or leaves it before the farthest hit so far."""
    ox, oy, oz, inv, bvh_lo, bvh_hi = q[0], q[1], q[2], q[6], q[7], q[8]
    tmin = 0.0
    tmax = np.inf
    hit = True
    for k, ok in enumerate((ox, oy, oz)):
        if inv[k] == np.inf:
            if ok < bvh_lo[node, k] or ok > bvh_hi[node, k]:
                hit = False
                break
            continue
        t1 = (bvh_lo[node, k] - ok) * inv[k]
        t2 = (bvh_hi[node, k] - ok) * inv[k]
        if t1 > t2:
            t1, t2 = t2, t1
        tmin = max(tmin, t1)
        tmax = min(tmax, t2)
    return not hit or tmin > tmax * (1.0 + 1e-12) + 1e-12 or tmax < best[0]


@njit(cache=True)
def _ray_visit(f, q, best) -> bool:
    """Keep face f if the ray crosses it farther out than the best so far."""
    ox, oy, oz, dx, dy, dz, faces, vt = q[0], q[1], q[2], q[3], q[4], q[5], q[9], q[10]
    a = faces[f, 0]
    b = faces[f, 1]
    c = faces[f, 2]
    e1x = vt[b, 0] - vt[a, 0]
    e1y = vt[b, 1] - vt[a, 1]
    e1z = vt[b, 2] - vt[a, 2]
    e2x = vt[c, 0] - vt[a, 0]
    e2y = vt[c, 1] - vt[a, 1]
    e2z = vt[c, 2] - vt[a, 2]
    px = dy * e2z - dz * e2y
    py = dz * e2x - dx * e2z
    pz = dx * e2y - dy * e2x
    det = e1x * px + e1y * py + e1z * pz
    if det == 0.0:
        return False
    idet = 1.0 / det
    tx = ox - vt[a, 0]
    ty = oy - vt[a, 1]
    tz = oz - vt[a, 2]
    u = (tx * px + ty * py + tz * pz) * idet
    if u < -1e-12 or u > 1.0 + 1e-12:
        return False
    qx = ty * e1z - tz * e1y
    qy = tz * e1x - tx * e1z
    qz = tx * e1y - ty * e1x
    v = (dx * qx + dy * qy + dz * qz) * idet
    if v < -1e-12 or u + v > 1.0 + 1e-12:
        return False
    t = (e2x * qx + e2y * qy + e2z * qz) * idet
    if t >= 0.0 and t > best[0]:
        best[0] = t
        best[1] = f
    return False


@njit(cache=True)
def self_intersections(p, max_report: int) -> np.ndarray:
    """Pairs (f, g) of facets without a shared vertex that cross each other (up to max_report)."""
    out = np.empty((max_report, 2), dtype=np.int64)
    count = np.zeros(1, dtype=np.int64)
    vt = p.vertices
    fc = p.faces
    for f in range(fc.shape[0]):
        lo = np.empty(3)
        hi = np.empty(3)
        for k in range(3):
            lo[k] = min(vt[fc[f, 0], k], vt[fc[f, 1], k], vt[fc[f, 2], k])
            hi[k] = max(vt[fc[f, 0], k], vt[fc[f, 1], k], vt[fc[f, 2], k])
        query = (f, lo, hi, p.bvh_lo, p.bvh_hi, fc, vt)
        if bvh_walk(p.bvh_child, p.bvh_range, p.bvh_faces, query, (out, count), _overlap_skip, _right_first,
                    _crossing_visit):
            break
    return out[:min(count[0], max_report)].copy()


@njit(cache=True)
def _overlap_skip(node, q, state) -> bool:
    lo, hi, bvh_lo, bvh_hi = q[1], q[2], q[3], q[4]
    overlap = True
    for k in range(3):
        if bvh_lo[node, k] > hi[k] or bvh_hi[node, k] < lo[k]:
            overlap = False
    return not overlap


@njit(cache=True)
def _crossing_visit(g, q, state) -> bool:
    """Record (f, g) if facet g (after f, no shared vertex) crosses facet f; True once max_report are found."""
    f, fc, vt = q[0], q[5], q[6]
    out, count = state
    if g <= f:
        return False
    for i in range(3):
        for j in range(3):
            if fc[f, i] == fc[g, j]:
                return False
    hit = False
    for (t1, t2) in ((f, g), (g, f)):
        for k in range(3):
            a = fc[t1, k]
            b = fc[t1, (k + 1) % 3]
            if segment_hits_triangle(vt[a, 0], vt[a, 1], vt[a, 2], vt[b, 0], vt[b, 1], vt[b, 2],
                                     vt[fc[t2, 0], 0], vt[fc[t2, 0], 1], vt[fc[t2, 0], 2],
                                     vt[fc[t2, 1], 0], vt[fc[t2, 1], 1], vt[fc[t2, 1], 2],
                                     vt[fc[t2, 2], 0], vt[fc[t2, 2], 1], vt[fc[t2, 2], 2]):
                hit = True
    if not hit:
        return False
    n = count[0]
    if n < out.shape[0]:
        out[n, 0] = f
        out[n, 1] = g
    count[0] = n + 1
    return n + 1 >= out.shape[0]


@njit(cache=True)
def faces_within(p, x: float, y: float, z: float, radius: float, faces_out: np.ndarray,
                 dist_out: np.ndarray) -> int:
    """How many faces pass within ``radius`` (m) of the point; the first len(faces_out) of them (in walk order)
    and their distances are written to ``faces_out`` and ``dist_out``."""
    query = (x, y, z, radius * radius, p.bvh_lo, p.bvh_hi, p.faces, p.vertices)
    count = np.zeros(1, dtype=np.int64)
    bvh_walk(p.bvh_child, p.bvh_range, p.bvh_faces, query, (faces_out, dist_out, count), _within_skip,
             _right_first, _within_visit)
    return count[0]


@njit(cache=True)
def _within_skip(node, q, state) -> bool:
    return _box_d2(q[4], q[5], node, q[0], q[1], q[2]) > q[3]


@njit(cache=True)
def _within_visit(f, q, state) -> bool:
    x, y, z, r2, faces, vt = q[0], q[1], q[2], q[3], q[6], q[7]
    faces_out, dist_out, count = state
    a = faces[f, 0]
    b = faces[f, 1]
    c = faces[f, 2]
    cx, cy, cz, _ = closest_point_triangle(x, y, z, vt[a, 0], vt[a, 1], vt[a, 2], vt[b, 0], vt[b, 1], vt[b, 2],
                                           vt[c, 0], vt[c, 1], vt[c, 2])
    d2 = (x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2
    if d2 <= r2:
        n = count[0]
        if n < faces_out.shape[0]:
            faces_out[n] = f
            dist_out[n] = math.sqrt(d2)
        count[0] = n + 1
    return False


@njit(cache=True, inline="always")
def pseudo_normal(p, f, feat):
    return feature_normal(p.face_normals, p.faces, p.vertex_pseudo, p.edge_pseudo, p.face_edges, f, feat)


@njit(cache=True, inline="always")
def feature_normal(normals, faces, vertex_pseudo, edge_pseudo, face_edges, f, feat):
    """Angle-weighted pseudo-normal of feature ``feat`` of face f (0 face, 1-3 vertex, 4-6 edge): the sign of
    (x - closest point) . normal tells inside from outside (Baerentzen & Aanaes 2005)."""
    if feat == 0:
        return normals[f, 0], normals[f, 1], normals[f, 2]
    if feat <= 3:
        v = faces[f, feat - 1]
        return vertex_pseudo[v, 0], vertex_pseudo[v, 1], vertex_pseudo[v, 2]
    e = face_edges[f, feat - 4]
    return edge_pseudo[e, 0], edge_pseudo[e, 1], edge_pseudo[e, 2]


@njit(cache=True)
def signed_distance(p, x: float, y: float, z: float) -> float:
    """Signed Euclidean distance (m) to the mesh: > 0 outside, < 0 inside, 0 on a facet."""
    f, cx, cy, cz, feat, d2 = nearest_facet(p, x, y, z)
    if d2 == 0.0:
        return 0.0
    nx, ny, nz = pseudo_normal(p, f, feat)
    s = (x - cx) * nx + (y - cy) * ny + (z - cz) * nz
    d = math.sqrt(d2)
    return d if s >= 0.0 else -d


@njit(cache=True)
def segment_hits_triangle(px, py, pz, qx, qy, qz, ax, ay, az, bx, by, bz, cx, cy, cz) -> bool:
    """True if the closed segment pq crosses the interior of triangle abc (not coplanar)."""
    dx = qx - px
    dy = qy - py
    dz = qz - pz
    e1x = bx - ax
    e1y = by - ay
    e1z = bz - az
    e2x = cx - ax
    e2y = cy - ay
    e2z = cz - az
    hx = dy * e2z - dz * e2y
    hy = dz * e2x - dx * e2z
    hz = dx * e2y - dy * e2x
    det = e1x * hx + e1y * hy + e1z * hz
    if abs(det) < 1e-300:
        return False
    idet = 1.0 / det
    sx = px - ax
    sy = py - ay
    sz = pz - az
    u = (sx * hx + sy * hy + sz * hz) * idet
    if u <= 0.0 or u >= 1.0:
        return False
    rx = sy * e1z - sz * e1y
    ry = sz * e1x - sx * e1z
    rz = sx * e1y - sy * e1x
    v = (dx * rx + dy * ry + dz * rz) * idet
    if v <= 0.0 or u + v >= 1.0:
        return False
    t = (e2x * rx + e2y * ry + e2z * rz) * idet
    return 0.0 < t < 1.0
