"""From a marker design to the simulator: the bag-of-balls design of configs/marker/paper_1dof.yaml, its spread
of e_T over manufacturing tolerances, and what that spread does to the settling time (the paper's Table 1 and
Fig. 15 tested hardware; here the 1-DOF model of Figs. 9-12 stands in).

The paper's evidence that a bag of balls reaches the target e_T = 0.1 is its drop-shaft tests, which our model
cannot test; the claim is reported as not independently testable, with the model's number beside it.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from reproduction.common import DESIGN, LEADING, Report, releases
from reproduction.fig09_12_bag_of_balls import MARKER_KW
from reproduction.verdicts import Claim, Untestable
from tmgym.bodies import Ellipsoid
from tmgym.marker import MarkerDesign, balls_for_target, restitution_spread
from tmgym.sim import simulate_batch

TARGET_REACHED = Claim(
    "A bag of balls can reach the target e_T = 0.1", "yes (microgravity tests, Fig. 15)",
    "the number of balls our 1-DOF model needs for e_T ≤ 0.1",
    Untestable("the paper's evidence is its drop-shaft hardware tests (Fig. 15, not tabulated); our 1-DOF model "
               "reaching 0.1 is the model's result (Fig. 10's claim), not a test of the hardware"))

def design_mc(rep: Report) -> None:
    """The design's e_T spread, its settling times against the nominal e_T, and the target claim."""
    s = rep.sizes
    design = MarkerDesign.from_yaml(DESIGN)
    spread = restitution_spread(design, s.design_samples, seed=5)
    n_needed = balls_for_target(0.1, design.e_ball, design.e_bag, **MARKER_KW)
    body = Ellipsoid.nominal()
    rng = np.random.default_rng(77)
    pos, vel, _, _ = releases(body, LEADING[0], LEADING[1], 0.1, s.design_samples, rng)
    e = np.minimum(spread.samples, 0.999)
    b_design = simulate_batch(body, pos, vel, restitution=e)
    b_fixed = simulate_batch(body, pos, vel, restitution=design.restitution())
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].hist(spread.samples, bins=30, color="tab:green", alpha=0.8)
    ax[0].axvline(design.restitution(), color="k", label="nominal")
    ax[0].set(xlabel="e_T", ylabel="samples", title=f"design spread (n = {design.n_balls}, e_b = {design.e_ball} "
                                                       f"± {design.e_ball_sd})")
    ax[0].legend(fontsize=8)
    bins = np.linspace(0, np.nanpercentile(np.r_[b_design.settling_time, b_fixed.settling_time], 99) / 60, 30)
    ax[1].hist(b_fixed.settling_time / 60, bins=bins, alpha=0.5, label="nominal e_T")
    ax[1].hist(b_design.settling_time / 60, bins=bins, alpha=0.5, label="sampled e_T")
    ax[1].set(xlabel="settling time (min)", ylabel="releases", title=f"leading site {LEADING}, speed for e = 0.1")
    ax[1].legend(fontsize=8)
    name = rep.save(fig, "design_spread.png")
    rep.numbers["design"] = {"nominal": design.restitution(), "mean": spread.mean, "std": spread.std,
                             "p05": spread.p05, "p95": spread.p95, "balls_for_0.1": n_needed}
    rep.sections.append(
        f"## From a marker design to the simulator\n\n![design]({name})\n\n"
        f"`configs/marker/paper_1dof.yaml` ({design.n_balls} balls, e_b = {design.e_ball} ± {design.e_ball_sd}, "
        f"e_bag = {design.e_bag} ± {design.e_bag_sd}, random arrangements): nominal e_T = {design.restitution():.3f}, "
        f"Monte Carlo mean {spread.mean:.3f} ± {spread.std:.3f} (5-95 %: {spread.p05:.3f}-{spread.p95:.3f}). "
        f"`balls_for_target(0.1, {design.e_ball}, {design.e_bag})` = {n_needed} balls. The samples feed "
        f"`simulate_batch(..., restitution=samples)`: median settling time "
        f"{np.nanmedian(b_design.settling_time) / 60:.1f} "
        f"min against {np.nanmedian(b_fixed.settling_time) / 60:.1f} min with the nominal e_T.\n")
    rep.judge(TARGET_REACHED, n_needed,
              f"{n_needed} balls with e_b = {design.e_ball}, e_bag = {design.e_bag} (1-DOF model)")
