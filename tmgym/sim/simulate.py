"""Public entry points of the simulator: validate once, run the compiled engine, wrap results."""

from __future__ import annotations

import functools
import math

import numpy as np

from .._parallel import run_chunked
from ..bodies.base import Body
from .engine import IMPACT_FIELDS, TRAJ_FIELDS, Outputs, SimParams, first_inside, run_range
from .results import BatchResult, SimulationResult

#: Defaults of the paper's model (SI).
DEFAULT_SCALE_HEIGHT = 0.02  # m
DEFAULT_MAX_TIME = 24 * 3600.0  # s
DEFAULT_RTOL = 1e-9
DEFAULT_ATOL = 1e-12


def _per_trajectory(value, n: int, name: str, lo: float, hi: float, hi_open: bool) -> np.ndarray:
    if isinstance(value, (int, float)):
        v = float(value)
        if math.isfinite(v) and lo <= v and (v < hi if hi_open else v <= hi):
            return np.full(n, v)
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a number or an array of shape ({n},), got shape {arr.shape}")
    bad = ~np.isfinite(arr) | (arr < lo) | ((arr >= hi) if hi_open else (arr > hi))
    if np.any(bad):
        j = int(np.flatnonzero(bad)[0])
        rng = f"[{lo}, {hi})" if hi_open else f"[{lo}, {hi}]"
        raise ValueError(f"{name} must lie in {rng}, got {arr[j]!r} (entry {j})")
    return np.ascontiguousarray(arr)


def _states(values, name: str) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    if not np.isfinite(arr).all():
        j = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise ValueError(f"{name} must be finite (no NaN or infinity); row {j} is {arr[j]}")
    return np.ascontiguousarray(arr)


def _positive(value: float, name: str, upper: float = math.inf) -> float:
    v = float(value)
    if not (math.isfinite(v) and 0.0 < v <= upper):
        raise ValueError(f"{name} must be a finite number in (0, {upper}], got {value!r}")
    return v


def simulate_batch(body: Body, positions, velocities, restitution=0.1, *, friction=0.0,
                   scale_height: float = DEFAULT_SCALE_HEIGHT, max_time: float = DEFAULT_MAX_TIME,
                   rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, max_step: float = 600.0,
                   escape_radius: float | None = None, impact_tolerance: float = 1e-9,
                   max_steps: int = 200_000, max_recorded_impacts: int = 32,
                   record_trajectory: bool = False, max_trajectory_points: int = 20_000,
                   n_threads: int | None = None) -> BatchResult:
    """Simulate N marker releases near ``body``, in parallel.

    Parameters
    ----------
    body : any :class:`~tmgym.bodies.Body` (ellipsoid or polyhedron).
    positions, velocities : (N, 3) release states in the body-fixed rotating frame (m, m/s;
        velocity relative to the rotating surface).
    restitution : coefficient of restitution e in [0, 1), a number or (N,).
    friction : Coulomb coefficient mu >= 0 at impacts and in the final slide, a number or (N,).
        0 (the paper's model) disables both.
    scale_height : settle once the expected rebound apex is below this (m).
    max_time : simulated-time limit (s); reaching it ends with status "timeout".
    rtol, atol : integrator tolerances (relative; absolute in SI units of each state component).
    max_step : largest integration step (s).
    escape_radius : radius (m) beyond which a marker with positive two-body energy has escaped;
        default 10 x the body's bounding radius.
    impact_tolerance : impact points are located to this distance from the surface (m).
    max_steps : step budget per trajectory (status "timeout" when spent): no call can hang.
    max_recorded_impacts : impacts stored per trajectory (all are counted).
    record_trajectory : store dense samples of each path (for plots), up to max_trajectory_points.
    n_threads : threads to use (default: all CPUs this process may use).
    """
    out = _run(body, positions, velocities, restitution, friction, scale_height, max_time, rtol, atol, max_step,
               escape_radius, impact_tolerance, max_steps, max_recorded_impacts, record_trajectory,
               max_trajectory_points, n_threads)
    return BatchResult.from_outputs(out, record_trajectory)


@functools.lru_cache(maxsize=64)
def _params(scale_height, max_time, rtol, atol, max_step, escape_radius, impact_tolerance, max_steps) -> SimParams:
    """Validated engine settings (cached: most runs reuse a handful of settings)."""
    return SimParams(
        scale_height=_positive(scale_height, "scale_height"),
        max_time=_positive(max_time, "max_time"),
        rtol=_positive(rtol, "rtol", 1e-3),
        atol=_positive(atol, "atol"),
        max_step=_positive(max_step, "max_step"),
        escape_radius=escape_radius,
        impact_tolerance=_positive(impact_tolerance, "impact_tolerance", 1e-2),
        max_steps=int(_positive(max_steps, "max_steps")),
        max_slide_steps=1_000_000,
    )


