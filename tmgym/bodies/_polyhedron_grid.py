"""Evaluation of the precomputed near-body field (built by :mod:`tmgym.bodies.field_grid`).

The field is a tricubic Hermite interpolant of the potential on a nested set of lattices, plus the
exact terms of the few facets and edges next to a cell (see that module). Here: which cell (the
integrator's "piece") holds a point, how far a step may go on one piece, the field of a cell's formula
(:func:`hermite_eval` plus :func:`near_terms`), and the nearest facet from a cell's sorted near list,
which makes the surface function cheap near the body.

Exports: ``PIECE_MARGIN``, ``STEP_MARGIN``, ``grid_cell``, ``grid_piece``, ``piece_cell``,
``piece_reach``, ``grid_step_piece``, ``grid_field``, ``grid_field_on``, ``hermite_eval``, ``near_terms``,
``face_edge_owners``, ``closest_in_cell``, ``signed_listed``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._polyhedron_direct import UNDER_SOLID_ANGLE, continuation, edge_log, segment_field_gradient, solid_angle
from ._polyhedron_spatial import closest_point_triangle, feature_normal, signed_distance


@njit(cache=True, inline="always")
def _grid_locate(p, x: float, y: float, z: float):
    """(lattice index over all levels, level, u, v, w in [0, 1]) of the finest active cell holding the point;
    index -1 if none covers it."""
    for lev in range(p.grid_h.shape[0]):
        h = p.grid_h[lev]
        fx = (x - p.grid_origin[lev, 0]) / h
        fy = (y - p.grid_origin[lev, 1]) / h
        fz = (z - p.grid_origin[lev, 2]) / h
        nx = p.grid_dims[lev, 0]
        ny = p.grid_dims[lev, 1]
        nz = p.grid_dims[lev, 2]
        if not (fx >= 0.0 and fy >= 0.0 and fz >= 0.0 and fx <= nx and fy <= ny and fz <= nz):
            continue
        ix = min(int(fx), nx - 1)
        iy = min(int(fy), ny - 1)
        iz = min(int(fz), nz - 1)
        index = p.grid_cell_offset[lev] + (iz * ny + iy) * nx + ix
        if p.grid_cell_slot[index] >= 0:
            return index, lev, fx - ix, fy - iy, fz - iz
    return -1, -1, 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def grid_cell(p, x: float, y: float, z: float):
    """(active cell index, level, u, v, w local coordinates in [0, 1]); cell -1 if none covers the point."""
    index, lev, u, v, w = _grid_locate(p, x, y, z)
    if index < 0:
        return -1, -1, 0.0, 0.0, 0.0
    return p.grid_cell_slot[index], lev, u, v, w


#: how far (fraction of a cell) a step's stages may leave the cell they started in and still use its formula
PIECE_MARGIN = 0.1


#: how far (fraction of a cell) past its cell the predicted path of a step may end (grid_step_piece): within
#: PIECE_MARGIN, with room for the stages' departure from that prediction (a stage that still leaves the
#: margin takes its own cell's formula, as accurate, and at worst costs a rejected step)
STEP_MARGIN = 0.08


@njit(cache=True, inline="always")
def grid_piece(p, x: float, y: float, z: float) -> int:
    """The lattice index (over all levels) of the finest active cell holding the point, -1 if none.

    The precomputed field is smooth inside a cell and jumps (slightly) at its faces; the integrator
    evaluates every stage of a step on the piece its start point is in (:func:`grid_field_on`), so no
    step straddles a jump.
    """
    index, _, _, _, _ = _grid_locate(p, x, y, z)
    return index


@njit(cache=True, inline="always")
def piece_cell(p, piece: int):
    """(level, ix, iy, iz) of the cell with lattice index ``piece`` (from grid_piece)."""
    lev = 0
    while lev + 1 < p.grid_h.shape[0] and p.grid_cell_offset[lev + 1] <= piece:
        lev += 1
    flat = piece - p.grid_cell_offset[lev]
    nx = p.grid_dims[lev, 0]
    ny = p.grid_dims[lev, 1]
    return lev, flat % nx, (flat // nx) % ny, flat // (nx * ny)


@njit(cache=True, inline="always")
def _axis_exit(q0: float, v: float, a: float, lo: float, hi: float, t_max: float) -> float:
    """First time in (0, t_max] at which q0 + v t + a t^2 / 2 leaves [lo, hi] (q0 inside), else t_max."""
    t = t_max
    for bound in (hi, lo):
        c = q0 - bound  # roots of a t^2 / 2 + v t + c
        if a == 0.0:
            if v != 0.0 and 0.0 < -c / v < t:
                t = -c / v
            continue
        disc = v * v - 2.0 * a * c
        if disc < 0.0:
            continue
        q = -0.5 * (v + math.copysign(math.sqrt(disc), v))  # the stable pair: q / (a / 2) and c / q
        if q != 0.0:
            for r in (q / (0.5 * a), c / q):
                if 0.0 < r < t:
                    t = r
    return t


@njit(cache=True)
def piece_reach(p, piece: int, x, y, z, vx, vy, vz, ax, ay, az, h: float) -> float:
    """How long within h the path x + v t + a t^2 / 2 stays within STEP_MARGIN of the cell ``piece``; -1 if the
    point itself is not that close to it."""
    lev, ix, iy, iz = piece_cell(p, piece)
    hl = p.grid_h[lev]
    m = STEP_MARGIN * hl
    ox = p.grid_origin[lev, 0] + ix * hl - m
    oy = p.grid_origin[lev, 1] + iy * hl - m
    oz = p.grid_origin[lev, 2] + iz * hl - m
    w = hl + 2.0 * m
    if not (ox <= x <= ox + w and oy <= y <= oy + w and oz <= z <= oz + w):
        return -1.0
    t = _axis_exit(x, vx, ax, ox, ox + w, h)
    t = _axis_exit(y, vy, ay, oy, oy + w, t)
    return _axis_exit(z, vz, az, oz, oz + w, t)


@njit(cache=True, _nrt=False)
def grid_step_piece(p, piece: int, x, y, z, vx, vy, vz, ax, ay, az, h: float):
    """(piece, step) for an integration step of at most h from the point, with velocity v and acceleration a.

    A step's stages all use one cell's formula, and the field jumps (by the interpolation error) where cells
    meet: a step whose stages fall on two formulas is rejected until it fits in one, several times over. So
    the step ends where its path, x + v t + a t^2 / 2, leaves the cell by STEP_MARGIN, and the cell is the one
    among the current piece, the point's own cell and the cell the path enters next that the path stays near
    longest. (-1, h) where no cell covers the point.
    """
    best = piece
    reach = -1.0
    if piece >= 0:
        reach = piece_reach(p, piece, x, y, z, vx, vy, vz, ax, ay, az, h)
        if reach >= h:
            return piece, h
    own = grid_piece(p, x, y, z)
    if own < 0:
        return own, h
    if own != piece:
        r = piece_reach(p, own, x, y, z, vx, vy, vz, ax, ay, az, h)
        if r > reach:
            best = own
            reach = r
    if reach >= h:
        return best, h
    t = reach * (1.0 + 1e-6) + 1e-9
    nxt = grid_piece(p, x + (vx + 0.5 * ax * t) * t, y + (vy + 0.5 * ay * t) * t, z + (vz + 0.5 * az * t) * t)
    if nxt >= 0 and nxt != best:
        r = piece_reach(p, nxt, x, y, z, vx, vy, vz, ax, ay, az, h)
        if r > reach:
            best = nxt
            reach = r
    if reach < 1e-6 * h:  # only by rounding at a cell face: no cut, the stages fall back to their own cells
        return own, h
    return best, reach


@njit(cache=True)
def grid_field_on(p, piece: int, x: float, y: float, z: float):
    """grid_field on the cell ``piece`` (from grid_piece) if the point lies within PIECE_MARGIN of it, else
    (or with piece -1) on the point's own cell. The cell's formula (interpolant plus its exact near terms) is smooth, and a
    margin of a tenth of a cell keeps it within the grid's accuracy (measure_error checks it).

    A point that no cell covers but inside the body lies below the grid's inner band, where a trial stage of a
    long step that crosses the surface can land. It gets the piece's formula continued, not the direct sum
    (~100 times the cost): only the exterior is physical, and the engine re-integrates up to the crossing."""
    if piece < 0:
        return grid_field(p, x, y, z)
    lev, ix, iy, iz = piece_cell(p, piece)
    h = p.grid_h[lev]
    u = (x - p.grid_origin[lev, 0]) / h - ix
    v = (y - p.grid_origin[lev, 1]) / h - iy
    w = (z - p.grid_origin[lev, 2]) / h - iz
    cell = p.grid_cell_slot[piece]
    lo = -PIECE_MARGIN
    hi = 1.0 + PIECE_MARGIN
    if not (lo <= u <= hi and lo <= v <= hi and lo <= w <= hi):
        own, own_lev, ou, ov, ow = grid_cell(p, x, y, z)
        if own >= 0:
            cell, h, u, v, w = own, p.grid_h[own_lev], ou, ov, ow
        elif not signed_distance(p, x, y, z) < 0.0:
            return False, 0.0, 0.0, 0.0, 0.0
    val, gx, gy, gz = _cell_field(p, cell, h, u, v, w, x, y, z)
    return True, val, gx, gy, gz


@njit(cache=True)
def grid_field(p, x: float, y: float, z: float):
    """(covered, U, gx, gy, gz) from the precomputed field; covered is False outside it."""
    cell, lev, u, v, w = grid_cell(p, x, y, z)
    if cell < 0:
        return False, 0.0, 0.0, 0.0, 0.0
    val, gx, gy, gz = _cell_field(p, cell, p.grid_h[lev], u, v, w, x, y, z)
    return True, val, gx, gy, gz


@njit(cache=True)
def _cell_field(p, cell: int, h: float, u: float, v: float, w: float, x: float, y: float, z: float):
    """(U, gx, gy, gz) in SI units from one cell's formula: its interpolant plus its exact near terms."""
    val, gx, gy, gz = hermite_eval(p, cell, h, u, v, w)
    if p.cell_edge_ptr[cell + 1] > p.cell_edge_ptr[cell]:
        nu, nx, ny, nz = near_terms(p, cell, x, y, z)
        val += nu
        gx += nx
        gy += ny
        gz += nz
    k = p.g_rho
    return k * val, k * gx, k * gy, k * gz


