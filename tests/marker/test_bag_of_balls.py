"""The bag-of-balls marker model against textbook collisions, hand-computed runs and invariants."""

import numpy as np
import pytest

from tmgym.marker import simulate_marker_impact, total_restitution


def textbook(m1, v1, m2, v2, e):
    """Velocities after a head-on collision (any textbook: momentum + Newton's restitution law)."""
    p = m1 * v1 + m2 * v2
    return (p + m2 * e * (v2 - v1)) / (m1 + m2), (p + m1 * e * (v1 - v2)) / (m1 + m2)


@pytest.mark.parametrize("e", [0.0, 0.4, 0.85, 1.0])
def test_two_balls_head_on_match_textbook(e):
    v = 0.2
    run = simulate_marker_impact(2, e, 1.0, impact_speed=v, record=True)
    # Ground flips the bag to +v; the bag's bottom wall then meets ball 1 (equal masses): textbook gives
    # ball 1 moving up at e v, which then meets ball 2 still coming down at -v, head on.
    assert run.event_contact[0] == 0 and run.event_contact[1] == 1
    first = int(np.flatnonzero(run.event_contact == 2)[0])
    u1, u2 = textbook(0.01, e * v, 0.01, -v, e)
    np.testing.assert_allclose(run.velocities_before[first, 1:], [e * v, -v], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(run.velocities_after[first, 1:], [u1, u2], rtol=1e-12, atol=1e-15)


def test_unequal_masses_bag_ball_collision_matches_textbook():
    # The bag (3x a ball) leaves the ground at e_bag v and meets the ball still falling at -v.
    e_bag, e = 0.7, 0.4
    run = simulate_marker_impact(1, e, e_bag, bag_mass=0.03, ball_mass=0.01, impact_speed=1.0, record=True)
    assert list(run.event_contact[:2]) == [0, 1]
    ub, ua = textbook(0.03, e_bag, 0.01, -1.0, e)
    np.testing.assert_allclose(run.velocities_after[1], [ub, ua], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("seed", range(6))
def test_momentum_conserved_and_energy_never_rises(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 9))
    run = simulate_marker_impact(n, rng.uniform(0.2, 1.0), rng.uniform(0.0, 1.0), ball_mass=0.01,
                                 bag_mass=rng.uniform(0.002, 0.05), e_wall=rng.uniform(0.0, 1.0),
                                 arrangement="random", seed=seed, record=True)
    m = run.masses
    internal = run.event_contact > 0
    assert internal.sum() > n  # there were ball-ball and ball-wall collisions to check
    # Momentum of the two bodies in each internal collision is unchanged (so the total is too).
    dp = (run.velocities_after - run.velocities_before) @ m
    np.testing.assert_allclose(dp[internal], 0.0, atol=1e-15 * m.sum())
    # Only the two colliding bodies change velocity (the ground changes only the bag's).
    changed = (run.velocities_after != run.velocities_before).sum(axis=1)
    assert np.all(changed[internal] <= 2) and np.all(changed[run.event_contact == 0] <= 1)
    ke_before = 0.5 * (run.velocities_before**2) @ m
    ke_after = 0.5 * (run.velocities_after**2) @ m
    assert np.all(ke_after <= ke_before * (1 + 1e-12) + 1e-18)
    # A ball-ball contact ends with the balls not approaching, and Newton's law holds per collision.
    k = np.flatnonzero((run.event_contact >= 2) & (run.event_contact <= n))
    c = run.event_contact[k]
    w_in = run.velocities_before[k, c - 1] - run.velocities_before[k, c]
    w_out = run.velocities_after[k, c - 1] - run.velocities_after[k, c]
    assert np.all(w_out <= 1e-15)
    assert np.all(w_in > 0)


@pytest.mark.parametrize("n", [1, 2, 5, 12])
@pytest.mark.parametrize("arrangement", ["even", "bottom", "random"])
def test_fully_elastic_marker_of_equal_masses_rebounds_fully(n, arrangement):
    assert total_restitution(n, 1.0, 1.0, arrangement=arrangement, seed=n) == pytest.approx(1.0, abs=1e-12)


def test_fully_elastic_unequal_masses_conserve_energy_but_keep_some_inside():
    # With unequal masses the rebound can leave the balls rattling: no energy is lost, but it is not all
    # in the centre of mass, so e_T < 1. Hand computation (bag 3 m, one ball): e_T = 1/2.
    run = simulate_marker_impact(1, 1.0, 1.0, bag_mass=0.03, ball_mass=0.01, impact_speed=1.0)
    ke = 0.5 * run.masses @ run.final_velocities**2
    assert ke == pytest.approx(0.5 * run.masses.sum(), rel=1e-12)
    assert run.e_total == pytest.approx(0.5, rel=1e-12)


@pytest.mark.parametrize("e, mu, expected", [(1.0, 3.0, 1 / 8), (0.9, 10.0, 8 / 121), (0.5, 5.0, 1.5 / 36),
                                             (1.0, 1.0, 0.0), (0.3, 2.0, 0.0)])
def test_one_ball_dead_bag_matches_hand_value(e, mu, expected):
    # e_bag = 0: the bag stops on the ground; the ball then hits it and (sequential impulses) the ground
    # stops the bag again. The ball leaves at u = V (e mu - 1)/(1 + mu) if e mu > 1, else everything stops;
    # the bag is then only ever pushed upwards, so e_T = m u / (m + M) = (e mu - 1)/(1 + mu)^2.
    got = total_restitution(1, e, 0.0, ball_mass=0.01, bag_mass=0.01 * mu)
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-14)


