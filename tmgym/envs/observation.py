"""The observation: what a policy sees of the episode's site and marker, float32 and of order 1.

Components (see docs/environment.md); the scales are fixed constants, so :func:`decode` turns any
observation back into SI values without the environment:

====  ==========================  =============================================  ===========
idx   name                        quantity                                       scale
====  ==========================  =============================================  ===========
0-2   site_direction_x/y/z        unit vector from the centre of mass to the site  1
3-5   normal_x/y/z                outward surface normal, body frame               1
6-8   gravity_east/north/up       effective gravity in the site's local frame      1e-4 m/s^2
9     gravity_magnitude           |effective gravity|                              1e-4 m/s^2
10    slope                       angle between normal and -g_eff                  90 deg
11    restitution                 coefficient of restitution e                     1
12    surface_speed               |omega x r|, the site's speed due to rotation    0.05 m/s
13    site_radius                 distance of the site from the centre of mass     500 m
====  ==========================  =============================================  ===========

The normal gravity of the paper's eq. (11) is -gravity_up.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from .site_pool import SiteTable

GRAVITY_SCALE_MPS2 = 1e-4
SPEED_SCALE_MPS = 0.05
RADIUS_SCALE_M = 500.0
SLOPE_SCALE_DEG = 90.0

NAMES = ("site_direction_x", "site_direction_y", "site_direction_z", "normal_x", "normal_y", "normal_z",
         "gravity_east", "gravity_north", "gravity_up", "gravity_magnitude", "slope", "restitution",
         "surface_speed", "site_radius")
SIZE = len(NAMES)

_LOW = np.array([-1, -1, -1, -1, -1, -1, -1e3, -1e3, -1e3, 0, 0, 0, 0, 0], dtype=np.float32)
_HIGH = np.array([1, 1, 1, 1, 1, 1, 1e3, 1e3, 1e3, 1e3, 2, 1, 1e3, 1e3], dtype=np.float32)


def observation_space() -> spaces.Box:
    """The single-env observation space (finite bounds, float32)."""
    return spaces.Box(low=_LOW.copy(), high=_HIGH.copy(), dtype=np.float32)


def site_features(sites: SiteTable) -> np.ndarray:
    """(N, 14) float64 observation rows with the restitution column left at 0."""
    n = len(sites)
    out = np.empty((n, SIZE), dtype=np.float64)
    out[:, 0:3] = sites.point / sites.radius[:, None]
    out[:, 3:6] = sites.normal
    out[:, 6:9] = sites.gravity_enu / GRAVITY_SCALE_MPS2
    out[:, 9] = sites.gravity_magnitude / GRAVITY_SCALE_MPS2
    out[:, 10] = sites.slope_deg / SLOPE_SCALE_DEG
    out[:, 11] = 0.0
    out[:, 12] = sites.surface_speed / SPEED_SCALE_MPS
    out[:, 13] = sites.radius / RADIUS_SCALE_M
    return out


def check_in_bounds(features: np.ndarray, what: str = "site") -> None:
    """Raise ValueError if some site would give an observation outside the space's bounds."""
    bad = np.any((features < _LOW) | (features > _HIGH), axis=0)
    bad[11] = False
    if bad.any():
        names = [NAMES[i] for i in np.flatnonzero(bad)]
        raise ValueError(f"{what}: observation components {names} fall outside their bounds; the body is far "
                         "outside the scales of tmgym.envs.observation (sub-km asteroids)")


def observe(features: np.ndarray, restitution: np.ndarray) -> np.ndarray:
    """(N, 14) float32 observations from site feature rows and (N,) restitutions."""
    obs = features.astype(np.float32)
    obs[:, 11] = restitution
    return obs


def decode(obs) -> dict[str, np.ndarray]:
    """SI values of an observation (14,) or a batch (..., 14).

    Keys: site_direction, normal (..., 3); gravity_enu_mps2 (..., 3); gravity_magnitude_mps2,
    normal_gravity_mps2 (-n . g_eff, the g of eq. (11)), slope_deg, restitution,
    surface_speed_mps, site_radius_m (...).
    """
    o = np.asarray(obs, dtype=np.float64)
    if o.shape[-1:] != (SIZE,):
        raise ValueError(f"obs must have shape (..., {SIZE}), got {o.shape}")
    return {
        "site_direction": o[..., 0:3],
        "normal": o[..., 3:6],
        "gravity_enu_mps2": o[..., 6:9] * GRAVITY_SCALE_MPS2,
        "gravity_magnitude_mps2": o[..., 9] * GRAVITY_SCALE_MPS2,
        "normal_gravity_mps2": -o[..., 8] * GRAVITY_SCALE_MPS2,
        "slope_deg": o[..., 10] * SLOPE_SCALE_DEG,
        "restitution": o[..., 11],
        "surface_speed_mps": o[..., 12] * SPEED_SCALE_MPS,
        "site_radius_m": o[..., 13] * RADIUS_SCALE_M,
    }