@njit(cache=True, inline="always")
def _hermite(t):
    t2 = t * t
    t3 = t2 * t
    # value bases at 0 and 1, slope bases at 0 and 1, and their derivatives in t
    return (2.0 * t3 - 3.0 * t2 + 1.0, -2.0 * t3 + 3.0 * t2, t3 - 2.0 * t2 + t, t3 - t2,
            6.0 * t2 - 6.0 * t, -6.0 * t2 + 6.0 * t, 3.0 * t2 - 4.0 * t + 1.0, 3.0 * t2 - 2.0 * t)


@njit(cache=True)
def hermite_eval(p, cell: int, h: float, u: float, v: float, w: float):
    """Tricubic Hermite interpolant of the stored potential (per unit G rho) and its exact gradient."""
    bu = _hermite(u)
    bv = _hermite(v)
    bw = _hermite(w)
    # B[end][kind]: kind 0 value basis, 1 slope basis (times h); D = d/dt
    val = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    nd = p.node_data  # indexed in place: a row view per corner costs more than the arithmetic
    corners = p.cell_corners
    for corner in range(8):
        a = corner & 1
        b = (corner >> 1) & 1
        c = (corner >> 2) & 1
        row = corners[cell, corner]
        # 1D factors: value basis (Fa0), slope basis (Fa1), and derivatives
        fu0 = bu[a]
        fu1 = bu[2 + a] * h
        du0 = bu[4 + a]
        du1 = bu[6 + a] * h
        fv0 = bv[b]
        fv1 = bv[2 + b] * h
        dv0 = bv[4 + b]
        dv1 = bv[6 + b] * h
        fw0 = bw[c]
        fw1 = bw[2 + c] * h
        dw0 = bw[4 + c]
        dw1 = bw[6 + c] * h
        # data: U, Ux, Uy, Uz, Uxy, Uxz, Uyz, Uxyz  <-> (p, q, r) = 000, 100, 010, 001, 110, 101, 011, 111
        c000 = nd[row, 0]
        c100 = nd[row, 1]
        c010 = nd[row, 2]
        c001 = nd[row, 3]
        c110 = nd[row, 4]
        c101 = nd[row, 5]
        c011 = nd[row, 6]
        c111 = nd[row, 7]
        # Contract over w first: A_pq = sum_r c_pqr Fw_r
        a00 = c000 * fw0 + c001 * fw1
        a10 = c100 * fw0 + c101 * fw1
        a01 = c010 * fw0 + c011 * fw1
        a11 = c110 * fw0 + c111 * fw1
        b00 = c000 * dw0 + c001 * dw1
        b10 = c100 * dw0 + c101 * dw1
        b01 = c010 * dw0 + c011 * dw1
        b11 = c110 * dw0 + c111 * dw1
        # then over v
        s0 = a00 * fv0 + a01 * fv1  # p = 0
        s1 = a10 * fv0 + a11 * fv1  # p = 1
        t0 = a00 * dv0 + a01 * dv1
        t1 = a10 * dv0 + a11 * dv1
        q0 = b00 * fv0 + b01 * fv1
        q1 = b10 * fv0 + b11 * fv1
        val += s0 * fu0 + s1 * fu1
        gx += s0 * du0 + s1 * du1
        gy += t0 * fu0 + t1 * fu1
        gz += q0 * fu0 + q1 * fu1
    return val, gx / h, gy / h, gz / h


