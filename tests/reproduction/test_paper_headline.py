"""Regression tests of the paper verdicts that the reproduction report states (reports/paper/report.md).

The report (reproduction/, full Monte Carlo sizes) judges each of the paper's claims by a rule fixed in code; the
quick run of tests/reproduction/test_paper_report.py only checks that it builds. Here the claims that rest on simulation are recomputed
with the report's own code at reduced sizes chosen so that every verdict keeps a wide statistical margin (the
margin of each is in its test's docstring, measured at these sizes and at the report's), and each test asserts
the verdict's own rule on the numbers, so a change in the simulator, the bodies or the bag-of-balls model that
moved a verdict fails here. About 10 s on 2 cores (Fig. 5 on Castalia another ~15 s, direct gravity sum).
"""

from __future__ import annotations

import dataclasses
import json
import math

import matplotlib.pyplot as plt
import numpy as np
import pytest

from reproduction import common, eq11_optimum_scan, fig04_leading_trailing, fig05_castalia, fig06_settling
from reproduction import fig09_12_bag_of_balls
from reproduction.verdicts import Finding
from tmgym.paths import REPORTS_DIR

#: Reduced sizes: per site and spin 100 releases for the asymmetry (the report: 300), 2,000 lattice sites for
#: Fig. 6 (5,000), 21 speeds x 40 releases per optimum scan (29 x 100), 16 random ball arrangements (48), 11
#: values of e_b (41; 0.7 is one of them), 20 releases per Castalia site (100). Site picks are unchanged.
HEADLINE = dataclasses.replace(common.Sizes(), fig4_runs=10, asym_runs=100, bootstrap=200, fig6_runs=2000,
                               opt_runs=40, opt_speeds=21, opt_boot=1, e_ball_points=11, arrangements=16,
                               castalia_runs=20)

#: The verdicts reports/paper/report.md states, by a phrase of each claim.
VERDICTS = {"Leading-edge": "agrees", "faster rotation": "partly", "within 1 cm/s": "partly",
            "10 min or less": "differs", "long end of the ellipsoid": "partly", "fairly elastic balls": "agrees",
            "Eq. (18)": "partly", "Fig. 5": "agrees"}


class _Report(common.Report):
    """The report's bookkeeping without writing PNGs (the figures are still drawn, then closed)."""

    def save(self, fig, name: str) -> str:
        plt.close(fig)
        self.figures.append(name)
        return name


def _claim(rep: common.Report, phrase: str) -> Finding:
    found = [c for c in rep.findings if phrase in c.claim]
    assert len(found) == 1, f"{len(found)} claims mention {phrase!r}: {[c.claim for c in rep.findings]}"
    return found[0]


@pytest.fixture(scope="module")
def headline(tmp_path_factory) -> common.Report:
    rep = _Report(out=tmp_path_factory.mktemp("headline"), sizes=HEADLINE, quick=False, castalia_field="direct")
    for step in (fig04_leading_trailing.fig4, eq11_optimum_scan.optimum, fig06_settling.fig6,
                 fig09_12_bag_of_balls.fig10, fig09_12_bag_of_balls.fig11):
        step(rep)
    return rep


def test_the_report_states_these_verdicts(headline):
    """The shipped report (full sizes) states the verdicts these tests hold the code to, each by the rule the code
    holds now (a changed rule needs the report regenerated: scripts/reproduce_paper.py)."""
    claims = json.loads((REPORTS_DIR / "paper" / "summary.json").read_text())["claims"]
    rules = {phrase: _claim(headline, phrase).rule for phrase in VERDICTS if phrase != "Fig. 5"}
    rules["Fig. 5"] = fig05_castalia.RIDGE.rule_text
    for phrase, verdict in VERDICTS.items():
        found = [c for c in claims if phrase in c["claim"]]
        assert len(found) == 1 and found[0]["verdict"] == verdict, (phrase, found)
        assert found[0].get("rule") == rules[phrase], (
            f"reports/paper/summary.json states another rule for {phrase!r} ({found[0].get('rule')!r}) than the code "
            f"({rules[phrase]!r}): regenerate it with scripts/reproduce_paper.py")


