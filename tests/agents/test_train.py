"""A tiny training run: saves, reloads, evaluates identically, resumes at the checkpoint's step count."""

import json
import pickle

import numpy as np
import pandas as pd
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from agents.evaluation import run_site_episodes
from agents.policies import make_policy
from agents.train import latest_checkpoint, main as train_main, train
from agents.train_config import load_train_config



def test_tiny_run_saves_everything(tiny_run, tiny_config):
    run_dir, result = tiny_run
    assert result.timesteps == 2048 and result.start_timesteps == 0
    for name in ("config.yaml", "model.zip", "vecnormalize.pkl", "metrics.csv", "training.json",
                 "eval/evaluations.npz", "eval/best_model.zip"):
        assert (run_dir / name).is_file(), name
    assert any((run_dir / "tb").iterdir())
    assert latest_checkpoint(run_dir)[1] == 2048
    metrics = pd.read_csv(run_dir / "metrics.csv")
    assert metrics["timesteps"].is_monotonic_increasing and metrics["timesteps"].iloc[-1] == 2048
    assert metrics["eval/mean_reward"].notna().sum() == 2  # evaluations at 1024 and 2048 steps
    assert load_train_config(run_dir / "config.yaml") == tiny_config()
    evaluations = np.load(run_dir / "eval" / "evaluations.npz")
    assert list(evaluations["timesteps"]) == [1024, 2048]


def test_reloaded_policy_acts_like_the_trained_model(tiny_run):
    run_dir, _ = tiny_run
    policy = make_policy(run_dir / "model.zip", "nominal")
    model = PPO.load(run_dir / "model.zip", device="cpu")
    with open(run_dir / "vecnormalize.pkl", "rb") as fh:
        stats = pickle.load(fh)
    obs = np.random.default_rng(0).uniform(-1, 1, (16, 14)).astype(np.float32)
    obs[:, 9] = 2.0
    obs[:, 11] = 0.1
    expected, _ = model.predict(stats.normalize_obs(obs), deterministic=True)
    np.testing.assert_array_equal(policy.act(obs), expected.astype(np.float64))
    a = run_site_episodes(policy, "nominal", 0.0, 45.0, 0.1, 30, 3)
    b = run_site_episodes(make_policy(run_dir / "model.zip", "nominal"), "nominal", 0.0, 45.0, 0.1, 30, 3)
    pd.testing.assert_frame_equal(a, b)


def test_same_seed_same_model(tiny_run, tmp_path, tiny_config):
    run_dir, _ = tiny_run
    again = train(tiny_config(), tmp_path / "again", progress_bar=False)
    obs = np.tile(np.array([[0.5, 0.5, 0.7, 0.5, 0.5, 0.7, 0.1, 0.1, -2.0, 2.0, 0.05, 0.2, 0.3, 0.5]],
                           dtype=np.float32), (4, 1))
    obs[:, 11] = [0.05, 0.1, 0.2, 0.3]
    np.testing.assert_array_equal(make_policy(again.model_path, "nominal").act(obs),
                                  make_policy(run_dir / "model.zip", "nominal").act(obs))


class _Interrupt(BaseCallback):
    def __init__(self, at):
        super().__init__()
        self.at = at

    def _on_step(self):
        if self.num_timesteps >= self.at:
            raise KeyboardInterrupt
        return True


def test_interrupt_checkpoints_and_resume_continues_from_its_step_count(tmp_path, tiny_config):
    run_dir = tmp_path / "run"
    cfg = tiny_config(checkpoint={"save_freq": 100_000, "keep": 2}, eval={"eval_freq": 0})
    with pytest.raises(KeyboardInterrupt):
        train(cfg, run_dir, progress_bar=False, callbacks=[_Interrupt(at=1280)])
    ckpt, steps = latest_checkpoint(run_dir)
    assert steps == 1280  # saved at the interrupt (64 envs x 20 steps), not at a scheduled checkpoint
    with pytest.raises(ValueError, match="already holds a run"):
        train(cfg, run_dir, progress_bar=False)
    result = train(cfg, run_dir, resume=True, progress_bar=False)
    assert result.start_timesteps == 1280  # continues from the checkpoint's step count, in whole rollouts
    assert result.timesteps == 1280 + 2 * 512
    summary = json.loads((run_dir / "training.json").read_text())
    assert summary["start_timesteps"] == 1280
    metrics = pd.read_csv(run_dir / "metrics.csv")
    assert metrics["timesteps"].is_monotonic_increasing and metrics["timesteps"].is_unique
    assert metrics["timesteps"].iloc[0] == 512 and metrics["timesteps"].iloc[-1] == result.timesteps


def test_resume_extends_a_finished_run(tiny_run, tmp_path, tiny_config):
    import shutil

    src, _ = tiny_run
    run_dir = tmp_path / "copy"
    shutil.copytree(src, run_dir)
    result = train(tiny_config(n_timesteps=3072), run_dir, resume=True, progress_bar=False)
    assert (result.start_timesteps, result.timesteps) == (2048, 3072)
    with pytest.raises(ValueError, match="only n_timesteps may change"):
        train(tiny_config(n_timesteps=4096, seed=5), run_dir, resume=True, progress_bar=False)


def test_cli_reports_bad_configs(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("n_timesteps: 100\nlearnin_rate: 0.1\n")
    assert train_main(["--config", str(bad), "--run-dir", str(tmp_path / "r")]) == 2
    assert "learnin_rate" in capsys.readouterr().err
    bad.write_text("n_timesteps: 100\nn_envs: 4\nbatch_size: 64\nn_steps: 8\n")
    assert train_main(["--config", str(bad), "--run-dir", str(tmp_path / "r")]) == 2
    assert "batch_size" in capsys.readouterr().err
    assert train_main(["--resume", "--run-dir", str(tmp_path / "none")]) == 2


def test_a_run_remembers_its_environment_and_reuse_refuses_a_changed_one(tiny_run, tmp_path, tiny_config):
    import shutil

    import yaml

    from agents.main import _check_environment
    from agents.train import ENV_CONFIG_FILE

    run_dir, _ = tiny_run
    saved = yaml.safe_load((run_dir / ENV_CONFIG_FILE).read_text())
    assert saved["max_time"] == tiny_config().env.load().max_time  # every default, resolved
    _check_environment(run_dir, tiny_config())  # unchanged: reuse is fine
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    saved["max_time"] = 86400.0  # as if trained before the default changed
    (copy / ENV_CONFIG_FILE).write_text(yaml.safe_dump(saved))
    with pytest.raises(ValueError, match="max_time"):
        _check_environment(copy, tiny_config())
