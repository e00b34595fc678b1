"""Public entry points of the simulator: validate once, run the compiled engine, wrap results.

Every argument is checked here, before any compiled code runs: a bad value raises ValueError naming the
parameter and its allowed range (numbers must be real numbers, not bools, strings or complex; counts must be
integral), so the engine itself assumes valid input.
"""

from __future__ import annotations

import functools
import math
import numbers
import reprlib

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
#: Per-trajectory compute budgets (status "budget" when one is spent); see docs/benchmarks.md for their cost.
DEFAULT_MAX_STEPS = 200_000
DEFAULT_MAX_IMPACTS = 2_000
DEFAULT_MAX_SLIDE_STEPS = 1_000_000
#: The largest value any count argument may take (steps, impacts, slide steps, recorded points).
MAX_COUNT = 10**9
#: Output arrays of one call may not exceed this many bytes (recorded impacts and trajectory points).
MAX_OUTPUT_BYTES = 2**32
#: Release speeds must stay below the speed of light (the simulator is Newtonian).
MAX_SPEED = 299_792_458.0  # m/s
_RTOL_MIN = 1e-14  # below it double precision cannot meet the tolerance


def _is_real_scalar(value) -> bool:
    """A real number: int, float or a numpy integer or floating scalar (or 0-d array), never a bool."""
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "fiu"
    return isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(value, (bool, np.bool_))


def _real(value, name: str) -> float:
    """``value`` as a float if it is a real number (not a bool, string, None or complex), else ValueError."""
    if not _is_real_scalar(value):
        raise ValueError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    return float(value)


def _count(value, name: str, lo: int, hi: int = MAX_COUNT) -> int:
    """``value`` as an int if it is an integral number in [lo, hi], else ValueError naming ``name``."""
    if not _is_real_scalar(value) or not math.isfinite(float(value)) or float(value) != math.floor(float(value)):
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    v = int(value)
    if not lo <= v <= hi:
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return v


def _numeric_array(value, name: str) -> np.ndarray:
    """``value`` as a float64 array if its entries are real numbers (no bools, strings, None or complex)."""
    if isinstance(value, np.ndarray):
        arr = value
        entries = arr.flat if arr.dtype.kind == "O" else ()
    else:
        try:
            arr = np.asarray(value)
            entries = np.asarray(value, dtype=object).flat  # a list may mix bools into numbers
        except (ValueError, TypeError) as exc:  # ragged nested sequences
            raise ValueError(f"{name} must be real numbers in a regular array: {exc}") from None
    if arr.dtype.kind not in "fiuO" or not all(_is_real_scalar(v) for v in entries):
        raise ValueError(f"{name} must be real numbers (not bools, strings, None or complex), "
                         f"got {reprlib.repr(value)}")
    return arr.astype(np.float64)


def _per_trajectory(value, n: int, name: str, lo: float, hi: float, hi_open: bool) -> np.ndarray:
    if _is_real_scalar(value):
        v = float(value)
        if math.isfinite(v) and lo <= v and (v < hi if hi_open else v <= hi):
            return np.full(n, v)
    arr = _numeric_array(value, name)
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
    arr = _numeric_array(values, name)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    if not np.isfinite(arr).all():
        j = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise ValueError(f"{name} must be finite (no NaN or infinity); row {j} is {arr[j]}")
    return np.ascontiguousarray(arr)


def _positive(value, name: str, upper: float = math.inf, lower: float | None = None) -> float:
    """``value`` as a float in (0, upper], or in [lower, upper] if ``lower`` is given; else ValueError."""
    v = _real(value, name)
    ok = math.isfinite(v) and v <= upper and (v > 0.0 if lower is None else v >= lower)
    if not ok:
        rng = f"(0, {upper}]" if lower is None else f"[{lower}, {upper}]"
        raise ValueError(f"{name} must be a finite number in {rng}, got {value!r}")
    return v


