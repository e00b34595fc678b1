"""Actions <-> releases, and the dispersion noise on every release.

Each free release parameter x with range [lo, hi] is an action component a in [-1, 1]:
x = c + a h with c = (lo + hi) / 2, h = (hi - lo) / 2 (so a = 0 is the middle of the range,
and a zero offset or lateral speed of a symmetric range is a = 0 exactly). A parameter whose
range is a single number is pinned and has no action component. The action vector lists the
free parameters in the order of :data:`~tmgym.envs.config.RELEASE_DIMENSIONS`.

The release state in the body-fixed frame, from a site with point s, outward normal n and
east/north unit vectors e, u:
    position = s + altitude_m n + offset_east_m e + offset_north_m u
    velocity = -speed_down_mps n + velocity_east_mps e + velocity_north_mps u
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config_types import real_array
from .config import RELEASE_DIMENSIONS, NoiseConfig, ReleaseConfig, TMReleaseConfig, load_config


@dataclass(frozen=True)
class ActionScaling:
    """The affine map between actions and the six release parameters of one config."""

    low: np.ndarray  # (6,)
    high: np.ndarray  # (6,)
    free: np.ndarray  # (k,) indices into RELEASE_DIMENSIONS of the action components

    @classmethod
    def from_config(cls, release: ReleaseConfig) -> "ActionScaling":
        low = np.array([getattr(release, d)[0] for d in RELEASE_DIMENSIONS], dtype=np.float64)
        high = np.array([getattr(release, d)[1] for d in RELEASE_DIMENSIONS], dtype=np.float64)
        return cls(low=low, high=high, free=np.flatnonzero(high > low))

    @property
    def names(self) -> tuple[str, ...]:
        """Release parameter of each action component."""
        return tuple(RELEASE_DIMENSIONS[i] for i in self.free)

    @property
    def centre(self) -> np.ndarray:
        return 0.5 * (self.low + self.high)

    @property
    def half_width(self) -> np.ndarray:
        return 0.5 * (self.high - self.low)

    @functools.cached_property
    def _free_affine(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(centre, half width, low, high) of the free parameters, computed once."""
        f = self.free
        return self.centre[f], self.half_width[f], self.low[f], self.high[f]

    def _forward(self, action: np.ndarray) -> np.ndarray:
        c, h, lo, hi = self._free_affine
        return np.clip(c + action * h, lo, hi)

    def to_release(self, action: np.ndarray) -> np.ndarray:
        """(N, 6) release parameters of (N, k) actions already clipped to [-1, 1]."""
        params = np.empty((action.shape[0], 6))
        params[:] = self.low
        params[:, self.free] = self._forward(action)
        return params

    def to_action(self, params: np.ndarray) -> np.ndarray:
        """(N, k) actions of (N, 6) release parameters, not clipped.

        Of the float actions next to (x - c) / h, the one whose release is nearest x is taken:
        exact wherever some float action maps onto x, else within half an ulp of max(|lo|, |hi|).
        """
        x = params[:, self.free]
        c, h = self.centre[self.free], self.half_width[self.free]
        a0 = (x - c) / h
        candidates = [a0]
        for direction in (np.inf, -np.inf):
            a = a0
            for _ in range(2):
                a = np.nextafter(a, direction)
                candidates.append(a)
        cand = np.stack(candidates)  # (5, N, k)
        err = np.abs(np.clip(c + cand * h, self.low[self.free], self.high[self.free]) - x)
        best = np.argmin(err, axis=0)  # first minimum: a0 when it is already exact
        return np.take_along_axis(cand, best[None], axis=0)[0]


@dataclass(frozen=True)
class ReleaseParameters:
    """The six release parameters (floats for one release, (N,) arrays for a batch)."""

    offset_east_m: Any
    offset_north_m: Any
    altitude_m: Any
    speed_down_mps: Any
    velocity_east_mps: Any
    velocity_north_mps: Any
    clipped: Any  # True where the action had to be clipped into [-1, 1]

    def as_array(self) -> np.ndarray:
        """(6,) or (N, 6) in the order of RELEASE_DIMENSIONS."""
        return np.stack([np.asarray(getattr(self, d), dtype=float) for d in RELEASE_DIMENSIONS], axis=-1)


def _scaling(config: Any) -> ActionScaling:
    if isinstance(config, ActionScaling):
        return config
    if isinstance(config, ReleaseConfig):
        return ActionScaling.from_config(config)
    if not isinstance(config, TMReleaseConfig):
        config = load_config(config)
    return ActionScaling.from_config(config.release)


def _action_array(action: Any, n_free: int) -> np.ndarray:
    """``action`` as a float64 array of real numbers, or ValueError naming ``action`` and what it allows."""
    return real_array(action, f"action must be real numbers (a float32/float64 array or a list of floats) of "
                              f"shape ({n_free},) (or (N, {n_free}) for a batch) in [-1, 1]")


