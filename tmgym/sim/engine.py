"""The compiled trajectory engine: flight, impacts, settling, sliding, escape.

One function, :func:`run_range`, simulates trajectories lo..hi-1 of a batch and writes into
preallocated output arrays; the Python layer (:mod:`tmgym.sim.simulate`) validates input, spreads
chunks over threads and wraps the arrays into result objects. Kernels assume valid input.

Phases of one trajectory
------------------------
1. Flight: adaptive Dormand-Prince 5(4) in the rotating frame, each step on one smooth piece of the
   body's field (a precomputed field's grid cell, :func:`tmgym.bodies.kernel.step_piece`), ending
   before its path leaves that piece.
2. Impact: the first zero of the body's surface function along the step's dense output is
   bracketed and bisected on the interpolant, then polished by Newton iterations on *exact*
   re-integrations from the step start; where Newton stalls (a grazing crossing, v_n ~ 0) a
   bisection on exact re-integrations finishes it, so every impact state carries the full
   integrator accuracy (|distance to surface| < ``impact_tolerance``). If no exact re-integration
   is inside the body (the interpolant dipped in, the path did not), the step is retried at half
   length. The rebound is eq. (4) with the local outward normal, plus an optional Coulomb
   friction impulse (tangential impulse <= mu x normal impulse). The marker is then lifted just
   outside the surface (along the normal of the facet it is nearest to, again if a concave
   crease leaves it inside another facet).
3. Settling (the paper's rule): after each rebound the expected apex h_r = v_n'^2 / (2 g_n), with
   g_n the effective gravity along -n at the impact point. Once h_r < scale_height the marker is
   trapped: settling time = impact time + the geometric series of the remaining hops,
   2 v_n' / (g_n (1 - e)). Where g_n <= 0 (the centrifugal force outweighs gravity along n, e.g.
   on a fast rotator) the rule cannot fire, and a marker skimming the surface is held on it only
   by the Coriolis force of its own motion; there the same rule uses the full normal
   acceleration a_n = g_n - 2 omega (v' x z) . n of the rebound velocity v' (without this a
   Coriolis-pressed marker chatters with ever smaller hops until a budget is spent).
   With friction mu > 0 the remaining hops' impulses brake the tangential speed, then the marker
   slides on the surface under Coulomb friction until at rest: its speed falls below 1e-7 m/s
   where static friction holds it on its facet, or (a concave crease or pit, where several facets
   hold it and a single facet's rule never does) friction has stopped it and it has restarted
   8 times within 1 mm, and the last facets it slid on hold it by statics (normal reactions >= 0,
   the pull along the crease line within friction).
   Where the net acceleration (Coriolis included) turns away from the surface, nothing presses the
   marker on it: it lifts off and flies on (for example flung from a fast rotator's long end).
   The slides' time and distance are added. The status is "settled" only if the marker is at rest by
   these rules no later than ``max_time`` (settling_time <= max_time always).
4. Other endings: escape (beyond ``escape_radius`` with positive two-body energy in the inertial
   frame, so in the point-mass limit it never returns); time-out (simulated time reaches
   ``max_time``: in flight, in the tail of hops (the settling time would pass max_time) or in a
   slide still moving at max_time); budget (the trajectory's compute budget is spent: ``max_steps``
   integration steps, accepted and rejected, ``max_impacts`` impacts, or ``max_slide_steps`` steps
   of its slides). Budgets are counts, so results never depend on the machine; they bound the wall
   time of any release (docs/benchmarks.md gives the cost per step, impact and slide step).
   Unsettled trajectories report the last simulated state, NaN settling time.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from .._borrow import borrowed
from ..bodies.kernel import field_piece, gravity, step_piece, surface_distance, surface_function, surface_normal
from .integrator import derivative_on, dopri5_step, hermite_position

SETTLED = 0
ESCAPED = 1
TIMEOUT = 2
BUDGET = 3
STATUS_NAMES = ("settled", "escaped", "timeout", "budget")

IMPACT_FIELDS = 13  # time, point(3), velocity_in(3), velocity_out(3), normal(3)
TRAJ_FIELDS = 7  # time, state(6)
_DENSE_SAMPLES = 4  # points per step, step end included, for crossing detection and trajectories
_LIFTS = 16  # lifts off the surface after a rebound, at most (the first always; more only in a concave crease)
_REST_SPEED = 1e-7  # m/s: a sliding marker slower than this is at rest if friction holds it
_CREASE_RESTARTS = 8  # restarts from rest within _CREASE_RADIUS that make a crease (or pit) hold the marker
_CREASE_RADIUS = 1e-3  # m
_LIFTOFF = -1  # a slide's ending (never a status): the surface no longer presses on the marker, it flies again


class SimParams(NamedTuple):
    """Scalar settings shared by a batch (SI units)."""

    scale_height: float
    max_time: float
    rtol: float
    atol: float
    max_step: float
    escape_radius: float
    impact_tolerance: float
    max_steps: int
    max_impacts: int
    max_slide_steps: int


class Outputs(NamedTuple):
    """Per-trajectory output arrays (N leading); filled by :func:`run_range`."""

    status_code: np.ndarray  # (N,) int8
    settling_time: np.ndarray  # (N,)
    n_impacts: np.ndarray  # (N,) int64
    first_impact: np.ndarray  # (N, 3)
    first_impact_time: np.ndarray  # (N,)
    final_position: np.ndarray  # (N, 3)
    final_velocity: np.ndarray  # (N, 3)
    final_tangential_speed: np.ndarray  # (N,)
    final_time: np.ndarray  # (N,)
    sliding_time: np.ndarray  # (N,)
    sliding_distance: np.ndarray  # (N,)
    n_steps: np.ndarray  # (N,) int64
    n_slide_steps: np.ndarray  # (N,) int64
    impacts: np.ndarray  # (N, K, 13)
    trajectory_points: np.ndarray  # (N, M, 7); M = 0 when not recorded
    trajectory_length: np.ndarray  # (N,) int64


@njit(cache=True, nogil=True)
def _record_point(out, i: int, t: float, x: float, y: float, z: float, vx: float, vy: float, vz: float) -> None:
    m = out.trajectory_length[i]
    if m < out.trajectory_points.shape[1]:
        row = out.trajectory_points[i, m]
        row[0] = t
        row[1] = x
        row[2] = y
        row[3] = z
        row[4] = vx
        row[5] = vy
        row[6] = vz
        out.trajectory_length[i] = m + 1


@njit(cache=True, nogil=True)
def _locate_impact(model, piece, y0, f0, y1, f1, g1, h, s_lo, s_hi, p, k, tmp, ycross, fcross):
    """Step length to the first crossing in (s_lo, s_hi] of the step, with its exact state in (ycross, fcross).

    The Illinois variant of regula falsi on the dense output (superlinear; a bisection step whenever
    it stalls) brackets the root; Newton on exact re-integrations from y0 then polishes it, and where
    Newton stalls (v_n ~ 0 at a grazing crossing) bisection on exact re-integrations between the
    longest step known to end outside and the shortest known to end inside finishes it. Returns -1
    when no exact re-integration ends inside (the dense output dipped in, the path did not).
    g1 is the surface function at the step's end y1.
    """
    speed = math.sqrt(y0[3] ** 2 + y0[4] ** 2 + y0[5] ** 2) + math.sqrt(y1[3] ** 2 + y1[4] ** 2 + y1[5] ** 2)
    qx, qy, qz = hermite_position(y0, f0, y1, f1, h, s_lo)
    g_lo = surface_function(model, qx, qy, qz)
    qx, qy, qz = hermite_position(y0, f0, y1, f1, h, s_hi)
    g_hi = surface_function(model, qx, qy, qz)
    side = 0
    s_new = s_hi
    for it in range(60):
        width = s_hi - s_lo
        if width * h * speed < 0.1 * p.impact_tolerance:
            break
        s_new = s_hi - g_hi * width / (g_hi - g_lo) if g_lo > g_hi else 0.5 * (s_lo + s_hi)
        if not (s_lo < s_new < s_hi) or it % 8 == 7:  # out of the bracket, or a safeguard bisection
            s_new = 0.5 * (s_lo + s_hi)
        qx, qy, qz = hermite_position(y0, f0, y1, f1, h, s_new)
        g_new = surface_function(model, qx, qy, qz)
        if abs(g_new) < 0.1 * p.impact_tolerance:
            break
        if g_new > 0.0:
            s_lo = s_new
            g_lo = g_new
            if side == -1:
                g_hi *= 0.5  # Illinois: the end kept twice in a row counts half
            side = -1
        else:
            s_hi = s_new
            g_hi = g_new
            if side == 1:
                g_lo *= 0.5
            side = 1
    else:
        s_new = 0.5 * (s_lo + s_hi)
    hc = s_new * h
    h_out = 0.0  # a step length whose exact end is outside (y0 is)
    h_in = h if g1 <= 0.0 else -1.0  # one whose exact end is inside or on the surface; -1: none known yet
    for _ in range(8):
        dopri5_step(model, piece, y0, f0, hc, k, tmp, ycross, fcross, p.rtol, p.atol)
        d = surface_distance(model, ycross[0], ycross[1], ycross[2])
        if abs(d) < p.impact_tolerance:
            return hc
        if d > 0.0:
            if hc > h_out and (h_in < 0.0 or hc < h_in):
                h_out = hc
        elif h_in < 0.0 or hc < h_in:
            h_in = hc
        nx, ny, nz = surface_normal(model, ycross[0], ycross[1], ycross[2])
        vn = nx * ycross[3] + ny * ycross[4] + nz * ycross[5]
        if vn > -1e-12:
            break
        hc = min(max(hc - d / vn, 0.0), h)
    if h_in < 0.0:
        return -1.0
    for _ in range(64):
        hc = 0.5 * (h_out + h_in)
        if not (h_out < hc < h_in):
            break
        dopri5_step(model, piece, y0, f0, hc, k, tmp, ycross, fcross, p.rtol, p.atol)
        d = surface_distance(model, ycross[0], ycross[1], ycross[2])
        if abs(d) < p.impact_tolerance:
            return hc
        if d > 0.0:
            h_out = hc
        else:
            h_in = hc
    # The bracket is down to rounding: its inside end is the crossing.
    dopri5_step(model, piece, y0, f0, h_in, k, tmp, ycross, fcross, p.rtol, p.atol)
    return h_in


@njit(cache=True, nogil=True)
def _crease_holds(n1, n2, ax, ay, az, mu):
    """Whether two facets (unit normals n1, n2) meeting in a crease hold a marker under acceleration a: their
    normal reactions l1, l2 >= 0 carry -a but for its part along the crease line e, which friction must carry,
    |a . e| <= mu (l1 + l2). Parallel normals are no crease (False)."""
    ex = n1[1] * n2[2] - n1[2] * n2[1]
    ey = n1[2] * n2[0] - n1[0] * n2[2]
    ez = n1[0] * n2[1] - n1[1] * n2[0]
    le = math.sqrt(ex * ex + ey * ey + ez * ez)
    if le < 1e-9:
        return False
    ex /= le
    ey /= le
    ez /= le
    ae = ax * ex + ay * ey + az * ez
    rx = -(ax - ae * ex)
    ry = -(ay - ae * ey)
    rz = -(az - ae * ez)
    c = n1[0] * n2[0] + n1[1] * n2[1] + n1[2] * n2[2]
    r1 = rx * n1[0] + ry * n1[1] + rz * n1[2]
    r2 = rx * n2[0] + ry * n2[1] + rz * n2[2]
    det = 1.0 - c * c
    l1 = (r1 - c * r2) / det
    l2 = (r2 - c * r1) / det
    return l1 >= 0.0 and l2 >= 0.0 and abs(ae) <= mu * (l1 + l2)


@njit(cache=True, nogil=True)
def _contacts_hold(normals, ax, ay, az, mu):
    """Whether the last three facets under a marker (rows of ``normals``) hold it under acceleration a at rest: any two of them as a crease (:func:`_crease_holds`), or all three as a pit whose normal reactions
    alone carry -a (Cramer's rule, every reaction >= 0)."""
    for i in range(3):
        for j in range(i + 1, 3):
            if _crease_holds(normals[i], normals[j], ax, ay, az, mu):
                return True
    a0 = normals[0]
    a1 = normals[1]
    a2 = normals[2]
    # det [a0 a1 a2] (normals as columns) and the reactions of -a
    det = (a0[0] * (a1[1] * a2[2] - a1[2] * a2[1]) - a1[0] * (a0[1] * a2[2] - a0[2] * a2[1])
           + a2[0] * (a0[1] * a1[2] - a0[2] * a1[1]))
    if abs(det) < 1e-9:
        return False
    bx = -ax
    by = -ay
    bz = -az
    l0 = (bx * (a1[1] * a2[2] - a1[2] * a2[1]) - a1[0] * (by * a2[2] - bz * a2[1])
          + a2[0] * (by * a1[2] - bz * a1[1])) / det
    l1 = (a0[0] * (by * a2[2] - bz * a2[1]) - bx * (a0[1] * a2[2] - a0[2] * a2[1])
          + a2[0] * (a0[1] * bz - a0[2] * by)) / det
    l2 = (a0[0] * (a1[1] * bz - a1[2] * by) - a1[0] * (a0[1] * bz - a0[2] * by)
          + bx * (a0[1] * a1[2] - a0[2] * a1[1])) / det
    return l0 >= 0.0 and l1 >= 0.0 and l2 >= 0.0


@njit(cache=True, nogil=True)
def _slide(model, i, p, mu, pos, vel, t, max_steps, out):
    """Coulomb sliding on the surface from time t until at rest, lift-off, ``max_time`` or ``max_steps`` steps.

    Returns (sliding time, distance, end time, code, steps) with code SETTLED (at rest, velocity zero), _LIFTOFF
    (the net acceleration, Coriolis included, points off the surface: no normal force holds the marker, which
    flies on from ``pos``, ``vel``), TIMEOUT (still moving at max_time) or BUDGET (the steps spent). While the
    surface presses on it the marker stays on the surface: each
    explicit step moves it in the tangent plane under the tangential part of gravity + centrifugal +
    Coriolis and kinetic friction mu N (N the normal load), then projects it back onto the surface. A stop
    inside a step is resolved exactly; the marker is at rest when slower than _REST_SPEED and static
    friction holds it on its facet (|a_t| <= mu N), or when friction has stopped it and it has had to restart
    _CREASE_RESTARTS times within _CREASE_RADIUS and the last facets it slid on hold it together
    (:func:`_contacts_hold`): a concave crease or pit, where each facet alone would let it slide into the next
    one and back. A crease that does not hold it (the pull along the crease line beats friction) lets it go on.
    """
    w = model.omega
    t0 = t
    dist = 0.0
    code = BUDGET
    steps = 0
    restarts = 0
    ax0 = pos[0]
    ay0 = pos[1]
    az0 = pos[2]
    contact_normals = np.zeros((3, 3))  # the last three distinct facet normals under the marker (a ring)
    last = 0
    for _ in range(max_steps):
        nx, ny, nz = surface_normal(model, pos[0], pos[1], pos[2])
        if nx * contact_normals[last, 0] + ny * contact_normals[last, 1] + nz * contact_normals[last, 2] < 1.0 - 1e-12:
            last = (last + 1) % 3
            contact_normals[last, 0] = nx
            contact_normals[last, 1] = ny
            contact_normals[last, 2] = nz
        gx, gy, gz = gravity(model, pos[0], pos[1], pos[2])
        ax = gx + w * w * pos[0] + 2.0 * w * vel[1]
        ay = gy + w * w * pos[1] - 2.0 * w * vel[0]
        az = gz
        an = ax * nx + ay * ny + az * nz
        vn = vel[0] * nx + vel[1] * ny + vel[2] * nz
        vel[0] -= vn * nx
        vel[1] -= vn * ny
        vel[2] -= vn * nz
        if an > 0.0:
            code = _LIFTOFF
            break
        normal_force = -an
        atx = ax - an * nx
        aty = ay - an * ny
        atz = az - an * nz
        at = math.sqrt(atx * atx + aty * aty + atz * atz)
        speed = math.sqrt(vel[0] ** 2 + vel[1] ** 2 + vel[2] ** 2)
        fric = mu * normal_force
        if speed < _REST_SPEED:
            if at <= fric:
                vel[0] = 0.0
                vel[1] = 0.0
                vel[2] = 0.0
                code = SETTLED
                break
            # a restart from a stop (friction brought it to rest: v = 0 exactly), which the facet does not hold:
            # count those near the first one. A slow start from rest (v != 0, still below _REST_SPEED) is no
            # restart: under a net pull of 1e-9 m/s^2 a marker creeps on, it is not held.
            if speed == 0.0:
                if restarts > 0 and (pos[0] - ax0) ** 2 + (pos[1] - ay0) ** 2 + (pos[2] - az0) ** 2 <= _CREASE_RADIUS ** 2:
                    restarts += 1
                else:
                    restarts = 1
                    ax0 = pos[0]
                    ay0 = pos[1]
                    az0 = pos[2]
            speed = 0.0
            if restarts >= _CREASE_RESTARTS and _contacts_hold(contact_normals, ax, ay, az, mu):
                vel[0] = 0.0
                vel[1] = 0.0
                vel[2] = 0.0
                code = SETTLED
                break
        if t >= p.max_time:
            code = TIMEOUT
            break
        steps += 1
        # Step: resolve the stop with ~50 steps and move at most 1 cm per step.
        decel = fric + at + 1e-15
        dt = min(1.0, max(speed, 1e-4) / decel / 50.0, 0.01 / max(speed, 1e-9))
        dt = min(max(dt, 1e-3), p.max_time - t)
        if speed > 0.0:
            fx = -fric * vel[0] / speed
            fy = -fric * vel[1] / speed
            fz = -fric * vel[2] / speed
        else:
            fx = -fric * atx / at
            fy = -fric * aty / at
            fz = -fric * atz / at
        nvx = vel[0] + (atx + fx) * dt
        nvy = vel[1] + (aty + fy) * dt
        nvz = vel[2] + (atz + fz) * dt
        if speed > 0.0 and nvx * vel[0] + nvy * vel[1] + nvz * vel[2] <= 0.0:
            # friction would reverse the motion within the step: it stops here
            tstop = speed / max(fric - (atx * vel[0] + aty * vel[1] + atz * vel[2]) / speed, 1e-15)
            tstop = min(tstop, dt)
            pos[0] += 0.5 * vel[0] * tstop
            pos[1] += 0.5 * vel[1] * tstop
            pos[2] += 0.5 * vel[2] * tstop
            dist += 0.5 * speed * tstop
            t += tstop
            vel[0] = 0.0
            vel[1] = 0.0
            vel[2] = 0.0
        else:
            mx = 0.5 * (vel[0] + nvx) * dt
            my = 0.5 * (vel[1] + nvy) * dt
            mz = 0.5 * (vel[2] + nvz) * dt
            pos[0] += mx
            pos[1] += my
            pos[2] += mz
            dist += math.sqrt(mx * mx + my * my + mz * mz)
            vel[0] = nvx
            vel[1] = nvy
            vel[2] = nvz
            t += dt
        d = surface_distance(model, pos[0], pos[1], pos[2])
        mx2, my2, mz2 = surface_normal(model, pos[0], pos[1], pos[2])
        pos[0] -= d * mx2
        pos[1] -= d * my2
        pos[2] -= d * mz2
        if out.trajectory_points.shape[1] > 0:
            _record_point(out, i, t, pos[0], pos[1], pos[2], vel[0], vel[1], vel[2])
    return t - t0, dist, t, code, steps


@njit(cache=True, nogil=True)
def _run_one(model, i: int, pos0, vel0, e: float, mu: float, p: SimParams, out: Outputs) -> None:
    y0 = np.empty(6)
    f0 = np.empty(6)
    y1 = np.empty(6)
    f1 = np.empty(6)
    yc = np.empty(6)
    fc = np.empty(6)
    tmp = np.empty(6)
    k = np.empty((5, 6))
    for j in range(3):
        y0[j] = pos0[j]
        y0[3 + j] = vel0[j]
    # Every stage of a step takes gravity from one piece of the field (kernel.step_piece picks it and cuts
    # the step at its edge), so a precomputed field's small jumps between grid cells never fall inside a step.
    piece = field_piece(model, y0[0], y0[1], y0[2])
    derivative_on(model, piece, y0, f0)
    w = model.omega
    t = 0.0
    h = min(10.0, p.max_step)
    n_imp = 0
    steps = 0
    slide_steps = 0
    status = TIMEOUT
    settle_t = math.nan
    slide_t = 0.0
    slide_d = 0.0
    vt_final = math.nan
    record = out.trajectory_points.shape[1] > 0
    kmax = out.impacts.shape[1]
    out.first_impact[i, 0] = math.nan
    out.first_impact[i, 1] = math.nan
    out.first_impact[i, 2] = math.nan
    out.first_impact_time[i] = math.nan
    if record:
        _record_point(out, i, 0.0, y0[0], y0[1], y0[2], y0[3], y0[4], y0[5])
    g0 = surface_function(model, y0[0], y0[1], y0[2])
    rejected = False
    while True:
        if t >= p.max_time:
            status = TIMEOUT
            break
        if steps >= p.max_steps:
            status = BUDGET
            break
        h = min(h, p.max_step, p.max_time - t)
        h_want = h
        nxt, h = step_piece(model, piece, y0, f0, h)  # the step stays on one piece of the field
        if nxt != piece:
            piece = nxt
            derivative_on(model, piece, y0, f0)
        err = dopri5_step(model, piece, y0, f0, h, k, tmp, y1, f1, p.rtol, p.atol)
        steps += 1
        if not (err <= 1.0):
            fac = 0.2 if not math.isfinite(err) else max(0.2, 0.9 * err ** -0.2)
            h *= fac
            rejected = True
            continue
        # Accepted. No growth right after a rejection (Hairer, Norsett & Wanner I, II.4): it would only be
        # rejected again.
        grow = 1.0 if rejected else 5.0
        rejected = False
        # Look for the first sample of the dense output that is inside the body.
        g1 = surface_function(model, y1[0], y1[1], y1[2])
        s_lo = 0.0
        s_hi = -1.0
        travel = h * (math.sqrt(y0[3] ** 2 + y0[4] ** 2 + y0[5] ** 2) + math.sqrt(y1[3] ** 2 + y1[4] ** 2 + y1[5] ** 2))
        if g1 <= 0.0 or g0 + g1 < travel:  # the surface function is 1-Lipschitz: a dip needs a path of g0 + g1
            for m in range(1, _DENSE_SAMPLES + 1):
                s = m / _DENSE_SAMPLES
                if m == _DENSE_SAMPLES:
                    gs = g1
                else:
                    qx, qy, qz = hermite_position(y0, f0, y1, f1, h, s)
                    gs = surface_function(model, qx, qy, qz)
                if gs <= 0.0:
                    s_hi = s
                    break
                s_lo = s
        if s_hi > 0.0:
            hc = _locate_impact(model, piece, y0, f0, y1, f1, g1, h, s_lo, s_hi, p, k, tmp, yc, fc)
            if hc < 0.0:  # the dense output dipped into the body, the exact path did not: a shorter step resolves it
                h *= 0.5
                rejected = True
                continue
            t_hit = t + hc
            if record:
                for m in range(1, _DENSE_SAMPLES):
                    s = m / _DENSE_SAMPLES
                    if s * h < hc:
                        qx, qy, qz = hermite_position(y0, f0, y1, f1, h, s)
                        _record_point(out, i, t + s * h, qx, qy, qz, math.nan, math.nan, math.nan)
            nx, ny, nz = surface_normal(model, yc[0], yc[1], yc[2])
            vx, vy, vz = yc[3], yc[4], yc[5]
            vn = nx * vx + ny * vy + nz * vz
            vtx = vx - vn * nx
            vty = vy - vn * ny
            vtz = vz - vn * nz
            vt = math.sqrt(vtx * vtx + vty * vty + vtz * vtz)
            if vn < 0.0:
                jn = -(1.0 + e) * vn  # normal impulse per unit mass
                if mu > 0.0 and vt > 0.0:
                    scale = max(vt - mu * jn, 0.0) / vt
                    vtx *= scale
                    vty *= scale
                    vtz *= scale
                    vt *= scale
                vn_out = -e * vn
            else:  # grazing exit: keep the normal component
                vn_out = vn
            ox = vtx + vn_out * nx
            oy = vty + vn_out * ny
            oz = vtz + vn_out * nz
            if n_imp < kmax:
                r = out.impacts[i, n_imp]
                r[0] = t_hit
                r[1] = yc[0]
                r[2] = yc[1]
                r[3] = yc[2]
                r[4] = vx
                r[5] = vy
                r[6] = vz
                r[7] = ox
                r[8] = oy
                r[9] = oz
                r[10] = nx
                r[11] = ny
                r[12] = nz
            if n_imp == 0:
                out.first_impact[i, 0] = yc[0]
                out.first_impact[i, 1] = yc[1]
                out.first_impact[i, 2] = yc[2]
                out.first_impact_time[i] = t_hit
            n_imp += 1
            # Effective gravity along -n at the impact point, and the expected rebound apex.
            gx, gy, gz = gravity(model, yc[0], yc[1], yc[2])
            gn = -((gx + w * w * yc[0]) * nx + (gy + w * w * yc[1]) * ny + gz * nz)
            if gn <= 0.0:  # only the Coriolis force of the rebound can press the marker onto the surface here
                gn -= 2.0 * w * (oy * nx - ox * ny)
            for j in range(3):
                y0[j] = yc[j]
            y0[3] = ox
            y0[4] = oy
            y0[5] = oz
            t = t_hit
            if record:
                _record_point(out, i, t, y0[0], y0[1], y0[2], ox, oy, oz)
            if gn > 0.0 and vn_out * vn_out / (2.0 * gn) < p.scale_height:
                tail = 2.0 * vn_out / (gn * (1.0 - e)) if e < 1.0 else 0.0
                if t + tail > p.max_time:  # the hops would outlast the time limit
                    status = TIMEOUT
                    break
                status = SETTLED
                settle_t = t + tail
                if mu > 0.0:
                    # The tail's normal impulses (1+e) v_n' / (1-e) brake the tangential speed.
                    if vt > 0.0:
                        scale = max(vt - mu * (1.0 + e) * vn_out / (1.0 - e), 0.0) / vt
                    else:
                        scale = 0.0
                    y0[3] = vtx * scale
                    y0[4] = vty * scale
                    y0[5] = vtz * scale
                    dt_slide, d_slide, t, code, n_slide = _slide(model, i, p, mu, y0[0:3], y0[3:6], settle_t,
                                                                 p.max_slide_steps - slide_steps, out)
                    slide_t += dt_slide
                    slide_d += d_slide
                    slide_steps += n_slide
                    if code != _LIFTOFF:
                        status = code
                        settle_t = t if code == SETTLED else math.nan
                        vt_final = math.sqrt(y0[3] ** 2 + y0[4] ** 2 + y0[5] ** 2)
                        break
                    # lifted off: fly on from the slide's end (lifted below like a rebound)
                    status = TIMEOUT
                    settle_t = math.nan
                    nx, ny, nz = surface_normal(model, y0[0], y0[1], y0[2])
                    gn = 0.0
                else:
                    vt_final = vt
                    t = settle_t
                    break
            if n_imp >= p.max_impacts:
                status = BUDGET
                break
            # Lift the marker to the outside of the surface (by at most the impact tolerance) and fly on; in a
            # concave crease that can leave it inside the neighbouring facet: lift again along that one's normal.
            d = surface_distance(model, y0[0], y0[1], y0[2])
            push = max(-d, 0.0) + 1e-9
            y0[0] += push * nx
            y0[1] += push * ny
            y0[2] += push * nz
            for _ in range(_LIFTS - 1):
                d = surface_distance(model, y0[0], y0[1], y0[2])
                if d > 0.0:
                    break
                lx, ly, lz = surface_normal(model, y0[0], y0[1], y0[2])
                y0[0] += (1e-9 - d) * lx
                y0[1] += (1e-9 - d) * ly
                y0[2] += (1e-9 - d) * lz
            piece = field_piece(model, y0[0], y0[1], y0[2])
            derivative_on(model, piece, y0, f0)
            g0 = surface_function(model, y0[0], y0[1], y0[2])
            # Resolve the next hop: at most a fifth of its ballistic duration per step.
            if gn > 0.0 and vn_out > 0.0:
                h = min(h, 0.2 * 2.0 * vn_out / gn)
            else:
                h = min(h, 1.0)
            continue
        # No crossing in this step: advance.
        if record:
            for m in range(1, _DENSE_SAMPLES):
                qx, qy, qz = hermite_position(y0, f0, y1, f1, h, m / _DENSE_SAMPLES)
                _record_point(out, i, t + h * m / _DENSE_SAMPLES, qx, qy, qz, math.nan, math.nan, math.nan)
            _record_point(out, i, t + h, y1[0], y1[1], y1[2], y1[3], y1[4], y1[5])
        t += h
        for j in range(6):
            y0[j] = y1[j]
            f0[j] = f1[j]
        g0 = g1
        r2 = y0[0] ** 2 + y0[1] ** 2 + y0[2] ** 2
        if r2 > p.escape_radius * p.escape_radius:
            # two-body energy of the inertial velocity v + omega x r
            ivx = y0[3] - w * y0[1]
            ivy = y0[4] + w * y0[0]
            energy = 0.5 * (ivx * ivx + ivy * ivy + y0[5] ** 2) - model.gm / math.sqrt(r2)
            if energy > 0.0:
                status = ESCAPED
                break
        fac = grow if err == 0.0 else min(grow, max(0.2, 0.9 * err ** -0.2))
        if h < h_want:  # cut short at the edge of its piece: the next may go back to the size proposed before
            fac = max(fac, min(h_want / h, 5.0 if err == 0.0 else 0.9 * err ** -0.2))
        h *= fac
    out.status_code[i] = status
    out.settling_time[i] = settle_t
    out.n_impacts[i] = n_imp
    out.final_position[i, 0] = y0[0]
    out.final_position[i, 1] = y0[1]
    out.final_position[i, 2] = y0[2]
    out.final_velocity[i, 0] = y0[3]
    out.final_velocity[i, 1] = y0[4]
    out.final_velocity[i, 2] = y0[5]
    out.final_tangential_speed[i] = vt_final
    out.final_time[i] = t
    out.sliding_time[i] = slide_t
    out.sliding_distance[i] = slide_d
    out.n_steps[i] = steps
    out.n_slide_steps[i] = slide_steps


@njit(cache=True, nogil=True)
def run_range(model, positions, velocities, restitution, friction, p: SimParams, out: Outputs,
              lo: int, hi: int) -> int:
    """Simulate trajectories lo..hi-1 of a batch (other inputs already validated) and return -1; or, simulating
    nothing, return the index of the first of them that starts on or inside the surface."""
    m = borrowed(model)  # no reference counting of the body's arrays in the hot loop (tmgym._borrow)
    j = _first_inside(m, positions, lo, hi)
    if j >= 0:
        return j
    for i in range(lo, hi):
        _run_one(m, i, positions[i], velocities[i], restitution[i], friction[i], p, out)
    return -1


@njit(cache=True, nogil=True)
def _first_inside(model, positions, lo: int, hi: int) -> int:
    for i in range(lo, hi):
        if surface_function(model, positions[i, 0], positions[i, 1], positions[i, 2]) <= 0.0:
            return i
    return -1


@njit(cache=True, nogil=True)
def first_inside(model, positions) -> int:
    """Index of the first position on or inside the surface, or -1."""
    # np.int64(0), not a literal 0: run_range's call has int64 bounds, and one specialisation serves both
    return _first_inside(borrowed(model), positions, np.int64(0), positions.shape[0])
