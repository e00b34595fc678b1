"""Regression test of the benchmark's headline: a trained PPO agent beats the paper's eq. (11) on held-out sites.

reports/benchmark.md shows it for the main job's run (250 k releases: PPO - eq. (11) = -0.36 +- 0.007 in mean
cost at e = 0.1). Here a very short run of the same configuration (configs/train/ppo_short.yaml, 16,384
releases, seeded, on the CPU: ~10-20 s on 2 cores) is compared with eq. (11) on held-out sites never trained on,
release by release (common random numbers), with the benchmark's own paired statistics. Measured with seeds 0-3
at 200 releases per site: -0.52, -0.44, -0.48, -0.47 (each +- 0.015, z < -30). Shorter runs sit on the steep
part of the learning curve: 12,288 releases give -0.16 to -0.24, 8,192 do not yet beat eq. (11) (+0.08 to
+0.21); so the test's run is where the agent has clearly learnt, not at the edge.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from agents.benchmark import paired_differences
from agents.evaluation import heldout_sites, run_site_episodes
from agents.policies import AnalyticPolicy, make_policy
from agents.train import train
from agents.train_config import load_train_config
from tmgym.envs.config import load_config

STEPS = 16_384
N_SITES, RESTITUTIONS, EPISODES = 8, (0.1, 0.3), 100


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    cfg = load_train_config("ppo_short", n_timesteps=STEPS, seed=0, eval={"eval_freq": 0},
                            checkpoint={"save_freq": 10 * STEPS, "keep": 1})
    assert cfg.env.overrides["split"] == "train"  # the held-out sites below are never trained on
    return cfg, train(cfg, tmp_path_factory.mktemp("ppo") / "run", progress_bar=False)


def test_short_ppo_beats_eq11_on_heldout_sites(short_run):
    cfg, result = short_run
    assert result.timesteps == STEPS
    env = load_config("nominal")
    sites = heldout_sites(env, N_SITES)
    policies = [AnalyticPolicy(env), make_policy(result.model_path, env, name="ppo")]
    assert [p.name for p in policies] == ["analytic", "ppo"]
    episodes = pd.concat([run_site_episodes(p, env, lat, lon, e, EPISODES, 1000 * k) for p in policies
                          for k, (lat, lon) in enumerate(sites) for e in RESTITUTIONS], ignore_index=True)
    d = paired_differences(episodes, "ppo", "analytic")
    assert len(d) == N_SITES * len(RESTITUTIONS) and (d["episodes"] == EPISODES).all()
    mean = float(d["diff"].mean())  # PPO - eq. (11) in mean cost, over the held-out (site, e) pairs
    sem = float(np.sqrt((d["sem"] ** 2).sum()) / len(d))
    assert math.isfinite(mean) and 0.0 < sem < 0.05
    assert mean + 4.0 * sem < 0.0, (mean, sem)  # beats eq. (11), as benchmark.goals' beats_analytic (at 4 se)
    assert mean < -0.25, (mean, sem)  # and by most of what this run measured (-0.52), not just barely