def check_actions(action, n_free: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """Validate actions: (N, k) float64 clipped to [-1, 1], the per-row clipped flags, and single-ness.

    Raises ValueError naming ``action`` for a wrong shape or dtype (bool, complex, str, None: real
    numbers only, any int or float dtype) or a NaN/infinite component.
    """
    a = _action_array(action, n_free)
    single = a.ndim <= 1
    a2 = a.reshape(1, -1) if single else a
    if a2.ndim != 2 or a2.shape[1] != n_free:
        raise ValueError(f"action must have shape ({n_free},) (or (N, {n_free}) for a batch), got {np.shape(action)}")
    if not np.isfinite(a2).all():
        raise ValueError("action must be finite (no NaN or infinity)")
    clipped = (np.abs(a2) > 1.0).any(axis=1)
    if clipped.any():
        a2 = np.clip(a2, -1.0, 1.0)
    return a2, clipped, single


def release_for_action(action, config: Any = None) -> ReleaseParameters:
    """Release parameters of an action (or (N, k) actions) under ``config``.

    ``config``: a TMReleaseConfig, a ReleaseConfig, an ActionScaling, or anything
    :func:`~tmgym.envs.config.load_config` takes (default: the nominal environment). Actions outside
    [-1, 1] are clipped (``clipped`` says where); NaN or infinity raises ValueError.
    """
    scaling = _scaling(config)
    a, clipped, single = check_actions(action, len(scaling.free))
    params = scaling.to_release(a)
    cols = {d: (float(params[0, i]) if single else params[:, i]) for i, d in enumerate(RELEASE_DIMENSIONS)}
    return ReleaseParameters(**cols, clipped=bool(clipped[0]) if single else clipped)


def action_for_release(speed_down_mps, *, offset_east_m=0.0, offset_north_m=0.0, altitude_m=None,
                       velocity_east_mps=0.0, velocity_north_mps=0.0, config: Any = None,
                       clip: bool = False) -> np.ndarray:
    """The action (k,) or (N, k) float64 that makes the given release under ``config``.

    Arguments broadcast together; ``altitude_m=None`` means the pinned altitude. A value for a
    pinned parameter must equal its pin (else ValueError). release_for_action gives these values
    back to the bit wherever a float action maps onto them (zero offsets and lateral speeds of
    symmetric ranges always), else to within half an ulp of the range's largest magnitude
    (5.6e-17 m/s for the default 0-0.6 m/s): float64 actions in [-1, 1] cannot resolve finer. Values outside a range give actions
    outside [-1, 1] (the env would clip them) unless ``clip``.
    """
    scaling = _scaling(config)
    if altitude_m is None:
        if 2 in scaling.free:
            raise ValueError("altitude_m is a free parameter of this config; give its value")
        altitude_m = scaling.low[2]
    values = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (
        offset_east_m, offset_north_m, altitude_m, speed_down_mps, velocity_east_mps, velocity_north_mps)))
    single = values[0].ndim == 0
    params = np.stack([v.reshape(-1) for v in values], axis=1)
    if not np.all(np.isfinite(params)):
        raise ValueError("release parameters must be finite")
    pinned = np.setdiff1d(np.arange(6), scaling.free)
    for i in pinned:
        if np.any(params[:, i] != scaling.low[i]):
            raise ValueError(f"{RELEASE_DIMENSIONS[i]} is pinned at {scaling.low[i]} by the config; "
                             f"got {np.unique(params[:, i]).tolist()}")
    action = scaling.to_action(params)
    if clip:
        action = np.clip(action, -1.0, 1.0)
    return action[0] if single else action


def release_state(params: np.ndarray, point: np.ndarray, normal: np.ndarray, east: np.ndarray,
                  north: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame release positions and velocities (N, 3) of (N, 6) parameters at (N, 3) site frames."""
    p = params
    position = point + p[:, 2:3] * normal + p[:, 0:1] * east + p[:, 1:2] * north
    velocity = -p[:, 3:4] * normal + p[:, 4:5] * east + p[:, 5:6] * north
    return position, velocity


def draw_noise(rng: np.random.Generator, noise: NoiseConfig) -> np.ndarray:
    """(6,) dispersion for one release: position (east, north, up; m) then velocity (m/s)."""
    scale = np.array([noise.position_std_m] * 3 + [noise.velocity_std_mps] * 3)
    if not noise.enabled:
        return np.zeros(6)
    if noise.distribution == "gaussian":
        return rng.standard_normal(6) * scale
    return rng.uniform(-1.0, 1.0, 6) * (np.sqrt(3.0) * scale)