def test_leading_edge_markers_travel_further_than_trailing_ones(headline):
    """Leading/trailing median travel at 19 h: its 5 % bootstrap bound must exceed 1 at e = 0.5 and 0.1 (the
    verdict's rule; 1.93 and 1.60 here, for ratios of 2.05 and 1.83; the report: 2.00 and 1.86), while without
    spin the mirror-image sites give 1 within the interval (the asymmetry is the rotation's)."""
    assert _claim(headline, "Leading-edge").verdict == VERDICTS["Leading-edge"]
    asym = {(r["period_h"], r["e"]): r for r in headline.numbers["fig4"]["asymmetry"]}
    for e in (0.5, 0.1):
        ratio, lo, hi = asym[(19.0, e)]["travel_ratio"]
        assert lo > 1.3 and 1.6 < ratio < 2.4, (e, ratio, lo, hi)
        ratio, lo, hi = asym[(math.inf, e)]["travel_ratio"]
        assert lo < 1.0 < hi and abs(ratio - 1.0) < 0.15, (e, ratio, lo, hi)
        # the cloud is carried further, it does not grow: the displacements' own spread is the same at both sites
        assert abs(asym[(19.0, e)]["spread_ratio"] - 1.0) < 0.2


def test_faster_rotation_sharpens_the_asymmetry_only_for_the_bouncier_marker(headline):
    """e = 0.5: the travel ratio grows with spin, 19 h -> 12 h -> 8 h, by > 25 % a step (2.05 -> 3.41 -> 6.17; the
    report: 2.00 -> 3.37 -> 6.32); e = 0.1: it does not (1.83 -> 1.80 -> 1.55; even the 95 % bound at 8 h, 1.66,
    lies below the 19 h ratio): "partly"."""
    assert _claim(headline, "faster rotation").verdict == VERDICTS["faster rotation"]
    asym = {(r["period_h"], r["e"]): r["travel_ratio"] for r in headline.numbers["fig4"]["asymmetry"]}
    bouncy = [asym[(p, 0.5)][0] for p in (19.0, 12.0, 8.0)]
    assert all(b > 1.25 * a for a, b in zip(bouncy, bouncy[1:])), bouncy
    assert asym[(8.0, 0.1)][2] < asym[(19.0, 0.1)][0], (asym[(8.0, 0.1)], asym[(19.0, 0.1)])


def test_eq11_is_the_simulated_optimum_within_1_cm_s_except_at_the_long_end(headline):
    """11 of the 12 site/e cases within 1 cm/s (the verdict's rule; all within 0.5 cm/s at these sizes and the
    report's, within 0.6 cm/s with 20 or 30 releases per speed: the scan's sampling moves them by ~0.15 cm/s); the
    exception, the long end at e = 0.1, has its simulated optimum 4.8-5.7 cm/s slower than eq. (11) (the report's
    hill of the effective potential), far outside the 1 cm/s. A 15-speed scan is too coarse (0.83 cm/s)."""
    assert _claim(headline, "within 1 cm/s").verdict == VERDICTS["within 1 cm/s"]
    for case in headline.numbers["optimum"]["cases"]:
        d = case["v_numerical"] - case["v_analytic"]
        if case["site"].startswith("long end") and case["e"] == 0.1:
            assert -0.075 < d < -0.03, case
        else:
            assert abs(d) <= 0.01, case


