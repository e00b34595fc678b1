"""Drop-tower test analysis: the spring ejector (eqs. 19-20) and restitution from a tracked trajectory.

In the paper's microgravity tests (its Figs. 13-14) a spring throws the marker at a plate and a video
camera tracks it. The coefficient of restitution is the ratio of the slopes of the rebound and the
approach line of the position-time track. :func:`estimate_restitution` fits both lines at once as a
continuous hinge (the marker does not jump at the impact) with a robust loss, drops the points that
are still far off, refits by least squares and propagates the parameter covariance into e.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares


def _positive(value: float, name: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def _non_negative(value: float, name: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v >= 0.0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return v


def spring_ejection_speed(spring_constant: float, mass: float, x_compressed: float, x_released: float) -> float:
    """Eq. (20): speed (m/s) v = sqrt(k/m (x1^2 - x0^2)) that the spring gives plate plus marker.

    spring_constant k (N/m); mass m (kg) of marker plus movable plate; x_compressed x1 (m), the spring's
    deflection at the lower stopper; x_released x0 (m), at the upper stopper (0 <= x0 < x1). From energy
    conservation (eq. 19), neglecting drag and the spring's own mass.
    """
    k = _positive(spring_constant, "spring_constant")
    m = _positive(mass, "mass")
    x1 = _positive(x_compressed, "x_compressed")
    x0 = _non_negative(x_released, "x_released")
    if not x0 < x1:
        raise ValueError(f"x_released must be smaller than x_compressed (got x0={x0!r} >= x1={x1!r})")
    return math.sqrt(k / m * (x1 * x1 - x0 * x0))


def spring_compression_for_speed(speed: float, spring_constant: float, mass: float, x_released: float) -> float:
    """Inverse of eq. (20): the compression x1 (m) that ejects mass m at ``speed`` (m/s)."""
    v = _positive(speed, "speed")
    k = _positive(spring_constant, "spring_constant")
    m = _positive(mass, "mass")
    x0 = _non_negative(x_released, "x_released")
    return math.sqrt(m * v * v / k + x0 * x0)


@dataclass(frozen=True)
class RestitutionEstimate:
    """Result of :func:`estimate_restitution`; speeds in the track's units per second, 1-sigma errors.

    restitution e = -v_out / v_in; approach_velocity v_in and rebound_velocity v_out are the signed
    slopes; impact_time and impact_position locate the hinge; noise_sigma is the scatter of the inliers
    about the fit; inliers marks the points used in the final fit.
    """

    restitution: float
    restitution_sigma: float
    approach_velocity: float
    approach_velocity_sigma: float
    rebound_velocity: float
    rebound_velocity_sigma: float
    impact_time: float
    impact_time_sigma: float
    impact_position: float
    noise_sigma: float
    inliers: np.ndarray

    @property
    def n_outliers(self) -> int:
        return int((~self.inliers).sum())


def _hinge(params: np.ndarray, t: np.ndarray) -> np.ndarray:
    t_c, x_c, v_in, v_out = params
    dt = t - t_c
    return x_c + np.where(dt < 0.0, v_in * dt, v_out * dt)


def _jacobian(params: np.ndarray, t: np.ndarray) -> np.ndarray:
    t_c, _, v_in, v_out = params
    dt = t - t_c
    before = dt < 0.0
    jac = np.empty((t.size, 4))
    jac[:, 0] = np.where(before, -v_in, -v_out)
    jac[:, 1] = 1.0
    jac[:, 2] = np.where(before, dt, 0.0)
    jac[:, 3] = np.where(before, 0.0, dt)
    return jac


def _noise_scale(x: np.ndarray) -> float:
    """Robust noise sigma from second differences (blind to straight lines and a few bad points)."""
    d2 = np.diff(x, 2)
    return 1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0)


def _linear_hinge(t: np.ndarray, x: np.ndarray, t_c: float, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dt = t - t_c
    a = np.column_stack([np.ones_like(t), np.minimum(dt, 0.0), np.maximum(dt, 0.0)])
    sw = np.sqrt(weights)
    coef, *_ = np.linalg.lstsq(a * sw[:, None], x * sw, rcond=None)
    return coef, x - a @ coef


def estimate_restitution(times, positions, *, impact_time: float | None = None, outlier_threshold: float = 4.0,
                         min_points_per_side: int = 3) -> RestitutionEstimate:
    """Restitution from a tracked position-time series of one bounce, with its 1-sigma uncertainty.

    times (s), strictly increasing, and positions (any length unit, along the approach line) of the same
    length. The hinge time is fitted unless ``impact_time`` is given. Points whose residual exceeds
    ``outlier_threshold`` robust sigmas are dropped before the final least-squares fit.
    """
    t = np.asarray(times, dtype=float)
    x = np.asarray(positions, dtype=float)
    k = int(min_points_per_side)
    if k < 2:
        raise ValueError(f"min_points_per_side must be >= 2, got {min_points_per_side!r}")
    if t.ndim != 1 or x.shape != t.shape:
        raise ValueError(f"times and positions must be 1-D of equal length, got {t.shape} and {x.shape}")
    if t.size < 2 * k + 2:
        raise ValueError(f"need at least {2 * k + 2} samples (min_points_per_side={k}), got {t.size}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise ValueError("times and positions must be finite")
    if np.any(np.diff(t) <= 0.0):
        raise ValueError("times must be strictly increasing")
    thr = _positive(outlier_threshold, "outlier_threshold")
    if impact_time is not None:
        impact_time = float(impact_time)
        if not (t[k - 1] < impact_time < t[-k]):
            raise ValueError(f"impact_time must leave {k} samples on each side: in ({t[k - 1]!r}, {t[-k]!r}), "
                             f"got {impact_time!r}")

    sigma0 = _noise_scale(x)
    if not sigma0 > 0.0:
        sigma0 = 1e-9 * (np.ptp(x) + 1.0)

    # 1. Hinge time: coarse scan with a Huber-reweighted linear fit at each candidate.
    def robust_cost(t_c: float) -> tuple[float, np.ndarray]:
        w = np.ones_like(t)
        for _ in range(3):
            coef, r = _linear_hinge(t, x, t_c, w)
            a = np.abs(r) / (1.345 * sigma0)
            w = np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-300))
        a = np.abs(r) / (1.345 * sigma0)
        return float(np.sum(np.where(a <= 1.0, 0.5 * a * a, a - 0.5))), coef

    if impact_time is None:
        candidates = np.linspace(t[k - 1], t[-k], min(60, t.size))[1:-1]
        costs = [robust_cost(tc)[0] for tc in candidates]
        t_c0 = float(candidates[int(np.argmin(costs))])
    else:
        t_c0 = impact_time
    coef0 = robust_cost(t_c0)[1]
    p0 = np.array([t_c0, *coef0])

    # 2. Robust nonlinear refinement, 3. outlier rejection, 4. plain least squares on the inliers.
    free = slice(0, 4) if impact_time is None else slice(1, 4)

    def fit(params, mask, loss):
        def resid(q):
            p = params.copy()
            p[free] = q
            return _hinge(p, t[mask]) - x[mask]

        def jac(q):
            p = params.copy()
            p[free] = q
            return _jacobian(p, t[mask])[:, free]

        sol = least_squares(resid, params[free], jac=jac, loss=loss, f_scale=1.345 * sigma0, method="trf")
        out = params.copy()
        out[free] = sol.x
        return out

    everything = np.ones(t.size, dtype=bool)
    p = fit(p0, everything, "huber")
    for _ in range(3):
        r = _hinge(p, t) - x
        scale = 1.4826 * np.median(np.abs(r))
        inliers = np.abs(r) <= thr * max(scale, 1e-300)
        if (t[inliers] < p[0]).sum() < k or (t[inliers] >= p[0]).sum() < k:
            raise ValueError(f"fewer than min_points_per_side={k} usable samples on one side of the impact")
        p = fit(p, inliers, "linear")

    r = _hinge(p, t[inliers]) - x[inliers]
    dof = inliers.sum() - (p.size if impact_time is None else p.size - 1)
    noise = math.sqrt(float(r @ r) / dof)
    j = _jacobian(p, t[inliers])[:, free]
    cov_free = noise**2 * np.linalg.inv(j.T @ j)
    cov = np.zeros((4, 4))
    cov[free, free] = cov_free
    t_c, x_c, v_in, v_out = p
    if v_in == 0.0:
        raise ValueError("the approach line is flat: no approach speed to scale the rebound by")
    e = -v_out / v_in
    grad = np.array([0.0, 0.0, v_out / v_in**2, -1.0 / v_in])
    return RestitutionEstimate(
        restitution=float(e), restitution_sigma=float(math.sqrt(grad @ cov @ grad)),
        approach_velocity=float(v_in), approach_velocity_sigma=float(math.sqrt(cov[2, 2])),
        rebound_velocity=float(v_out), rebound_velocity_sigma=float(math.sqrt(cov[3, 3])),
        impact_time=float(t_c), impact_time_sigma=float(math.sqrt(cov[0, 0])), impact_position=float(x_c),
        noise_sigma=noise, inliers=inliers)
