"""The drop-shaft analysis of Figs. 13-14: the restitution read from the slopes of a tracked trajectory, and
eq. (20) for the spring that ejects the marker.

The paper's track (Fig. 14: about 30 cm/s in, 0.5 cm/s out) is not tabulated, so we build a synthetic 30 fps track
with those speeds, tracking noise and gross errors, and check that ``tmgym.marker.estimate_restitution`` (a robust
hinge fit) recovers the e it was built from. That tests our estimator, not the paper: the claim is reported as
not independently testable.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from reproduction.common import Report
from reproduction.verdicts import Claim, Untestable
from tmgym.marker import estimate_restitution, spring_compression_for_speed

DROP_TEST = Claim(
    "Fig. 14: 30 cm/s in, ~0.5 cm/s out (e ≈ 0.017)", "e ≈ 0.017 from the slopes",
    "the restitution estimated from a synthetic track",
    Untestable("the paper's track is not tabulated; our track is built from the paper's own speeds, so finding "
               "its e again checks our estimator, not the paper's measurement"))

def droptest(rep: Report) -> None:
    """Fit a synthetic Fig. 14 track, draw it, and evaluate eq. (20) for the paper's 30 cm/s."""
    rng = np.random.default_rng(14)
    v_in, e_true, t_c = -0.30, 0.5 / 30.0, 3.0
    t = np.arange(0.0, 8.0, 1 / 30)
    x = np.where(t < t_c, v_in * (t - t_c), -e_true * v_in * (t - t_c)) + rng.normal(0, 1e-3, t.size)
    bad = rng.choice(t.size, 6, replace=False)
    x[bad] += rng.choice([-1, 1], 6) * rng.uniform(0.03, 0.1, 6)
    est = estimate_restitution(t, x)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t[est.inliers], x[est.inliers] * 100, ".", ms=3, color="0.4", label="tracked (inliers)")
    ax.plot(t[~est.inliers], x[~est.inliers] * 100, "rx", label="rejected")
    tt = np.array([t[0], est.impact_time, t[-1]])
    fit = est.impact_position + np.where(tt < est.impact_time, est.approach_velocity, est.rebound_velocity) * (
        tt - est.impact_time)
    ax.plot(tt, fit * 100, "k-", lw=1, label="hinge fit")
    ax.set(xlabel="time (s)", ylabel="distance from plate (cm)",
           title=f"Drop test (synthetic, as Fig. 14): e = {est.restitution:.4f} ± {est.restitution_sigma:.4f}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    name = rep.save(fig, "fig14_droptest_fit.png")
    x1 = spring_compression_for_speed(0.30, 50.0, 0.5, 0.0)
    rep.numbers["droptest"] = {"true": e_true, "estimate": est.restitution, "sigma": est.restitution_sigma,
                               "outliers_rejected": est.n_outliers, "spring_x1_m": x1}
    rep.sections.append(
        f"## Drop-test analysis (Figs. 13-14)\n\n![drop test]({name})\n\n"
        f"A synthetic 30 fps track like Fig. 14 (approach 30 cm/s, rebound 0.5 cm/s, 1 mm tracking noise and 6 "
        f"gross errors): `estimate_restitution` gives e = {est.restitution:.4f} ± {est.restitution_sigma:.4f} "
        f"(true {e_true:.4f}) and rejects {est.n_outliers} points. Eq. (20): a 50 N/m spring ejecting 0.5 kg at "
        f"30 cm/s needs x₁ = {x1 * 100:.1f} cm of compression (x₀ = 0).\n")
    off = abs(est.restitution - e_true) / est.restitution_sigma
    rep.judge(DROP_TEST, est.restitution, f"{est.restitution:.4f} ± {est.restitution_sigma:.4f} from a synthetic track",
              f"the estimator recovers the track's own e = {e_true:.4f} within {off:.1f} σ "
              f"({'inside' if off <= 3 else 'outside'} 3 σ); the paper's data are not tabulated")