@pytest.mark.parametrize("e_bag", [0.0, 0.3, 1.0])
def test_empty_bag_has_the_bag_restitution(e_bag):
    assert total_restitution(0, 0.5, e_bag) == pytest.approx(e_bag, rel=1e-14)


def test_restitution_is_scale_free():
    base = total_restitution(4, 0.7, 0.6, arrangement="random", seed=1)
    faster = total_restitution(4, 0.7, 0.6, arrangement="random", seed=1, impact_speed=3.7)
    bigger = total_restitution(4, 0.7, 0.6, arrangement="random", seed=1, ball_diameter=0.05, gap=0.01)
    heavier = total_restitution(4, 0.7, 0.6, arrangement="random", seed=1, ball_mass=2.0, bag_mass=2.0)
    assert 0.05 < base < 0.5
    np.testing.assert_allclose([faster, bigger, heavier], base, rtol=1e-9)


@pytest.mark.parametrize("n, e_ball, e_bag", [(6, 0.8, 0.8), (12, 0.9, 1.0), (3, 0.5, 0.9)])
def test_resting_contact_cutoff_changes_e_total_by_at_most_the_cutoff(n, e_ball, e_bag):
    vals = [total_restitution(n, e_ball, e_bag, bag_mass=0.02, arrangement="random", seed=n, rest_speed_ratio=s)
            for s in (1e-6, 1e-9, 1e-12)]
    assert vals[1] > 0.01
    np.testing.assert_allclose(vals, vals[2], atol=2e-6)
    assert abs(vals[1] - vals[2]) <= 2e-9


def test_ringing_stack_merges_conserve_momentum_and_never_add_energy():
    run = simulate_marker_impact(30, 0.5, 0.5, arrangement="random", seed=1, record=True)
    m = run.masses
    merges = run.event_contact == -1
    stops = run.event_contact == -2
    assert merges.any() and stops.any()
    dp = (run.velocities_after - run.velocities_before) @ m
    np.testing.assert_allclose(dp[merges], 0.0, atol=1e-15 * m.sum())
    stopped = run.velocities_after[stops] != run.velocities_before[stops]
    assert np.all(run.velocities_after[stops][stopped] == 0.0) and np.all(run.velocities_before[stops][stopped] < 0)
    ke_before = 0.5 * (run.velocities_before**2) @ m
    ke_after = 0.5 * (run.velocities_after**2) @ m
    assert np.all(ke_after[merges | stops] <= ke_before[merges | stops] * (1 + 1e-12))


@pytest.mark.parametrize("n, e_ball, e_bag", [(50, 0.9, 1.0), (30, 0.5, 0.5), (20, 0.0, 1.0)])
def test_large_stacks_finish_and_are_insensitive_to_the_merge_threshold(n, e_ball, e_bag):
    vals = [total_restitution(n, e_ball, e_bag, arrangement="random", seed=1, merge_speed_ratio=m)
            for m in (1e-5, 1e-6, 1e-7)]
    assert all(0.0 <= v < 1.0 for v in vals)
    np.testing.assert_allclose(vals, vals[1], atol=1e-4)


def test_recorded_motion_never_interpenetrates():
    run = simulate_marker_impact(5, 0.7, 0.5, arrangement="random", seed=4, record=True)
    t = np.linspace(0.0, run.duration, 2001)
    z = run.positions_at(t)
    d = run.ball_diameter
    assert np.all(z[:, 0] >= -1e-12)  # bag above the ground
    assert np.all(z[:, 1] - d / 2 - z[:, 0] >= -1e-12)
    assert np.all(np.diff(z[:, 1:], axis=1) - d >= -1e-12)
    assert np.all(z[:, 0] + run.bag_length - d / 2 - z[:, -1] >= -1e-12)
    # Once free, the centre of mass moves at e_T V.
    zc = z @ run.masses / run.masses.sum()
    assert (zc[-1] - zc[-2]) / (t[-1] - t[-2]) == pytest.approx(run.e_total * run.impact_speed, rel=1e-6)


@pytest.mark.parametrize("kwargs, name", [
    (dict(n_balls=-1), "n_balls"), (dict(n_balls=2.5), "n_balls"), (dict(e_ball=1.2), "e_ball"),
    (dict(e_bag=-0.1), "e_bag"), (dict(e_ball=float("nan")), "e_ball"), (dict(gap=0.0), "gap"),
    (dict(bag_mass=-1.0), "bag_mass"), (dict(arrangement="diagonal"), "arrangement"),
    (dict(arrangement=[1.0, 2.0]), "arrangement"), (dict(e_wall=2.0), "e_wall"),
])
def test_bad_input_names_the_parameter(kwargs, name):
    args = dict(n_balls=3, e_ball=0.5, e_bag=0.5) | kwargs
    with pytest.raises(ValueError, match=name):
        total_restitution(**args)
