"""The mission's plan: release at 20 cm/s straight down along the site normal from 100 m."""

from __future__ import annotations

from typing import Any

import numpy as np

from tmgym.envs.release import action_for_release

from .base import ReleasePolicy, check_observations

NOMINAL_SPEED_MPS = 0.20
NOMINAL_ALTITUDE_M = 100.0


class NominalPolicy(ReleasePolicy):
    """20 cm/s down from 100 m, no offset, no lateral velocity, whatever the site."""

    name = "nominal"

    def __init__(self, env_config: Any = None):
        super().__init__(env_config)
        for dim in ("offset_east_m", "offset_north_m", "velocity_east_mps", "velocity_north_mps"):
            self.pinned_or(dim, 0.0)
        self.altitude_m = self.pinned_or("altitude_m", NOMINAL_ALTITUDE_M)
        self.speed_mps = self.pinned_or("speed_down_mps", NOMINAL_SPEED_MPS)
        altitude = None if 2 not in self.scaling.free else self.altitude_m
        self._action = action_for_release(self.speed_mps, altitude_m=altitude, config=self.scaling)

    def act(self, observations: np.ndarray) -> np.ndarray:
        obs = check_observations(observations)
        return np.tile(self._action, (obs.shape[0], 1))
