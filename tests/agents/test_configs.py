"""Every shipped training and benchmark config validates; bad keys are named."""

from pathlib import Path

import pytest

from agents.benchmark import load_benchmark_config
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


def test_rl_zoo3_export_carries_the_same_settings():
    import torch.nn as nn
    import yaml

    from agents.zoo import zoo_command, zoo_env_kwargs, zoo_hyperparams

    cfg = load_train_config("ppo_short")
    exported = yaml.safe_load(yaml.safe_dump(zoo_hyperparams(cfg)))
    s = exported["tmgym/TMRelease-v0"]
    ppo = cfg.ppo_kwargs()
    for key in ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "clip_range", "ent_coef", "vf_coef",
                "max_grad_norm"):
        assert s[key] == ppo[key], key
    assert s["n_envs"] == cfg.n_envs and s["n_timesteps"] == cfg.n_timesteps
    assert eval(s["policy_kwargs"], {"nn": nn}) == cfg.policy_kwargs.to_sb3()  # rl-zoo3 evals it the same way
    assert eval(s["normalize"])["norm_obs"] is True
    # the env kwargs rebuild the training environment
    from tmgym.envs.config import load_config

    kwargs = {k: eval(v) for k, v in (item.split(":", 1) for item in zoo_env_kwargs(cfg))}
    assert load_config(kwargs.pop("config"), **kwargs) == cfg.env_config()
    assert "--gym-packages" in zoo_command(cfg, "x.yml")


# --- types: no bool or string where a number goes, no number where a flag goes (issue #17) -------
@pytest.mark.parametrize("key, value, words", [
    ("seed", True, "seed: must be an integer, got True (bool)"),
    ("n_timesteps", 2.5, "n_timesteps: must be an integer, got 2.5 (float)"),
    ("gamma", True, "gamma: must be a real number, got True (bool)"),
    ("clip_range", "0.2", "clip_range: must be a real number, got '0.2' (str)"),
    ("target_kl", False, "target_kl: must be a real number, got False (bool)"),
    ("learning_rate", True, "learning_rate must be a number in (0, 1] or 'lin_<number>'"),
    ("learning_rate", [3e-4], "learning_rate must be a number in (0, 1] or 'lin_<number>'"),
    ("learning_rate", "lin_x", "learning_rate must be a number in (0, 1] or 'lin_<number>'"),
    ("normalize", {"norm_reward": 1}, "normalize.norm_reward: must be true or false, got 1 (int)"),
    ("policy_kwargs", {"net_arch": [64, True]}, "policy_kwargs.net_arch[1]: must be an integer, got True"),
    ("eval", {"n_envs": "8"}, "eval.n_envs: must be an integer, got '8' (str)"),
    ("checkpoint", {"keep": None}, "checkpoint.keep: must be an integer, got None"),
])
def test_training_config_types_are_named(key, value, words):
    with pytest.raises(ValueError) as info:
        load_train_config({"n_timesteps": 1000, key: value})
    assert words in str(info.value) and "\n" not in str(info.value)


def test_yaml_exponent_numbers_and_integral_floats_are_read_as_meant(tmp_path):
    """PyYAML reads 3e-4 and 2e5 as strings; read_yaml makes them numbers, and 2e5 steps is an integer."""
    path = tmp_path / "t.yaml"
    path.write_text("n_timesteps: 2e5\nlearning_rate: 3e-4\nent_coef: 1E-3\ntarget_kl: null\n")
    cfg = load_train_config(path)
    assert (cfg.n_timesteps, type(cfg.n_timesteps), cfg.learning_rate, cfg.ent_coef, cfg.target_kl) == \
        (200000, int, 3e-4, 1e-3, None)
    assert load_train_config({"n_timesteps": 10, "learning_rate": "lin_3e-4"}).learning_rate == "lin_3e-4"
