"""A plain scipy implementation of the same physics: the engine's oracle and speed baseline.

``solve_ivp`` (DOP853) integrates each flight arc to a terminal surface event, eq. (4) is applied
at the event, and the paper's settling rule ends the run. It is slow (Python right-hand side)
and kept simple on purpose; use :func:`tmgym.sim.simulate` for work.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..bodies.base import Body


def simulate_reference(body: Body, position, velocity, restitution: float = 0.1, *, scale_height: float = 0.02,
                       max_time: float = 86400.0, rtol: float = 1e-10, atol: float = 1e-12,
                       max_impacts: int = 10_000) -> dict:
    """Simulate one release with scipy; returns a dict with status, settling_time, impacts, ...

    Friction is not modelled (the paper's model).
    """
    w = body.omega

    def rhs(_t, y):
        g = body.acceleration(y[:3])
        return np.array([y[3], y[4], y[5],
                         2 * w * y[4] + w * w * y[0] + g[0],
                         -2 * w * y[3] + w * w * y[1] + g[1],
                         g[2]])

    def hit(_t, y):
        return body.surface_function(y[:3])

    hit.terminal = True
    hit.direction = -1
    t = 0.0
    y = np.concatenate([np.asarray(position, float), np.asarray(velocity, float)])
    impacts = []
    e = float(restitution)
    while t < max_time and len(impacts) < max_impacts:
        sol = solve_ivp(rhs, (t, max_time), y, method="DOP853", rtol=rtol, atol=atol, events=hit)
        if sol.status != 1:
            return {"status": "timeout", "settling_time": np.nan, "impacts": impacts, "final_position": sol.y[:3, -1]}
        t = float(sol.t_events[0][0])
        y = sol.y_events[0][0].copy()
        n = body.normal(y[:3])
        vn = n @ y[3:]
        v_out = y[3:] - (1 + e) * vn * n
        impacts.append((t, y[:3].copy(), y[3:].copy(), v_out))
        vn_out = -e * vn
        gn = -n @ body.effective_gravity(y[:3])
        if gn > 0 and vn_out**2 / (2 * gn) < scale_height:
            return {"status": "settled", "settling_time": t + 2 * vn_out / (gn * (1 - e)), "impacts": impacts,
                    "final_position": y[:3]}
        y[3:] = v_out
        y[:3] += 1e-9 * n  # leave the surface so the event does not fire again at once
    return {"status": "timeout", "settling_time": np.nan, "impacts": impacts, "final_position": y[:3]}
