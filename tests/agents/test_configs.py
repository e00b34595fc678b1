"""Every shipped training and benchmark config validates; bad keys are named."""

from pathlib import Path

import pytest

from agents.reports.benchmark import load_benchmark_config
from agents.train_config import TRAIN_CONFIG_DIR, load_train_config

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("path", sorted(TRAIN_CONFIG_DIR.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_training_configs_validate(path):
    cfg = load_train_config(path)
    env = cfg.env_config()
    assert env.split == "train"  # the held-out sites stay held out
    assert cfg.eval.split == "heldout"
    kwargs = cfg.ppo_kwargs()
    assert kwargs["n_steps"] * cfg.n_envs >= kwargs["batch_size"]


def test_short_config_is_the_main_jobs():
    assert load_benchmark_config("nominal").train_config == "ppo_short"


def test_unknown_and_out_of_range_keys_are_named():
    with pytest.raises(ValueError, match="n_epoch"):
        load_train_config("ppo_short", n_epoch=3)
    with pytest.raises(ValueError, match="learning_rate"):
        load_train_config("ppo_short", learning_rate="cosine_1e-3")
    with pytest.raises(ValueError, match="restitution"):
        load_train_config("ppo_short", env={"config": "nominal", "overrides": {"restitution": [0.1, 1.5]}})
    with pytest.raises(ValueError, match="no training config named"):
        load_train_config("nonexistent")
    with pytest.raises(ValueError, match="spread"):
        load_benchmark_config("nominal", spread=[0.1, 1.0])