def _allocate(n: int, k: int, m: int) -> Outputs:
    """Output arrays for n trajectories, k recorded impacts and m trajectory points each.

    The per-trajectory numbers share two blocks (floats and integers) to keep allocation cheap.
    """
    f = np.empty((n, 16))
    i = np.zeros((n, 3), np.int64)
    return Outputs(
        status_code=np.zeros(n, np.int8), settling_time=f[:, 0], n_impacts=i[:, 0],
        first_impact=f[:, 1:4], first_impact_time=f[:, 4], final_position=f[:, 5:8],
        final_velocity=f[:, 8:11], final_tangential_speed=f[:, 11], final_time=f[:, 12],
        sliding_time=f[:, 13], sliding_distance=f[:, 14], n_steps=i[:, 1],
        impacts=np.empty((n, k, IMPACT_FIELDS)), trajectory_points=np.zeros((n, m, TRAJ_FIELDS)),
        trajectory_length=i[:, 2],
    )


def _run(body, positions, velocities, restitution, friction, scale_height, max_time, rtol, atol, max_step,
         escape_radius, impact_tolerance, max_steps, max_recorded_impacts, record_trajectory,
         max_trajectory_points, n_threads) -> Outputs:
    """Validate a batch, run the engine over it and return the raw output arrays."""
    if not isinstance(body, Body):
        raise TypeError(f"body must be a tmgym.bodies.Body, got {type(body).__name__}")
    pos = _states(positions, "positions")
    vel = _states(velocities, "velocities")
    if vel.shape != pos.shape:
        raise ValueError(f"velocities must have the same shape as positions {pos.shape}, got {vel.shape}")
    n = pos.shape[0]
    e = _per_trajectory(restitution, n, "restitution", 0.0, 1.0, hi_open=True)
    mu = _per_trajectory(friction, n, "friction", 0.0, math.inf, hi_open=True)
    esc = 10.0 * body.bounding_radius if escape_radius is None else _positive(escape_radius, "escape_radius")
    if esc <= body.bounding_radius:
        raise ValueError(f"escape_radius must exceed the body's bounding radius {body.bounding_radius:.6g} m, "
                         f"got {esc!r}")
    params = _params(scale_height, max_time, rtol, atol, max_step, esc, impact_tolerance, max_steps)
    k = int(_positive(max_recorded_impacts, "max_recorded_impacts"))
    m = int(_positive(max_trajectory_points, "max_trajectory_points")) if record_trajectory else 0
    model = body.kernel_model()
    out = _allocate(n, k, m)
    if n == 1:  # one compiled call checks the start and runs it (a call with a polyhedron's model costs ~10 us)
        j = run_range(model, pos, vel, e, mu, params, out, 0, 1)
    else:  # every start is checked before any runs
        j = first_inside(model, pos)
        if j < 0:
            run_chunked(lambda lo, hi: run_range(model, pos, vel, e, mu, params, out, lo, hi), n,
                        chunk=max(1, min(16, n // 8 or 1)), n_threads=n_threads)
    if j >= 0:
        raise ValueError(f"positions[{j}] = {pos[j]} is inside the body or on its surface: "
                         f"a release must start outside")
    return out


def simulate(body: Body, position, velocity, restitution: float = 0.1, *, friction: float = 0.0,
             scale_height: float = DEFAULT_SCALE_HEIGHT, max_time: float = DEFAULT_MAX_TIME,
             rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, max_step: float = 600.0,
             escape_radius: float | None = None, impact_tolerance: float = 1e-9, max_steps: int = 200_000,
             record_trajectory: bool = False, max_recorded_impacts: int = 1024,
             max_trajectory_points: int = 200_000) -> SimulationResult:
    """Simulate one release: a batch of one, so single and batch runs can never disagree.

    ``position`` and ``velocity`` are (3,) in the body-fixed frame; ``restitution`` and ``friction``
    are numbers; the other arguments are those of :func:`simulate_batch`.
    """
    pos = np.asarray(position, dtype=np.float64)
    vel = np.asarray(velocity, dtype=np.float64)
    if pos.shape != (3,):
        raise ValueError(f"position must have shape (3,), got {pos.shape}")
    if vel.shape != (3,):
        raise ValueError(f"velocity must have shape (3,), got {vel.shape}")
    for name, v in (("restitution", restitution), ("friction", friction)):
        if not isinstance(v, (int, float)) and np.ndim(v) != 0:
            raise ValueError(f"{name} must be a number for a single release")
    out = _run(body, pos[None], vel[None], restitution, friction, scale_height, max_time, rtol, atol, max_step,
               escape_radius, impact_tolerance, max_steps, max_recorded_impacts, record_trajectory,
               max_trajectory_points, 1)
    return SimulationResult.from_outputs(out, 0, record_trajectory)
