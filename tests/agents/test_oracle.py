"""The oracle: eq. (11) in eq. (11)'s own world, common random numbers, caching, and a real gain."""

import numpy as np
import pytest
from gymnasium.utils import seeding

from agents.evaluation import run_site_episodes
from agents.policies import AnalyticPolicy, OraclePolicy, OracleSettings
from agents.policies.oracle import CommonNumbers, sample_costs
from tmgym import analytic
from tmgym.bodies import Ellipsoid
from tmgym.envs.config import load_config
from tmgym.envs.core import ReleaseCore


def _sphere_config(e, lateral):
    """A non-rotating sphere, 1 m release, no noise, settling time only: the paper's flat-surface limit."""
    v_lat = [-0.01, 0.01] if lateral else 0.0
    return load_config(None, body=Ellipsoid.sphere(265.0, rotation_period=None),
                       sites={"kind": "fixed", "lat_deg": 10.0, "lon_deg": 20.0}, noise="none", restitution=e,
                       release={"offset_east_m": 0.0, "offset_north_m": 0.0, "altitude_m": 1.0,
                                "speed_down_mps": [0.0, 0.1], "velocity_east_mps": v_lat,
                                "velocity_north_mps": v_lat},
                       reward={"miss_weight": 0.0})


@pytest.mark.parametrize("e,lateral", [(0.1, False), (0.3, False), (0.1, True)])
def test_oracle_finds_eq11_on_a_sphere_at_rest(e, lateral):
    config = _sphere_config(e, lateral)
    oracle = OraclePolicy(config, settings=OracleSettings(samples=1), progress=False)
    g = float(oracle.core.pool.table.normal_gravity[0])
    v_star = analytic.optimal_release_speed(1.0, g, e)
    sol = oracle.solve(10.0, 20.0, e)
    assert sol.release["speed_down_mps"] == pytest.approx(v_star, rel=0.01)
    assert sol.sample_cost * 600.0 == pytest.approx(analytic.optimal_settling_time(1.0, g, e), rel=1e-3)
    if lateral:  # by symmetry the optimum has no lateral velocity
        assert abs(sol.release["velocity_east_mps"]) < 1e-3 and abs(sol.release["velocity_north_mps"]) < 1e-3


def test_common_numbers_replay_the_real_generators():
    config = load_config("nominal")
    core = ReleaseCore(config)
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (3, 5))
    seeds = np.arange(40, 56)
    rngs = [seeding.np_random(int(s))[0] for _ in range(3) for s in seeds]
    ep = core.new_episodes(rngs, {"lat_deg": 0.0, "lon_deg": 45.0, "restitution": 0.1})
    reference = -core.step(ep, np.repeat(actions, len(seeds), axis=0), rngs).reward.reshape(3, -1)
    replayed = sample_costs(core, 0.0, 45.0, 0.1, actions, CommonNumbers(seeds, "gaussian"))
    np.testing.assert_array_equal(replayed, reference)
    # release j is the environment's episode seeded seeds[j]: what run_site_episodes runs too
    direct = run_site_episodes(_Fixed(actions[1]), config, 0.0, 45.0, 0.1, len(seeds), int(seeds[0]))
    np.testing.assert_array_equal(direct["cost"].to_numpy(), replayed[1])


class _Fixed:
    name = "fixed"

    def __init__(self, action):
        self.action = action

    def act(self, obs):
        return np.tile(self.action, (obs.shape[0], 1))


def test_oracle_beats_eq11_on_fresh_releases_and_caches_per_site():
    config = load_config("nominal")
    settings = OracleSettings(samples=32, population=8, iterations=8)
    oracle = OraclePolicy(config, settings=settings, progress=False)
    a = run_site_episodes(AnalyticPolicy(config), config, 0.0, 45.0, 0.1, 300, 5)
    o = run_site_episodes(oracle, config, 0.0, 45.0, 0.1, 300, 5)
    diff = o["cost"].to_numpy() - a["cost"].to_numpy()  # paired: the same release errors
    assert diff.mean() < -3 * diff.std(ddof=1) / np.sqrt(diff.size)
    assert len(oracle.solutions) == 1  # 300 observations of one site: one search
    sol = next(iter(oracle.solutions.values()))
    assert sol.sample_cost <= sol.start_cost  # never worse than its analytic start on its own sample
    run_site_episodes(oracle, config, 0.0, 45.0, 0.1, 10, 99)
    assert len(oracle.solutions) == 1  # cached
    assert o["speed_down_mps"].nunique() == 1  # one release per site


def test_oracle_settings_are_validated():
    with pytest.raises(ValueError, match="samples"):
        OracleSettings(samples=0)
    with pytest.raises(ValueError, match="population"):
        OracleSettings(population=2)


def test_oracle_cache_file_is_reused(tmp_path):
    config = _sphere_config(0.2, False)
    path = tmp_path / "oracle.json"
    first = OraclePolicy(config, settings=OracleSettings(samples=1), cache_path=path, progress=False)
    sol = first.solve(10.0, 20.0, 0.2)
    again = OraclePolicy(config, settings=OracleSettings(samples=1), cache_path=path, progress=False)
    assert again.solutions[(10.0, 20.0, 0.2)].action == sol.action
    other = OraclePolicy(config, settings=OracleSettings(samples=2), cache_path=path, progress=False)
    assert not other.solutions  # another budget is another cache entry