@njit(cache=True, _nrt=False)
def near_terms(p, cell: int, x: float, y: float, z: float):
    """Potential and its exact gradient (per unit G rho) of the cell's near edges and faces, term by term.

    Edge term 1/2 q L (q = r.E.r) has gradient -E r L + 1/2 q grad L; face term -1/2 d^2 w has
    gradient n d w - 1/2 d^2 grad w (the extra parts cancel only in the full sum).

    Just below a face (:func:`face_under`) the face's solid angle is taken 4 pi lower: the exterior field
    continued through that face (U_in + 2 pi d^2, as :func:`add_continuation`), so the field has no jump of
    its Hessian at the surface, where a step that crosses it puts trial stages. The interpolated
    remainder (the direct sum less these terms) is the same either way.
    """
    vt = p.vertices
    u = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    w_under = UNDER_SOLID_ANGLE
    d_under = 0.0
    f_under = -1
    for m in range(p.cell_face_ptr[cell], p.cell_face_ptr[cell + 1]):
        f = p.cell_faces[m]
        a = p.faces[f, 0]
        b = p.faces[f, 1]
        c = p.faces[f, 2]
        ax = vt[a, 0] - x
        ay = vt[a, 1] - y
        az = vt[a, 2] - z
        bx = vt[b, 0] - x
        by = vt[b, 1] - y
        bz = vt[b, 2] - z
        cx = vt[c, 0] - x
        cy = vt[c, 1] - y
        cz = vt[c, 2] - z
        ra = math.sqrt(ax * ax + ay * ay + az * az)
        rb = math.sqrt(bx * bx + by * by + bz * bz)
        rc = math.sqrt(cx * cx + cy * cy + cz * cz)
        w = solid_angle(ax, ay, az, ra, bx, by, bz, rb, cx, cy, cz, rc)
        nx = p.face_normals[f, 0]
        ny = p.face_normals[f, 1]
        nz = p.face_normals[f, 2]
        d = p.face_offsets[f] - (nx * x + ny * y + nz * z)
        if w > w_under:
            w_under = w
            d_under = d
            f_under = f
        u -= 0.5 * d * d * w
        gx += nx * d * w
        gy += ny * d * w
        gz += nz * d * w
        x1, y1, z1 = segment_field_gradient(ax, ay, az, ra, bx, by, bz, rb)
        x2, y2, z2 = segment_field_gradient(bx, by, bz, rb, cx, cy, cz, rc)
        x3, y3, z3 = segment_field_gradient(cx, cy, cz, rc, ax, ay, az, ra)
        hd = 0.5 * d * d
        gx -= hd * (x1 + x2 + x3)
        gy -= hd * (y1 + y2 + y3)
        gz -= hd * (z1 + z2 + z3)
        # Each near edge is a side of a near face: its term is added once, by the face that owns it here,
        # from the vertex offsets already at hand.
        own = p.cell_face_owns[m]
        if own & 1:
            u, gx, gy, gz = _add_edge_term(p, p.face_edges[f, 0], u, gx, gy, gz, ax, ay, az, ra, bx, by, bz, rb)
        if own & 2:
            u, gx, gy, gz = _add_edge_term(p, p.face_edges[f, 1], u, gx, gy, gz, bx, by, bz, rb, cx, cy, cz, rc)
        if own & 4:
            u, gx, gy, gz = _add_edge_term(p, p.face_edges[f, 2], u, gx, gy, gz, cx, cy, cz, rc, ax, ay, az, ra)
    if f_under >= 0:  # just below face f_under: the exterior field continued through it (w_f -> w_f - 4 pi)
        du, ex, ey, ez = continuation(p, f_under, -d_under)
        u += du
        gx += ex
        gy += ey
        gz += ez
    return u, gx, gy, gz


