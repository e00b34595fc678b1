"""Marker design -> simulator restitution, and its Monte Carlo spread."""

from pathlib import Path

import numpy as np
import pytest
from scipy.stats import truncnorm

from tmgym.marker import MarkerDesign, balls_for_target, restitution_spread, total_restitution

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "marker" / "paper_1dof.yaml"


def test_nominal_restitution_is_the_model_value():
    d = MarkerDesign(n_balls=4, e_ball=0.7, e_bag=0.8, bag_mass=0.02)
    assert d.restitution() == total_restitution(4, 0.7, 0.8, bag_mass=0.02)


def test_empty_bag_samples_are_the_truncated_normal_of_e_bag():
    # With no balls e_T = e_bag exactly, so the Monte Carlo must reproduce the truncated normal's moments.
    d = MarkerDesign(n_balls=0, e_ball=0.5, e_bag=0.9, e_bag_sd=0.1)
    s = d.restitution_samples(4000, seed=7)
    dist = truncnorm((0 - 0.9) / 0.1, (1 - 0.9) / 0.1, loc=0.9, scale=0.1)
    assert np.all((s >= 0) & (s <= 1))
    assert abs(s.mean() - dist.mean()) < 4 * dist.std() / np.sqrt(s.size)
    assert s.std() == pytest.approx(dist.std(), rel=0.06)


def test_samples_without_spread_equal_the_nominal_value_when_arrangement_is_fixed():
    d = MarkerDesign(n_balls=3, e_ball=0.6, e_bag=0.9, random_arrangement=False)
    np.testing.assert_array_equal(d.restitution_samples(5, seed=1), d.restitution())


def test_spread_is_reproducible_and_brackets_the_nominal():
    d = MarkerDesign.from_yaml(CONFIG)
    a = restitution_spread(d, 40, seed=3)
    b = restitution_spread(d, 40, seed=3)
    np.testing.assert_array_equal(a.samples, b.samples)
    assert a.p05 < d.restitution() < a.p95
    assert not np.array_equal(a.samples, restitution_spread(d, 40, seed=4).samples)


def test_balls_for_target_is_the_smallest_count():
    n = balls_for_target(0.1, 0.7, 1.0)
    assert total_restitution(n, 0.7, 1.0) <= 0.1 < total_restitution(n - 1, 0.7, 1.0)


@pytest.mark.parametrize("field, value", [("e_ball", 1.5), ("n_balls", -2), ("ball_mass", 0.0), ("e_bag_sd", -0.1)])
def test_invalid_design_names_the_field(field, value):
    args = dict(n_balls=3, e_ball=0.5, e_bag=0.5) | {field: value}
    with pytest.raises(ValueError, match=field):
        MarkerDesign(**args)


def test_yaml_with_unknown_field_is_rejected(tmp_path):
    p = tmp_path / "d.yaml"
    p.write_text("n_balls: 3\ne_ball: 0.5\ne_bag: 0.5\ncolour: red\n")
    with pytest.raises(ValueError, match="colour"):
        MarkerDesign.from_yaml(p)