def simulate_batch(body: Body, positions, velocities, restitution=0.1, *, friction=0.0,
                   scale_height: float = DEFAULT_SCALE_HEIGHT, max_time: float = DEFAULT_MAX_TIME,
                   rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, max_step: float = 600.0,
                   escape_radius: float | None = None, impact_tolerance: float = 1e-9,
                   max_steps: int = DEFAULT_MAX_STEPS, max_impacts: int = DEFAULT_MAX_IMPACTS,
                   max_slide_steps: int = DEFAULT_MAX_SLIDE_STEPS, max_recorded_impacts: int = 32,
                   record_trajectory: bool = False, max_trajectory_points: int = 20_000,
                   n_threads: int | None = None) -> BatchResult:
    """Simulate N marker releases near ``body``, in parallel.

    Each trajectory ends "settled", "escaped", "timeout" (simulated time reached ``max_time``) or "budget"
    (one of its compute budgets ``max_steps``, ``max_impacts``, ``max_slide_steps`` was spent); see
    :mod:`tmgym.sim.engine`. The budgets are counts, so results never depend on the machine, and they bound
    the wall time of every release.

    Parameters
    ----------
    body : any :class:`~tmgym.bodies.Body` (ellipsoid or polyhedron).
    positions, velocities : (N, 3) release states in the body-fixed rotating frame (m, m/s;
        velocity relative to the rotating surface). Positions must lie outside the body and within
        ``escape_radius`` of its centre, speeds below the speed of light.
    restitution : coefficient of restitution e in [0, 1), a number or (N,).
    friction : Coulomb coefficient mu >= 0 at impacts and in the final slide, a number or (N,).
        0 (the paper's model) disables both.
    scale_height : settle once the expected rebound apex is below this (m, > 0).
    max_time : simulated-time limit (s, > 0); reaching it ends with status "timeout", and a marker
        settles only if at rest by then (settling_time <= max_time).
    rtol, atol : integrator tolerances (relative, in [1e-14, 1e-3]; absolute in SI units of each state
        component, > 0).
    max_step : largest integration step (s, > 0).
    escape_radius : radius (m) beyond which a marker with positive two-body energy has escaped;
        default 10 x the body's bounding radius; must exceed the bounding radius.
    impact_tolerance : impact points are located to this distance from the surface (m, in (0, 0.01]).
    max_steps : integration steps per trajectory, accepted and rejected (integer in [1, 1e9]).
    max_impacts : impacts per trajectory (integer in [1, 1e9]).
    max_slide_steps : steps of its friction slides together (integer in [1, 1e9]; a slide that lifts off is
        followed by flight and, maybe, another slide).
    max_recorded_impacts : impacts stored per trajectory (all are counted; integer >= 0).
    record_trajectory : store dense samples of each path (for plots), up to max_trajectory_points (integer >= 1).
        The stored impacts and points of one call may take at most MAX_OUTPUT_BYTES (4 GiB).
    n_threads : threads to use (an integer >= 1; default: all CPUs this process may use, which is also the most
        that run at once).
    """
    out = _run(body, positions, velocities, restitution, friction, scale_height, max_time, rtol, atol, max_step,
               escape_radius, impact_tolerance, max_steps, max_impacts, max_slide_steps, max_recorded_impacts,
               record_trajectory, max_trajectory_points, n_threads)
    return BatchResult.from_outputs(out, record_trajectory)


def _params(scale_height, max_time, rtol, atol, max_step, escape_radius, impact_tolerance, max_steps,
            max_impacts, max_slide_steps) -> SimParams:
    """Validated engine settings."""
    args = (scale_height, max_time, rtol, atol, max_step, escape_radius, impact_tolerance, max_steps, max_impacts,
            max_slide_steps)
    if all(_is_real_scalar(a) and not isinstance(a, np.ndarray) for a in args):  # hashable: the cache applies
        key = tuple((type(a), a) for a in args)
        return _cached_params(key)
    return _make_params(*args)


@functools.lru_cache(maxsize=64)
def _cached_params(key) -> SimParams:
    """:func:`_make_params`, cached (most runs reuse a handful of settings); keyed by type and value, so 2 and
    2.0 share nothing that could differ."""
    return _make_params(*(a for _, a in key))


def _make_params(scale_height, max_time, rtol, atol, max_step, escape_radius, impact_tolerance, max_steps,
                 max_impacts, max_slide_steps) -> SimParams:
    return SimParams(
        scale_height=_positive(scale_height, "scale_height"),
        max_time=_positive(max_time, "max_time"),
        rtol=_positive(rtol, "rtol", 1e-3, lower=_RTOL_MIN),
        atol=_positive(atol, "atol"),
        max_step=_positive(max_step, "max_step"),
        escape_radius=float(escape_radius),
        impact_tolerance=_positive(impact_tolerance, "impact_tolerance", 1e-2),
        max_steps=_count(max_steps, "max_steps", 1),
        max_impacts=_count(max_impacts, "max_impacts", 1),
        max_slide_steps=_count(max_slide_steps, "max_slide_steps", 1),
    )


def _allocate(n: int, k: int, m: int) -> Outputs:
    """Output arrays for n trajectories, k recorded impacts and m trajectory points each.

    Every array is C-contiguous whatever n is: the compiled engine is specialised on array layouts, so a
    strided view for n > 1 (and a contiguous one for n = 1) would compile the whole engine twice per body kind.
    The per-trajectory numbers share two blocks (rows of floats and of integers) to keep allocation cheap.
    """
    f = np.empty((6, n))
    i = np.zeros((4, n), np.int64)
    return Outputs(
        status_code=np.zeros(n, np.int8), settling_time=f[0], n_impacts=i[0],
        first_impact=np.empty((n, 3)), first_impact_time=f[1], final_position=np.empty((n, 3)),
        final_velocity=np.empty((n, 3)), final_tangential_speed=f[2], final_time=f[3],
        sliding_time=f[4], sliding_distance=f[5], n_steps=i[1], n_slide_steps=i[3],
        impacts=np.empty((n, k, IMPACT_FIELDS)), trajectory_points=np.zeros((n, m, TRAJ_FIELDS)),
        trajectory_length=i[2],
    )