def test_settling_takes_longer_than_10_minutes_and_most_slow_sites_are_long_ends(headline):
    """Fig. 6 over the lattice: the 90th percentile, 12.5 min at both sizes, is above the 10.5 min of "10 min or
    less" at the paper's rounding ("differs"), as is eq. (12) at the sites' own gravity; the long ends (|x| >
    0.75 a, 8.4 % of the sites) hold 65 % of the slowest 5 % (100 runs; the report: 63 % of 250): most, not all
    ("partly", between the rule's 50 % and 95 %), and more than five times their share of the sites."""
    assert _claim(headline, "10 min or less").verdict == VERDICTS["10 min or less"]
    assert _claim(headline, "long end of the ellipsoid").verdict == VERDICTS["long end of the ellipsoid"]
    f = headline.numbers["fig6"]
    assert f["settled"] == f["n"] == HEADLINE.fig6_runs
    assert 11.5 <= f["p90_min"] <= 13.5 and 10.0 < f["median_min"] < 13.0
    assert 10.5 < f["eq12_median_min"] < f["median_min"]
    assert 0.55 < f["long_end_share_slowest5"] < 0.85
    assert f["long_end_share_slowest5"] > 5 * f["long_end_share_all"]


def test_a_bag_of_fairly_elastic_balls_makes_a_dead_marker(headline):
    """Fig. 10 at e_b = 0.7: e_T of 5 balls 0.11 and of 10 balls 0 (below the verdict's 0.1 by the whole value)."""
    assert _claim(headline, "fairly elastic balls").verdict == VERDICTS["fairly elastic balls"]
    e_ball = np.array(headline.numbers["fig10"]["e_ball"])
    i = int(np.argmin(np.abs(e_ball - 0.7)))
    assert e_ball[i] == pytest.approx(0.7)
    median = headline.numbers["fig10"]["median"]
    assert median[10][i] < 0.02 and 0.08 < median[5][i] < 0.14


def test_eq18_holds_for_nearly_elastic_balls_only(headline):
    """Fig. 11: e_T falls faster than e_b^n (fitted beta ~2 at e_b = 0.5 and 0.7) and reaches exactly 0 (from n = 5
    and 9), an infinite factor against the rule's 2; it follows e_b^n closely for nearly elastic balls (e_b = 0.9:
    within 20 % up to n = 14, largest factor 1.35 over n <= 15, beta 1.16): "partly"."""
    assert _claim(headline, "Eq. (18)").verdict == VERDICTS["Eq. (18)"]
    fits = {f["e_b"]: f for f in headline.numbers["fig11"]}
    assert fits[0.5]["beta"] > 1.6 and fits[0.7]["beta"] > 1.6
    assert math.isinf(fits[0.5]["max_factor_from_pure"]) and math.isinf(fits[0.7]["max_factor_from_pure"])
    assert fits[0.9]["n_within_20pct_of_pure"] >= 10 and abs(fits[0.9]["beta"] - 1.0) < 0.3
    assert fits[0.9]["max_factor_from_pure"] < 1.6


@pytest.mark.slow
def test_a_ridge_disperses_the_markers_more_than_a_smooth_site(tmp_path, shape_model):
    """Fig. 5 on Castalia (the report's site picks, 20 releases each, the exact gravity sum): the ridge's median
    travel ~2x the smooth site's and its displacement spread > 10x, against the verdict's 1.2 (drawing 20 of the
    report's 100 releases per site, the travel ratio fell below 1.2 in 0.15 % of 2,000 draws)."""
    assert common.CASTALIA == shape_model("castalia.obj")  # skips (fails under CI) when the model is missing
    rep = _Report(out=tmp_path, sizes=HEADLINE, quick=False, castalia_field="direct")
    fig05_castalia.fig5(rep)
    assert _claim(rep, "Fig. 5").verdict == VERDICTS["Fig. 5"]
    f = rep.numbers["fig5"]
    assert f["settled"] == [HEADLINE.castalia_runs] * 2
    assert f["ridge_travel_m"] > 1.5 * f["smooth_travel_m"] and f["ridge_spread_m"] > 5 * f["smooth_spread_m"]
