"""The verdict rules of the paper reproduction (reproduction/verdicts.py): values inside, on and outside each rule's
limits, NaN measurements, the claim that cannot be tested independently, bad rule parameters, and that every claim
the figure modules declare has a rule fixed at import time."""

import math

import pytest

from reproduction import (eq11_optimum_scan, fig02_optimal_release, fig04_leading_trailing, fig05_castalia,
                          fig06_settling, fig09_12_bag_of_balls, fig14_drop_test, marker_design)
from reproduction.verdicts import (AGREES, DIFFERS, NOT_CHECKED, PARTLY, UNTESTABLE, VERDICTS, Bound, Claim,
                                   Rounded, Tally, Untestable, judge, not_checked)


@pytest.mark.parametrize(("ours", "verdict"), [
    (10.54, AGREES),  # inside: 10.54 rounds to 10.5
    (10.5, AGREES),
    (10.55, AGREES), (10.45, AGREES),  # on the rounding's edges (float noise included)
    (10.5501, DIFFERS), (10.4499, DIFFERS),  # just outside
    (11.1, DIFFERS),
])
def test_rounded_agrees_within_the_papers_own_rounding(ours, verdict):
    assert Rounded(10.5, 0.1, "cm/s").judge(ours) == verdict


def test_ten_minutes_to_the_minute_is_not_eleven_point_one():
    """The issue's case: 'about 10 min' (read to the minute) against eq. (12)'s 11.1 min, and a p90 of 15 min."""
    rule = Rounded(10.0, 1.0, "min")
    assert rule.judge(11.1) == DIFFERS and rule.judge(10.5) == AGREES and rule.judge(9.5) == AGREES
    or_less = Rounded(10.0, 1.0, "min", or_less=True)
    assert or_less.judge(15.0) == DIFFERS and or_less.judge(12.5) == DIFFERS
    assert or_less.judge(10.5) == AGREES and or_less.judge(3.0) == AGREES and or_less.judge(10.51) == DIFFERS
    assert "9.5-10.5 min" in rule.describe("eq. (12)") and "at most 10.5 min" in or_less.describe("p90")


def test_bound_gives_partly_between_its_limits():
    rule = Bound(0.95, "", "test", above=True, partly=0.5)
    assert [rule.judge(x) for x in (1.0, 0.95, 0.9, 0.5, 0.49)] == [AGREES, AGREES, PARTLY, PARTLY, DIFFERS]
    below = Bound(0.1, "", "test", above=False)
    assert [below.judge(x) for x in (0.0, 0.1, 0.1001)] == [AGREES, AGREES, DIFFERS]
    assert "at least 0.95; partly when at least 0.5" in rule.describe("share")


def test_tally_counts_the_cases_that_pass():
    any_ = Tally(1.0, "cm/s", "test", above=False, partly="any")
    half = Tally(1.0, "cm/s", "test", above=False, partly="half")
    never = Tally(1.0, "cm/s", "test", above=False, partly="never")
    assert any_.judge([0.2, 1.0]) == AGREES  # on the limit passes
    assert any_.judge([0.2, 4.8]) == PARTLY and any_.judge([2.0, 4.8]) == DIFFERS
    assert half.judge([0.2, 0.3, 4.8]) == PARTLY and half.judge([0.2, 4.8, 4.8]) == DIFFERS
    assert half.judge([0.2, 4.8]) == PARTLY  # exactly half
    assert never.judge([0.2, 4.8]) == DIFFERS
    assert Tally(2.0, "", "test", above=False).judge([1.5, math.inf]) == PARTLY  # an infinite factor fails
    with pytest.raises(ValueError, match="at least one case"):
        any_.judge([])


def test_a_nan_measurement_is_not_checked_never_agrees():
    assert Rounded(10.5, 0.1, "cm/s").judge(math.nan) == NOT_CHECKED
    assert Bound(0.1, "", "test", above=False).judge(math.nan) == NOT_CHECKED
    assert Tally(1.0, "", "test").judge([2.0, math.nan]) == NOT_CHECKED


def test_an_untestable_claim_never_agrees():
    claim = Claim("Fig. 14: e ≈ 0.017", "e ≈ 0.017", "e from a synthetic track", Untestable("built from the paper's e"))
    finding = judge(claim, 0.017, "0.0170")  # even a perfect match
    assert finding.verdict == UNTESTABLE and finding.verdict != AGREES
    assert finding.rule == "not independently testable: built from the paper's e"
    skipped = not_checked(claim, "no data")
    assert skipped.verdict == NOT_CHECKED and skipped.note == "no data" and skipped.rule == finding.rule


@pytest.mark.parametrize(("make", "match"), [
    (lambda: Rounded(10.0, 0.0, "min"), "Rounded.step must be > 0"),
    (lambda: Rounded(10.0, -1.0, "min"), "Rounded.step must be > 0"),
    (lambda: Rounded(math.nan, 1.0, "min"), "Rounded.value must be finite"),
    (lambda: Bound(0.5, "", "x", above=True, partly=0.9), "weaker limit"),
    (lambda: Tally(1.0, "", "x", partly="most"), "Tally.partly must be"),
])
def test_bad_rule_parameters_are_refused(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_every_declared_claim_has_a_rule_and_the_issues_cases_are_fixed():
    modules = (fig02_optimal_release, fig04_leading_trailing, eq11_optimum_scan, fig05_castalia, fig06_settling,
               fig09_12_bag_of_balls, fig14_drop_test, marker_design)
    claims = [v for m in modules for v in vars(m).values() if isinstance(v, Claim)]
    assert len(claims) == 13
    for c in claims:
        assert c.rule_text and c.measure in c.rule_text or isinstance(c.rule, Untestable), c.claim
    # the Fig. 14 check is built from the paper's own e; the ~0.1 target is the paper's hardware result
    assert isinstance(fig14_drop_test.DROP_TEST.rule, Untestable)
    assert isinstance(marker_design.TARGET_REACHED.rule, Untestable)
    # "10 min" judged to the minute, not "agrees" for eq. (12)'s 11.1 min
    assert fig02_optimal_release.TEN_MINUTES.rule.judge(11.1) == DIFFERS
    assert fig06_settling.SETTLING_10_MIN.rule.judge(15.0) == DIFFERS
    assert set(VERDICTS) == {AGREES, PARTLY, DIFFERS, UNTESTABLE, NOT_CHECKED}


def test_restitution_for_ten_minutes_inverts_eq14():
    e = fig02_optimal_release.restitution_for_time(10.0, 31.64)
    assert 31.64 * math.sqrt(e) / (1 - e) == pytest.approx(10.0, rel=1e-12)
