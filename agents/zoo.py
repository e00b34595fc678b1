"""rl-zoo3 compatibility: a configs/train YAML as an rl-zoo3 hyperparameter file, and the command to run it.

    python -m agents.zoo configs/train/ppo_short.yaml --out runs/zoo/ppo.yml
    python -m rl_zoo3.train --algo ppo --env tmgym/TMRelease-v0 --gym-packages tmgym.envs \\
        --conf-file runs/zoo/ppo.yml --env-kwargs config:"'nominal'" split:"'train'" ...

rl-zoo3 builds its own DummyVecEnv over ``gymnasium.make`` (it has no hook for our batched
VecEnv), so it is slower than tmgym-train but runs the same environment and PPO settings.
Periodic evaluation, checkpoints and the held-out split are rl-zoo3's own flags
(``--eval-freq``, ``--save-freq``, ``--eval-env-kwargs split:"'heldout'"``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import yaml

from tmgym.envs import ENV_ID

from .train_config import TrainConfig, load_train_config


def zoo_hyperparams(cfg: TrainConfig) -> dict[str, Any]:
    """The rl-zoo3 hyperparameter mapping {env id: settings} of a training config."""
    pk = cfg.policy_kwargs
    act = {"tanh": "nn.Tanh", "relu": "nn.ReLU"}[pk.activation_fn]
    n = cfg.normalize
    settings: dict[str, Any] = {
        "n_timesteps": float(cfg.n_timesteps), "n_envs": cfg.n_envs, "policy": cfg.policy,
        "normalize": repr({"norm_obs": n.norm_obs, "norm_reward": n.norm_reward, "clip_obs": n.clip_obs,
                           "clip_reward": n.clip_reward, "gamma": cfg.gamma}),
        "policy_kwargs": (f"dict(net_arch=dict(pi={list(pk.net_arch)}, vf={list(pk.net_arch)}), activation_fn={act}, "
                          f"log_std_init={pk.log_std_init}, ortho_init={pk.ortho_init})"),
        "n_steps": cfg.n_steps, "batch_size": cfg.batch_size, "n_epochs": cfg.n_epochs,
        "learning_rate": cfg.learning_rate, "gamma": cfg.gamma, "gae_lambda": cfg.gae_lambda,
        "clip_range": cfg.clip_range, "ent_coef": cfg.ent_coef, "vf_coef": cfg.vf_coef,
        "max_grad_norm": cfg.max_grad_norm,
    }
    if cfg.target_kl is not None:
        settings["target_kl"] = cfg.target_kl
    return {ENV_ID: settings}


def zoo_env_kwargs(cfg: TrainConfig, **extra: Any) -> list[str]:
    """``--env-kwargs`` items (rl-zoo3's key:value, values as Python literals) for the config's environment."""
    kwargs = {"config": cfg.env.config, **cfg.env.overrides, **extra}
    return [f"{k}:{v!r}" for k, v in kwargs.items()]


def zoo_command(cfg: TrainConfig, conf_file: Path, *extra: str) -> list[str]:
    """The ``python -m rl_zoo3.train`` command line for a config written to ``conf_file``."""
    return ["-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "tmgym.envs",
            "--conf-file", str(conf_file), "--seed", str(cfg.seed), "--env-kwargs", *zoo_env_kwargs(cfg),
            "--eval-env-kwargs", *zoo_env_kwargs(cfg, split="heldout"), *extra]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("config", help="configs/train name or YAML")
    ap.add_argument("--out", type=Path, required=True, help="where to write the rl-zoo3 hyperparameter YAML")
    args = ap.parse_args(argv)
    try:
        cfg = load_train_config(args.config)
    except (ValueError, FileNotFoundError) as exc:
        print(f"agents.zoo: error: {exc}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(yaml.safe_dump(zoo_hyperparams(cfg), sort_keys=False))
    print("python " + " ".join(f'"{a}"' if " " in a or "'" in a else a for a in zoo_command(cfg, args.out)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