def _check_output_size(n: int, k: int, m: int) -> None:
    """Refuse a call whose recorded impacts and trajectory points would take more than MAX_OUTPUT_BYTES."""
    size = 8 * n * (k * IMPACT_FIELDS + m * TRAJ_FIELDS)
    if size > MAX_OUTPUT_BYTES:
        raise ValueError(f"max_recorded_impacts = {k} and max_trajectory_points = {m} for {n} releases need "
                         f"{size / 2**30:.3g} GiB of output, more than the {MAX_OUTPUT_BYTES / 2**30:.3g} GiB allowed: "
                         f"record fewer impacts or points, or simulate in smaller batches")


def _run(body, positions, velocities, restitution, friction, scale_height, max_time, rtol, atol, max_step,
         escape_radius, impact_tolerance, max_steps, max_impacts, max_slide_steps, max_recorded_impacts,
         record_trajectory, max_trajectory_points, n_threads) -> Outputs:
    """Validate a batch, run the engine over it and return the raw output arrays."""
    if not isinstance(body, Body):
        raise ValueError(f"body must be a tmgym.bodies.Body, got {type(body).__name__}")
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
    _check_ranges(pos, vel, esc)
    params = _params(scale_height, max_time, rtol, atol, max_step, esc, impact_tolerance, max_steps, max_impacts,
                     max_slide_steps)
    k = _count(max_recorded_impacts, "max_recorded_impacts", 0)
    if not isinstance(record_trajectory, (bool, np.bool_)):
        raise ValueError(f"record_trajectory must be True or False, got {record_trajectory!r}")
    m = _count(max_trajectory_points, "max_trajectory_points", 1) if record_trajectory else 0
    threads = None if n_threads is None else _count(n_threads, "n_threads", 1)
    _check_output_size(n, k, m)
    model = body.kernel_model()
    out = _allocate(n, k, m)
    if n == 1:  # one compiled call checks the start and runs it (a call with a polyhedron's model costs ~10 us)
        j = run_range(model, pos, vel, e, mu, params, out, 0, 1)
    else:  # every start is checked before any runs
        j = first_inside(model, pos)
        if j < 0:
            run_chunked(lambda lo, hi: run_range(model, pos, vel, e, mu, params, out, lo, hi), n,
                        chunk=max(1, min(16, n // 8 or 1)), n_threads=threads)
    if j >= 0:
        raise ValueError(f"positions[{j}] = {pos[j]} is inside the body or on its surface: "
                         f"a release must start outside")
    return out


def _check_ranges(pos: np.ndarray, vel: np.ndarray, escape_radius: float) -> None:
    """Positions within the escape radius, speeds below the speed of light (ValueError naming the row)."""
    r = np.linalg.norm(pos, axis=1)
    far = np.flatnonzero(r >= escape_radius)
    if far.size:
        j = int(far[0])
        raise ValueError(f"positions[{j}] is {r[j]:.6g} m from the body's centre, not inside escape_radius "
                         f"{escape_radius:.6g} m: release closer or pass a larger escape_radius")
    speed = np.linalg.norm(vel, axis=1)
    fast = np.flatnonzero(speed >= MAX_SPEED)
    if fast.size:
        j = int(fast[0])
        raise ValueError(f"velocities[{j}] has speed {speed[j]:.6g} m/s; speeds must be below {MAX_SPEED:.0f} m/s")


def simulate(body: Body, position, velocity, restitution: float = 0.1, *, friction: float = 0.0,
             scale_height: float = DEFAULT_SCALE_HEIGHT, max_time: float = DEFAULT_MAX_TIME,
             rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, max_step: float = 600.0,
             escape_radius: float | None = None, impact_tolerance: float = 1e-9,
             max_steps: int = DEFAULT_MAX_STEPS, max_impacts: int = DEFAULT_MAX_IMPACTS,
             max_slide_steps: int = DEFAULT_MAX_SLIDE_STEPS, record_trajectory: bool = False,
             max_recorded_impacts: int = 1024, max_trajectory_points: int = 200_000) -> SimulationResult:
    """Simulate one release: a batch of one, so single and batch runs can never disagree.

    ``position`` and ``velocity`` are (3,) in the body-fixed frame; ``restitution`` and ``friction``
    are numbers; the other arguments are those of :func:`simulate_batch`.
    """
    pos = _numeric_array(position, "position")
    vel = _numeric_array(velocity, "velocity")
    if pos.shape != (3,):
        raise ValueError(f"position must have shape (3,), got {pos.shape}")
    if vel.shape != (3,):
        raise ValueError(f"velocity must have shape (3,), got {vel.shape}")
    for name, v in (("restitution", restitution), ("friction", friction)):
        if not _is_real_scalar(v):
            raise ValueError(f"{name} must be a real number for a single release, got {v!r}")
    out = _run(body, pos[None], vel[None], restitution, friction, scale_height, max_time, rtol, atol, max_step,
               escape_radius, impact_tolerance, max_steps, max_impacts, max_slide_steps, max_recorded_impacts,
               record_trajectory, max_trajectory_points, 1)
    return SimulationResult.from_outputs(out, 0, record_trajectory)
