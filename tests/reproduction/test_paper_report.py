"""The paper-reproduction report builds on reduced sizes and produces every figure and the claims table, each
verdict with its rule beside it."""

import json
import math
from pathlib import Path

import pytest

from reproduction import common, report
from reproduction.verdicts import AGREES, DIFFERS, UNTESTABLE, VERDICTS

EXPECTED = ["fig02_optimal_release.png", "fig04a_ellipsoid_e05.png", "fig04b_ellipsoid_e01.png",
            "fig04c_asymmetry_vs_spin.png", "fig06_settling_vs_distance.png", "fig09_ball_motion.png",
            "fig10_eT_vs_eball.png", "fig11_eT_vs_n.png", "fig12_eT_vs_ebag.png", "fig14_droptest_fit.png",
            "fig_optimum_scan.png", "design_spread.png"]


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert report.main(["--quick", "--out", str(out), "--no-progress"]) == 0
    return out


def _png_ok(path: Path) -> bool:
    data = path.read_bytes()
    return data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def _claim(claims: list[dict], phrase: str) -> dict:
    found = [c for c in claims if phrase in c["claim"]]
    assert len(found) == 1, (phrase, [c["claim"] for c in claims])
    return found[0]


def test_every_figure_is_produced(quick_report):
    for name in EXPECTED:
        assert _png_ok(quick_report / name), name
    text = (quick_report / "report.md").read_text()
    for name in EXPECTED:
        assert f"({name})" in text, f"{name} not linked from report.md"
    summary = json.loads((quick_report / "summary.json").read_text())
    assert summary["quick"] is True
    # The table answers every claim the issue lists, each with a verdict.
    claims = " ".join(c["claim"] for c in summary["claims"])
    for key in ("Eq. (13)", "Eq. (14)", "within 1 cm/s", "Leading-edge", "faster rotation", "10 min or less",
                "long end", "e_T ~ e_b^n"):
        assert key in claims, key
    assert all(c["verdict"] in VERDICTS for c in summary["claims"])
    # Eqs. (13)-(14) are exact consequences of eqs. (11)-(12): the quick run must already agree.
    fig2 = summary["numbers"]["fig2"]
    assert fig2["speed_coefficient_cm_s"] == pytest.approx(10.54, abs=0.01)
    assert fig2["time_coefficient_min"] == pytest.approx(31.64, abs=0.01)


def test_each_verdict_is_printed_with_its_rule(quick_report):
    """Every row of the claims table carries its rule's text, and the issue's cases are judged by theirs."""
    summary = json.loads((quick_report / "summary.json").read_text())
    text = (quick_report / "report.md").read_text()
    table = text[text.index("| claim | paper | ours | verdict | rule | note |"):text.index("## Fig. 2")]
    for c in summary["claims"]:
        assert c["rule"], c["claim"]
        row = next(line for line in table.splitlines() if line.startswith("| " + c["claim"].replace("|", "\\|")))
        assert f"**{c['verdict']}**" in row and c["rule"].replace("|", "\\|") in row, row
    assert len(summary["claims"]) == 13
    # eq. (12) gives 11.1 min at e = 0.1: not "about 10 min" at the paper's rounding to the minute
    ten = _claim(summary["claims"], "theoretical settling time of 10 min")
    t01, c_t = summary["numbers"]["fig2"]["settling_e01_min"], summary["numbers"]["fig2"]["time_coefficient_min"]
    assert t01 == pytest.approx(c_t * math.sqrt(0.1) / 0.9, rel=1e-9) and 11.0 < t01 < 11.2
    assert ten["verdict"] == DIFFERS and "9.5-10.5 min" in ten["rule"]
    # the drop-test check is built from the paper's own e: never "agrees"
    drop = _claim(summary["claims"], "Fig. 14")
    assert drop["verdict"] == UNTESTABLE and drop["rule"].startswith("not independently testable")
    assert _claim(summary["claims"], "target e_T = 0.1")["verdict"] == UNTESTABLE
    assert _claim(summary["claims"], "Eq. (13)")["verdict"] == AGREES


def test_castalia_figure(quick_report, shape_model):
    summary = json.loads((quick_report / "summary.json").read_text())
    assert common.CASTALIA == shape_model("castalia.obj")  # skips (fails under CI) when the model is missing
    assert "skipped" not in summary["numbers"]["fig5"]
    assert _png_ok(quick_report / "fig05_castalia.png")
    assert _claim(summary["claims"], "Fig. 5")["verdict"] in VERDICTS[:3]
