"""The reward: minus the weighted, scaled settling time and miss, or minus a fixed penalty.

For a settled marker
    reward = -(time_weight * settling_time / time_scale_s + miss_weight * miss / miss_scale_m),
with miss the distance along the surface from the rest point to the target site
(:func:`tmgym.bodies.geodesy.surface_distance`). An escape, a time-out or a release point
inside the body scores -escape_penalty, -timeout_penalty or -invalid_penalty. A trajectory cut by
the simulator's compute budget (status "budget": its integration steps, impacts or slide steps
spent, see :mod:`tmgym.sim.engine`) is scored like a time-out, -timeout_penalty: in both the marker
had not settled when the simulation stopped.

Status codes 0-3 are the simulator's, taken from :mod:`tmgym.sim.engine` (SETTLED, ESCAPED, TIMEOUT,
BUDGET and their :data:`tmgym.sim.engine.STATUS_NAMES`); INVALID, the code after them (4), is the
environment's own, for a release it refused to simulate.
"""

from __future__ import annotations

import numpy as np

from ..sim.engine import BUDGET, ESCAPED, SETTLED, TIMEOUT
from ..sim.engine import STATUS_NAMES as SIMULATOR_STATUS_NAMES
from .config import RewardConfig

__all__ = ["BUDGET", "ESCAPED", "INVALID", "SETTLED", "STATUS_NAMES", "TIMEOUT", "reward"]

#: a release the environment refused to simulate (its point inside the body): the code after the simulator's
INVALID = len(SIMULATOR_STATUS_NAMES)
#: the name of each status code, the simulator's then "invalid" (an object array, indexed by code)
STATUS_NAMES = np.array([*SIMULATOR_STATUS_NAMES, "invalid"], dtype=object)


def reward(status_code: np.ndarray, settling_time_s: np.ndarray, miss_m: np.ndarray,
           cfg: RewardConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(reward, time_cost, miss_cost), each (N,); the costs are 0 for unsettled markers."""
    settled = status_code == SETTLED
    time_cost = np.zeros(settled.shape)
    miss_cost = np.zeros(settled.shape)
    if settled.any():
        time_cost[settled] = cfg.time_weight * settling_time_s[settled] / cfg.time_scale_s
        miss_cost[settled] = cfg.miss_weight * miss_m[settled] / cfg.miss_scale_m
    penalty_of = np.zeros(len(STATUS_NAMES))  # by status code; 0 for a settled marker
    penalty_of[[ESCAPED, TIMEOUT, BUDGET, INVALID]] = (cfg.escape_penalty, cfg.timeout_penalty, cfg.timeout_penalty,
                                                       cfg.invalid_penalty)
    penalty = penalty_of[status_code]
    return -(time_cost + miss_cost + penalty), time_cost, miss_cost