@njit(cache=True, inline="always")
def _add_edge_term(p, e: int, u, gx, gy, gz, rx, ry, rz, ri, sx, sy, sz, rj):
    """(u, gx, gy, gz) plus the potential and gradient (per unit G rho) of edge e's term 1/2 q L_e, from the
    offsets of its two ends."""
    du, ex, ey, ez = _edge_term(p, e, rx, ry, rz, ri, sx, sy, sz, rj)
    return u + du, gx + ex, gy + ey, gz + ez


@njit(cache=True, inline="always")
def _edge_term(p, e: int, rx, ry, rz, ri, sx, sy, sz, rj):
    """Potential and gradient (per unit G rho) of edge e's term 1/2 q L_e, from the offsets of its two ends."""
    le = p.edge_lengths[e]
    L = edge_log(ri, rj, le)
    ed = p.edge_dyads
    ex = ed[e, 0] * rx + ed[e, 3] * ry + ed[e, 4] * rz
    ey = ed[e, 3] * rx + ed[e, 1] * ry + ed[e, 5] * rz
    ez = ed[e, 4] * rx + ed[e, 5] * ry + ed[e, 2] * rz
    q = rx * ex + ry * ey + rz * ez
    gx = -ex * L
    gy = -ey * L
    gz = -ez * L
    s = ri + rj
    den = s * s - le * le
    if den > 1e-300 and ri > 0.0 and rj > 0.0:
        c = q * le / den  # 1/2 q * 2 le / den
        gx += c * (rx / ri + sx / rj)
        gy += c * (ry / ri + sy / rj)
        gz += c * (rz / ri + sz / rj)
    return 0.5 * q * L, gx, gy, gz


