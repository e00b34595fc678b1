"""Figs. 9-12 and eq. (18): the bag-of-balls marker in the paper's one-degree-of-freedom model.

``tmgym.marker.bag_of_balls`` simulates n equal balls in a rigid bag with exact event-driven binary collisions.
The paper gives no masses or sizes; ours (``MARKER_KW``) are 1 cm balls of 10 g in a 10 g bag with 2 mm of free
length per space. Fig. 9 is one impact followed in time; Figs. 10-12 give the marker's restitution e_T (median
and 10-90 % band over random ball arrangements) against the balls' restitution, their number and the bag's.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np

from reproduction.common import Report
from reproduction.verdicts import Bound, Claim, Tally
from tmgym.marker import simulate_marker_impact, total_restitution

#: our bag-of-balls geometry and masses (the paper gives none): kg, kg, m, m
MARKER_KW = dict(ball_mass=0.01, bag_mass=0.01, ball_diameter=0.01, gap=0.002)
#: Fig. 11's ball restitutions
FIG11_E_BALL = (0.5, 0.7, 0.9)

SMALL_AT_ELASTIC = Claim(
    "Even with fairly elastic balls the marker's e_T can be small (Fig. 10)", "small e_T at large e_b",
    "the smallest median e_T of n = 1, 2, 3, 5, 10 balls at the e_b nearest 0.7 (Fig. 9's 'fairly elastic' value)",
    Bound(0.1, "", "'small' read as the paper's own target e_T = 0.1", above=False))
POWER_LAW = Claim(
    "Eq. (18): e_T ~ e_b^n", "e_T ~ e_b^n",
    "largest factor between the median e_T and e_b^n over n = 0 … n_max (infinite where e_T = 0), one case per "
    f"e_b in {FIG11_E_BALL}",
    Tally(2.0, "", "'~' read as the same value within a factor of 2 either way", above=False, partly="any"))


def _median_band(n: int, e_b: float, e_bag: float, arrangements: int, **kw) -> tuple[float, float, float]:
    """Median, 10th and 90th percentile of e_T over ``arrangements`` random placements of the balls."""
    vals = [total_restitution(n, e_b, e_bag, arrangement="random", seed=1000 + j, **(MARKER_KW | kw))
            for j in range(arrangements)]
    if arrangements == 1:
        return vals[0], vals[0], vals[0]
    lo, med, hi = np.percentile(vals, [10, 50, 90])
    return float(med), float(lo), float(hi)


def fig9(rep: Report) -> None:
    """Fig. 9: the positions of bag and balls through one impact (n = 5, e_b = 0.7, e_bag = 1)."""
    run = simulate_marker_impact(5, 0.7, 1.0, impact_speed=0.3, record=True, **MARKER_KW)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), gridspec_kw={"width_ratios": [1, 1.4]})
    r = run.ball_diameter / 2 * 100
    t_lead = 0.03  # s of free fall shown before touchdown
    for ax, t_end in zip(axes, (min(0.08, run.duration), run.duration)):
        t_after = np.linspace(0.0, t_end, 3000)
        t = np.concatenate([np.linspace(-t_lead, 0.0, 50, endpoint=False), t_after])
        before = run.initial_positions[None, :] - run.impact_speed * t[:50, None]
        z = np.vstack([before, run.positions_at(t_after)]) * 100
        ax.fill_between(t, -1, 0, color="0.7", label="ground")
        ax.plot(t, z[:, 0], "k", lw=2, label="bag bottom")
        ax.plot(t, z[:, 0] + run.bag_length * 100, "k--", lw=2, label="bag top")
        for i in range(1, 6):
            ax.fill_between(t, z[:, i] - r, z[:, i] + r, alpha=0.55, label=f"ball {i}")
        ax.plot(t, z @ run.masses / run.masses.sum(), "r:", lw=1.5, label="centre of mass")
        ax.set(xlabel="time since touchdown (s)", ylabel="height (cm)", ylim=(-0.5, None))
        ax.grid(alpha=0.3)
    axes[0].set_title("first 80 ms")
    axes[1].set_title("until the bag can no longer touch the ground")
    axes[1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.suptitle(f"Fig. 9: n = 5, e_b = 0.7, e_bag = 1, impact 30 cm/s: e_T = {run.e_total:.3f}, "
                 f"{run.n_collisions} collisions")
    name = rep.save(fig, "fig09_ball_motion.png")
    rep.numbers["fig9"] = {"e_total": run.e_total, "n_collisions": run.n_collisions, "duration_s": run.duration}
    rep.sections.append(
        "## Figs. 9-12 — the bag-of-balls marker\n\n"
        "Our 1-DOF model (`tmgym.marker.bag_of_balls`): n equal balls in a rigid bag, exact event-driven binary "
        "collisions in free space (the impact lasts well under a second; see the module docstring for how "
        "simultaneous contacts are resolved). The paper gives no masses or sizes for its model; ours are "
        "1 cm balls of 10 g, a bag of 10 g (equal to one ball), 2 mm of free length per space, balls evenly spaced "
        "(Fig. 9) or randomly placed (Figs. 10-12: median and 10-90 % band over random arrangements). The bag's "
        "restitution is 1 in Figs. 9-11, so all dissipation comes from the balls and e_T(n = 0) = 1 = e_b^0.\n\n"
        f"![Fig. 9]({name})\n\nFig. 9: the bag hits the ground, the balls pile into it and hand their momentum "
        f"down the stack; the centre of mass leaves at e_T = {run.e_total:.3f} of the impact speed "
        f"({run.n_collisions} collisions, {run.n_ground_contacts} with the ground).\n")


def fig10(rep: Report) -> None:
    """Fig. 10: e_T against e_b for several n, and the small-e_T claim."""
    s = rep.sizes
    e_b = np.linspace(0.0, 1.0, s.e_ball_points)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    data = {}
    for n in (1, 2, 3, 5, 10):
        vals = np.array([_median_band(n, e, 1.0, s.arrangements) for e in e_b])
        data[n] = vals
        line, = ax.plot(e_b, vals[:, 0], "o-", ms=3, label=f"n = {n}")
        ax.fill_between(e_b, vals[:, 1], vals[:, 2], color=line.get_color(), alpha=0.2)
        ax.plot(e_b, e_b**n, ":", color=line.get_color(), lw=0.8)
    ax.set(xlabel="ball restitution e_b", ylabel="marker restitution e_T",
           title="Fig. 10: e_T against e_b (dotted: e_b^n), e_bag = 1")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    name = rep.save(fig, "fig10_eT_vs_eball.png")
    i7 = int(np.argmin(np.abs(e_b - 0.7)))
    rep.numbers["fig10"] = {"e_ball": e_b.tolist(), "median": {n: v[:, 0].tolist() for n, v in data.items()}}
    rep.sections.append(f"![Fig. 10]({name})\n\nFig. 10: at e_b = {e_b[i7]:.2f} a 10-ball marker has e_T = "
                        f"{data[10][i7, 0]:.3f} and a 5-ball one {data[5][i7, 0]:.3f}.\n")
    rep.judge(SMALL_AT_ELASTIC, min(float(v[i7, 0]) for v in data.values()),
              f"e_b = {e_b[i7]:.2f}: e_T = {data[5][i7, 0]:.3f} (n = 5), {data[10][i7, 0]:.3f} (n = 10)")


def fig11(rep: Report) -> None:
    """Fig. 11: e_T against n, the fit of eq. (18), its dependence on the bag's mass, and its claim."""
    s = rep.sizes
    ns = np.arange(0, s.n_max + 1)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    fits = []
    for e_b in FIG11_E_BALL:
        vals = np.array([_median_band(int(n), e_b, 1.0, s.arrangements) for n in ns])
        line, = ax.plot(ns, np.maximum(vals[:, 0], 1e-6), "o-", ms=4, label=f"e_b = {e_b}")
        ax.plot(ns, e_b**ns, ":", color=line.get_color())
        pos = vals[:, 0] > 1e-9
        # Fit log e_T = log A + beta n log e_b over the points that rebound at all.
        beta, log_a = np.polyfit(ns[pos] * math.log(e_b), np.log(vals[pos, 0]), 1)
        ratio = vals[pos, 0] / e_b ** ns[pos]
        off = np.abs(vals[:, 0] / e_b**ns - 1.0) > 0.2
        n_ok = int(ns[np.argmax(off)] - 1) if off.any() else int(ns[-1])
        resid = np.log(vals[pos, 0]) - (log_a + beta * ns[pos] * math.log(e_b))
        dead = ns[~pos]
        fits.append({"e_b": e_b, "beta": float(beta), "A": float(math.exp(log_a)),
                     "rms_log10_resid_fit": float(np.sqrt(np.mean(resid**2)) / math.log(10)),
                     "max_abs_log10_ratio_pure": float(np.max(np.abs(np.log10(ratio)))),
                     "max_factor_from_pure": _largest_factor(vals[:, 0], e_b**ns),
                     "n_within_20pct_of_pure": n_ok, "first_dead_n": int(dead.min()) if dead.size else None,
                     "median": vals[:, 0].tolist()})
        ax.plot(ns[pos], math.exp(log_a) * e_b ** (beta * ns[pos]), "--", color=line.get_color(), lw=0.8)
    ax.set(xlabel="number of balls n", ylabel="marker restitution e_T", yscale="log", ylim=(1e-4, 1.5),
           title="Fig. 11: e_T against n (dotted: e_b^n, dashed: fit A e_b^(βn)); 0 drawn at 1e-6")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    name = rep.save(fig, "fig11_eT_vs_n.png")
    rep.numbers["fig11"] = fits
    rows = ["| e_b | fit A | fit β | RMS log10 residual of fit | pure e_b^n within 20 % up to n | "
            "first n with e_T = 0 |", "|---|---|---|---|---|---|"]
    for f in fits:
        rows.append(f"| {f['e_b']} | {f['A']:.2f} | {f['beta']:.2f} | {f['rms_log10_resid_fit']:.2f} | "
                    f"{f['n_within_20pct_of_pure']} | {'—' if f['first_dead_n'] is None else f['first_dead_n']} |")
    # How much the law depends on the bag's mass (not given by the paper).
    mass_rows = ["| bag mass / ball mass | e_T (n = 3, e_b = 0.7) | e_b^3 |", "|---|---|---|"]
    for mu in (0.1, 0.5, 1.0, 2.0, 10.0):
        mass_rows.append(f"| {mu:g} | {total_restitution(3, 0.7, 1.0, **(MARKER_KW | {'bag_mass': 0.01 * mu})):.3f} "
                         f"| {0.7**3:.3f} |")
    rep.sections.append(
        f"![Fig. 11]({name})\n\nFig. 11 and the fit of eq. (18), e_T ≈ A e_b^(βn) (least squares in log e_T "
        f"over the n with e_T > 0):\n\n" + "\n".join(rows) + "\n\nThe law also depends on the bag's mass, which "
        "the paper does not give (evenly spaced balls):\n\n" + "\n".join(mass_rows) + "\n")
    ok = [f["e_b"] for f in fits if f["max_factor_from_pure"] <= 2.0]
    bad = [f for f in fits if f["max_factor_from_pure"] > 2.0]
    betas = ", ".join(f"{f['beta']:.2f}" for f in bad)
    dead = [f"from n = {f['first_dead_n']} at e_b = {f['e_b']}" for f in fits if f["first_dead_n"] is not None]
    rep.judge(POWER_LAW, [f["max_factor_from_pure"] for f in fits],
              "; ".join(f"e_b={f['e_b']}: within 20 % of e_b^n up to n = {f['n_within_20pct_of_pure']}, largest "
                        f"factor {f['max_factor_from_pure']:.3g}, fitted β = {f['beta']:.2f}" for f in fits),
              (f"holds within a factor 2 for e_b = {', '.join(map(str, ok))}" if ok else "holds for no e_b")
              + (f"; for e_b = {', '.join(str(f['e_b']) for f in bad)} e_T departs from e_b^n (fitted β = {betas})"
                 if bad else "")
              + (f", and to exactly 0 (the pile comes to rest on the ground) {'; '.join(dead)}" if dead else "")
              + "; with equal bag and ball masses (the bag's mass changes e_T, see the table)")


