"""Shared fixtures of the agent tests: a tiny PPO run trained once per session."""

from pathlib import Path

import pytest

from agents.train_config import load_train_config

REPO = Path(__file__).resolve().parents[2]


def tiny_config(**overrides):
    """configs/train/ppo_short.yaml shrunk to a few thousand releases (seconds of training)."""
    data = {"n_timesteps": 2048, "n_envs": 64, "n_steps": 8, "batch_size": 128, "n_epochs": 2,
            "eval": {"eval_freq": 1024, "n_eval_episodes": 64, "n_envs": 64, "split": "heldout", "seed": 7},
            "checkpoint": {"save_freq": 1024, "keep": 5}}
    data.update(overrides)
    return load_train_config("ppo_short", **data)


@pytest.fixture(name="tiny_config", scope="session")
def _tiny_config_fixture():
    """The :func:`tiny_config` factory, for tests (the test folders are not packages)."""
    return tiny_config


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """A finished tiny training run: (run folder, TrainResult)."""
    from agents.train import train

    run_dir = tmp_path_factory.mktemp("runs") / "tiny"
    result = train(tiny_config(), run_dir, progress_bar=False)
    return run_dir, result
