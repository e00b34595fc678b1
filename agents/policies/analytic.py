"""The paper's optimum: straight down along the normal at eq. (11)'s speed, no offset, no lateral velocity.

V_r* = (1 - e) sqrt(h g / (2 e)) with h the release altitude, e the observed restitution and g
the site's local effective gravity along the inward normal (``-gravity_up`` of the observation).
The formula assumes a flat surface and constant gravity; where its speed falls outside the
config's range (e -> 0 makes it unbounded) the action is clipped to the range's end.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tmgym import analytic
from tmgym.envs.observation import decode
from tmgym.envs.release import action_for_release

from .base import ReleasePolicy, check_observations

DEFAULT_ALTITUDE_M = 100.0


class AnalyticPolicy(ReleasePolicy):
    """Eq. (11) per observation (see the module docstring)."""

    name = "analytic"

    def __init__(self, env_config: Any = None):
        super().__init__(env_config)
        for dim in ("offset_east_m", "offset_north_m", "velocity_east_mps", "velocity_north_mps"):
            self.pinned_or(dim, 0.0)
        lo, hi = self.env_config.release.altitude_m
        self.altitude_m = lo if lo == hi else self.pinned_or("altitude_m", DEFAULT_ALTITUDE_M)

    def release_speed(self, observations: np.ndarray) -> np.ndarray:
        """(N,) eq. (11) speeds (m/s) before any clipping to the config's range."""
        d = decode(check_observations(observations))
        return np.asarray(analytic.optimal_release_speed(self.altitude_m, d["normal_gravity_mps2"],
                                                         d["restitution"]), dtype=np.float64).reshape(-1)

    def act(self, observations: np.ndarray) -> np.ndarray:
        speed = self.release_speed(observations)
        lo, hi = self.env_config.release.speed_down_mps
        speed = np.clip(speed, lo, hi)
        altitude = None if 2 not in self.scaling.free else self.altitude_m
        return np.atleast_2d(action_for_release(speed, altitude_m=altitude, config=self.scaling))