@njit(cache=True)
def face_edge_owners(face_ptr, cell_faces, edge_ptr, cell_edges, face_edges, n_edges: int) -> np.ndarray:
    """``cell_face_owns``: in each cell with near terms, bit k of a face's entry says that the face adds the term
    of its k-th edge; each edge of the cell's edge list is added by the first face in the list that has it."""
    own = np.zeros(cell_faces.shape[0], dtype=np.int8)
    listed = np.full(n_edges, -1, dtype=np.int64)
    taken = np.full(n_edges, -1, dtype=np.int64)
    for cell in range(face_ptr.shape[0] - 1):
        for j in range(edge_ptr[cell], edge_ptr[cell + 1]):
            listed[cell_edges[j]] = cell
        if edge_ptr[cell + 1] == edge_ptr[cell]:
            continue
        for m in range(face_ptr[cell], face_ptr[cell + 1]):
            f = cell_faces[m]
            bits = 0
            for k in range(3):
                e = face_edges[f, k]
                if listed[e] == cell and taken[e] != cell:
                    taken[e] = cell
                    bits |= 1 << k
            own[m] = bits
    return own


@njit(cache=True)
def closest_in_cell(p, cell, x, y, z):
    """nearest_facet over the cell's near faces (same tie rule); face -1 if none is within sd_cap."""
    return _closest_listed(p, p.cell_face_ptr[cell], p.cell_face_ptr[cell + 1], x, y, z)


