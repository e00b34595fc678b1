"""The paper-reproduction report builds on reduced sizes and produces every figure and the claims table."""

import json
import os
from pathlib import Path

import pytest

from agents.reports import paper

EXPECTED = ["fig02_optimal_release.png", "fig04a_ellipsoid_e05.png", "fig04b_ellipsoid_e01.png",
            "fig04c_asymmetry_vs_spin.png", "fig06_settling_vs_distance.png", "fig09_ball_motion.png",
            "fig10_eT_vs_eball.png", "fig11_eT_vs_n.png", "fig12_eT_vs_ebag.png", "fig14_droptest_fit.png",
            "fig_optimum_scan.png", "design_spread.png"]


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert paper.main(["--quick", "--out", str(out), "--no-progress"]) == 0
    return out


def _png_ok(path: Path) -> bool:
    data = path.read_bytes()
    return data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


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
                "e_T ~ e_b^n"):
        assert key in claims, key
    assert all(c["verdict"] in {"agrees", "partly", "differs", "not checked"} for c in summary["claims"])
    # Eqs. (13)-(14) are exact consequences of eqs. (11)-(12): the quick run must already agree.
    fig2 = summary["numbers"]["fig2"]
    assert fig2["speed_coefficient_cm_s"] == pytest.approx(10.54, abs=0.01)
    assert fig2["time_coefficient_min"] == pytest.approx(31.64, abs=0.01)


def test_castalia_figure(quick_report):
    summary = json.loads((quick_report / "summary.json").read_text())
    if paper.CASTALIA.exists() and "skipped" not in summary["numbers"]["fig5"]:
        assert _png_ok(quick_report / "fig05_castalia.png")
        return
    if not paper.CASTALIA.exists() and os.environ.get("CI"):
        pytest.fail(f"CI: shape model {paper.CASTALIA} is missing")
    pytest.skip(summary["numbers"]["fig5"]["skipped"])
