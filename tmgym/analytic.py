"""The paper's flat-surface, constant-gravity theory of a bouncing marker (eqs. 5-14).

A marker released at altitude h with speed V_r straight down, in constant gravity g normal to
a flat surface, with coefficient of restitution e. Works on floats or numpy arrays.
"""

from __future__ import annotations

import numpy as np


def _check(h, g, e=None):
    if np.any(~np.isfinite(h)) or np.any(np.asarray(h) < 0):
        raise ValueError(f"h (release altitude, m) must be finite and >= 0, got {h!r}")
    if np.any(~np.isfinite(g)) or np.any(np.asarray(g) <= 0):
        raise ValueError(f"g (local gravity, m/s^2) must be finite and > 0, got {g!r}")
    if e is not None and (np.any(~np.isfinite(e)) or np.any(np.asarray(e) < 0) or np.any(np.asarray(e) >= 1)):
        raise ValueError(f"e (coefficient of restitution) must lie in [0, 1), got {e!r}")


def impact_speed(v_release, h, g):
    """Eq. (6): speed at first impact V_0 = sqrt(V_r^2 + 2 h g) (m/s)."""
    _check(h, g)
    return np.sqrt(np.square(v_release) + 2.0 * h * g)


def first_impact_time(v_release, h, g):
    """Eq. (5): time from release to first impact T_0 = (V_0 - V_r) / g (s)."""
    return (impact_speed(v_release, h, g) - v_release) / g


def settling_time(v_release, h, g, e):
    """Eq. (10): total settling time T^s = V_0 (1+e) / (g (1-e)) - V_r / g (s)."""
    _check(h, g, e)
    return impact_speed(v_release, h, g) * (1.0 + e) / (g * (1.0 - e)) - v_release / g


def optimal_release_speed(h, g, e):
    """Eq. (11): release speed that minimises eq. (10), V_r* = (1-e) sqrt(h g / (2 e)) (m/s).

    For e -> 0 the optimum is unbounded (an inelastic marker should be thrown as fast as possible);
    e = 0 gives ``inf``.
    """
    _check(h, g, e)
    e = np.asarray(e, dtype=float)
    with np.errstate(divide="ignore"):
        out = (1.0 - e) * np.sqrt(h * g / (2.0 * e))
    return out[()] if out.ndim == 0 else out


def optimal_settling_time(h, g, e):
    """Eq. (12): settling time at the optimal speed T^s* = 2 sqrt(2 h e / g) / (1 - e) (s)."""
    _check(h, g, e)
    return 2.0 / (1.0 - np.asarray(e, dtype=float)) * np.sqrt(2.0 * h * np.asarray(e, dtype=float) / g)


def rebound_height(v_normal_out, g):
    """Apex height h_r = v_n'^2 / (2 g) (m) of a rebound with normal speed v_n' in gravity g."""
    return np.square(v_normal_out) / (2.0 * g)


def remaining_hop_time(v_normal_out, g, e):
    """Sum of the geometric series of hops after a rebound of normal speed v_n': 2 v_n' / (g (1 - e)) (s)."""
    return 2.0 * np.asarray(v_normal_out) / (g * (1.0 - np.asarray(e)))