@njit(cache=True, _nrt=False)
def _closest_listed(p, start, stop, x, y, z):
    """The search of :func:`closest_in_cell` over list entries start..stop-1 (within ``p.sd_cap``).

    The lists are sorted by distance from the cell centre, so the search stops at the first face whose
    lower bound (``reach``) exceeds the best so far (or the cap); a face's bounding sphere skips it when it
    cannot win either. (Not inlined, so ``p`` should be the engine's borrowed pointer: tmgym._borrow.)
    """
    cell_faces = p.cell_faces
    reach = p.cell_face_reach
    spheres = p.face_spheres
    faces = p.faces
    vt = p.vertices
    normals = p.face_normals
    cap = p.sd_cap
    best = cap * cap * (1.0 + 1e-12)
    best_score = -np.inf
    bf = -1
    bx = 0.0
    by = 0.0
    bz = 0.0
    bfeat = 0
    for m in range(start, stop):
        if reach[m] * reach[m] > best:
            break  # this face and the rest of the sorted list are farther than the best so far
        f = cell_faces[m]
        a = faces[f, 0]
        dp = (x - vt[a, 0]) * normals[f, 0] + (y - vt[a, 1]) * normals[f, 1] + (z - vt[a, 2]) * normals[f, 2]
        if dp * dp > best:
            continue  # farther than the best so far from the face's plane, so from the face
        sx = x - spheres[f, 0]
        sy = y - spheres[f, 1]
        sz = z - spheres[f, 2]
        lb = math.sqrt(sx * sx + sy * sy + sz * sz) - spheres[f, 3]
        if lb > 0.0 and lb * lb > best:
            continue
        b = faces[f, 1]
        c = faces[f, 2]
        cx, cy, cz, feat = closest_point_triangle(x, y, z, vt[a, 0], vt[a, 1], vt[a, 2], vt[b, 0], vt[b, 1],
                                                  vt[b, 2], vt[c, 0], vt[c, 1], vt[c, 2])
        dx = x - cx
        dy = y - cy
        dz = z - cz
        d2 = dx * dx + dy * dy + dz * dz
        score = dx * normals[f, 0] + dy * normals[f, 1] + dz * normals[f, 2]
        tie = bf >= 0 and abs(d2 - best) <= 1e-12 * max(best, 1e-300)
        if (d2 < best and not tie) or (tie and score > best_score):
            if d2 < best:
                best = d2
            best_score = score
            bf = f
            bx = cx
            by = cy
            bz = cz
            bfeat = feat
    return bf, bx, by, bz, bfeat, best


@njit(cache=True, _nrt=False)
def signed_listed(p, start, stop, sgn, x, y, z) -> float:
    """Signed distance from a cell's list (see :func:`_closest_listed`); sd_cap * sgn when no face is within the
    cap, NaN when that leaves the side unknown (sgn == 0)."""
    f, cx, cy, cz, feat, d2 = _closest_listed(p, start, stop, x, y, z)
    if f < 0:
        return p.sd_cap * sgn if sgn != 0 else math.nan
    if d2 == 0.0:
        return 0.0
    nx, ny, nz = feature_normal(p.face_normals, p.faces, p.vertex_pseudo, p.edge_pseudo, p.face_edges, f, feat)
    d = math.sqrt(d2)
    return d if (x - cx) * nx + (y - cy) * ny + (z - cz) * nz >= 0.0 else -d
