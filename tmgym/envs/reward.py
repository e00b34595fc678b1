"""The reward: minus the weighted, scaled settling time and miss, or minus a fixed penalty.

For a settled marker
    reward = -(time_weight * settling_time / time_scale_s + miss_weight * miss / miss_scale_m),
with miss the distance along the surface from the rest point to the target site
(:func:`tmgym.bodies.geodesy.surface_distance`). An escape, a time-out or a release point
inside the body scores -escape_penalty, -timeout_penalty or -invalid_penalty.
"""

from __future__ import annotations

import numpy as np

from .config import RewardConfig

SETTLED, ESCAPED, TIMEOUT, INVALID = 0, 1, 2, 3
STATUS_NAMES = np.array(["settled", "escaped", "timeout", "invalid"], dtype=object)


def reward(status_code: np.ndarray, settling_time_s: np.ndarray, miss_m: np.ndarray,
           cfg: RewardConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(reward, time_cost, miss_cost), each (N,); the costs are 0 for unsettled markers."""
    settled = status_code == SETTLED
    time_cost = np.where(settled, cfg.time_weight * np.where(settled, settling_time_s, 0.0) / cfg.time_scale_s, 0.0)
    miss_cost = np.where(settled, cfg.miss_weight * np.where(settled, miss_m, 0.0) / cfg.miss_scale_m, 0.0)
    penalty = np.select([status_code == ESCAPED, status_code == TIMEOUT, status_code == INVALID],
                        [cfg.escape_penalty, cfg.timeout_penalty, cfg.invalid_penalty], 0.0)
    return -(time_cost + miss_cost + penalty), time_cost, miss_cost
