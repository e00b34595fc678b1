"""Fig. 2 and eqs. (11)-(14): the optimal release speed and the minimum settling time of a bouncing marker.

Eqs. (11)-(12) are evaluated with ``tmgym.analytic`` for h = 100 m and the paper's g = 0.222 mm/s^2; their
prefactors at that h and g are the numbers the paper prints as eqs. (13)-(14), and eq. (12) at e = 0.1 is the
"theoretical settling time of 10 min" of the section on constraints.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np

from reproduction.common import G_PAPER, H, Report
from reproduction.verdicts import Claim, Rounded
from tmgym import analytic
from tmgym.constants import G

SPEED_PREFACTOR = Claim("Eq. (13): $V_r^* = C_V (1-e)/\\sqrt{e}$", "C_V = 10.5 cm/s",
                        "C_V from eq. (11) at h = 100 m, g = 0.222 mm/s²", Rounded(10.5, 0.1, "cm/s"))
TIME_PREFACTOR = Claim("Eq. (14): $T^{s*} = C_T \\sqrt{e}/(1-e)$", "C_T = 31.6 min",
                       "C_T from eq. (12) at h = 100 m, g = 0.222 mm/s²", Rounded(31.6, 0.1, "min"))
TEN_MINUTES = Claim("e ~ 0.1 gives a theoretical settling time of 10 min", "10 min",
                    "eq. (12) at e = 0.1 (h = 100 m, g = 0.222 mm/s²)", Rounded(10.0, 1.0, "min"))


def restitution_for_time(t_min: float, c_t_min: float) -> float:
    """The e at which eq. (14), T = C_T sqrt(e)/(1 - e), gives ``t_min`` (both in minutes)."""
    k = t_min / c_t_min  # k (1 - s^2) = s with s = sqrt(e)
    s = (-1.0 + math.sqrt(1.0 + 4.0 * k * k)) / (2.0 * k)
    return s * s


def fig2(rep: Report) -> None:
    """Fig. 2's two curves; judges eqs. (13)-(14) and the 10 min at e = 0.1."""
    e = np.linspace(0.02, 0.98, 300)
    v = analytic.optimal_release_speed(H, G_PAPER, e)
    t = analytic.optimal_settling_time(H, G_PAPER, e)
    c_v = float(analytic.optimal_release_speed(H, G_PAPER, 0.5) / ((1 - 0.5) / math.sqrt(0.5))) * 100
    c_t = float(analytic.optimal_settling_time(H, G_PAPER, 0.5) / (math.sqrt(0.5) / (1 - 0.5))) / 60
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].plot(e, v * 100, "k")
    ax[0].set(xlabel="coefficient of restitution e", ylabel="optimal release speed $V_r^*$ (cm/s)", yscale="log",
              title="eq. (11)/(13)")
    ax[1].plot(e, t / 60, "k")
    ax[1].set(xlabel="coefficient of restitution e", ylabel="minimum settling time $T^{s*}$ (min)", yscale="log",
              title="eq. (12)/(14)")
    for a in ax:
        a.grid(alpha=0.3, which="both")
    fig.suptitle(f"Fig. 2: release from h = {H:.0f} m, g = {G_PAPER * 1e3:.3f} mm/s$^2$")
    name = rep.save(fig, "fig02_optimal_release.png")
    t01 = float(analytic.optimal_settling_time(H, G_PAPER, 0.1)) / 60
    e10 = restitution_for_time(10.0, c_t)
    rep.numbers["fig2"] = {"speed_coefficient_cm_s": c_v, "time_coefficient_min": c_t, "settling_e01_min": t01,
                           "e_for_10_min": e10}
    rep.judge(SPEED_PREFACTOR, c_v, f"C_V = {c_v:.2f} cm/s")
    rep.judge(TIME_PREFACTOR, c_t, f"C_T = {c_t:.2f} min")
    rep.judge(TEN_MINUTES, t01, f"{t01:.1f} min (eq. 12)",
              f"the paper's own eq. (14) gives {t01:.1f} min at e = 0.1; 10 min is eq. (14) at e = {e10:.3f}, so "
              f"the paper's 10 min is a round figure, {100 * (1 - 10 / t01):.0f} % below its own formula")
    rep.sections.append(
        f"## Fig. 2 — optimal release speed and settling time\n\n![Fig. 2]({name})\n\n"
        f"From `tmgym.analytic` (eqs. 11-12) with h = {H:.0f} m and g = {G_PAPER * 1e3:.3f} mm/s². The prefactors "
        f"of eqs. (13)-(14) come out as {c_v:.2f} cm/s and {c_t:.2f} min (paper: 10.5 cm/s, 31.6 min). The nominal "
        f"body's own surface gravity (4/3)πGρR₀ is {4 / 3 * math.pi * G * 3000 * 265 * 1e3:.4f} mm/s².\n")