def _largest_factor(e_total: np.ndarray, pure: np.ndarray) -> float:
    """max over n of max(e_T / e_b^n, e_b^n / e_T); infinite where e_T = 0 (the pile does not rebound)."""
    if np.any(e_total <= 0.0):
        return math.inf
    return float(np.max(np.maximum(e_total / pure, pure / e_total)))


def fig12(rep: Report) -> None:
    """Fig. 12: e_T against the bag's own restitution."""
    s = rep.sizes
    e_bag = np.linspace(0.0, 1.0, s.e_ball_points)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    data = {}
    for n in (0, 1, 2, 3, 5, 10):
        vals = np.array([_median_band(n, 0.7, e, s.arrangements) for e in e_bag])
        data[n] = vals[:, 0].tolist()
        line, = ax.plot(e_bag, vals[:, 0], "o-", ms=3, label=f"n = {n}")
        ax.fill_between(e_bag, vals[:, 1], vals[:, 2], color=line.get_color(), alpha=0.2)
    ax.set(xlabel="bag-ground restitution e_bag", ylabel="marker restitution e_T",
           title="Fig. 12: e_T against the bag's restitution, e_b = 0.7")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    name = rep.save(fig, "fig12_eT_vs_ebag.png")
    # How close is e_T to the product e_bag * e_T(e_bag = 1)?
    dev = {n: float(np.max(np.abs(np.array(v) - e_bag * v[-1]))) for n, v in data.items()}
    rep.numbers["fig12"] = {"e_bag": e_bag.tolist(), "median": data, "max_dev_from_product": dev}
    rep.sections.append(f"![Fig. 12]({name})\n\nFig. 12: e_T rises with the bag's own restitution for every "
                        f"n; the empty bag (n = 0) is the line e_T = e_bag. With equal bag and ball masses e_T is "
                        f"close to the product e_bag · e_T(e_bag = 1): the largest difference is "
                        + ", ".join(f"{dev[n]:.3f} (n = {n})" for n in data) + ".\n")

