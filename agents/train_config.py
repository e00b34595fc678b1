"""The training configuration: one YAML in configs/train/, validated into typed objects on load.

In the spirit of rl-zoo3's hyperparameter files, the algorithm's settings sit at the top level
under the names stable-baselines3 and rl-zoo3 use (``n_timesteps``, ``n_envs``, ``policy``,
``policy_kwargs``, ``normalize``, ``n_steps``, ``batch_size``, ``learning_rate`` ("lin_3e-4"
for a linear schedule), ...), and three sections say where: ``env`` (the environment variant and
overrides, same keys as configs/envs/*.yaml), ``eval`` (periodic evaluation on held-out sites)
and ``checkpoint``. The same names are the fields here and the ``tmgym-train`` flags.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from tmgym.config_types import Flag, Integer, OptionalReal, Real, describe_validation_error, is_real_number
from tmgym.envs.config import TMReleaseConfig, load_config
from tmgym.paths import config_dir, find_config
from tmgym.yaml_io import read_yaml

#: the shipped training configs (``load_train_config("ppo_short")`` reads TRAIN_CONFIG_DIR / "ppo_short.yaml")
TRAIN_CONFIG_DIR = config_dir("train")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class EnvSpec(_Strict):
    """An environment variant (configs/envs name or YAML path) with keyword overrides on top."""

    config: str = "nominal"
    overrides: dict[str, Any] = Field(default_factory=dict)

    def load(self, **extra: Any) -> TMReleaseConfig:
        """The validated environment config, with ``extra`` overrides (e.g. split="heldout") last."""
        return load_config(self.config, **{**self.overrides, **extra})


class PolicyKwargs(_Strict):
    """The MLP actor-critic (stable-baselines3 ``policy_kwargs``)."""

    net_arch: list[Integer] = Field(default_factory=lambda: [64, 64], min_length=1)
    activation_fn: Literal["tanh", "relu"] = "tanh"
    log_std_init: Real = Field(-1.0, ge=-5.0, le=1.0, description="initial log std of the Gaussian, action units")
    ortho_init: Flag = True

    @field_validator("net_arch")
    @classmethod
    def _widths(cls, v: list[int]) -> list[int]:
        if any(w < 1 for w in v):
            raise ValueError(f"net_arch widths must be >= 1, got {v}")
        return v

    def to_sb3(self) -> dict[str, Any]:
        import torch.nn as nn

        return {"net_arch": dict(pi=list(self.net_arch), vf=list(self.net_arch)),
                "activation_fn": {"tanh": nn.Tanh, "relu": nn.ReLU}[self.activation_fn],
                "log_std_init": self.log_std_init, "ortho_init": self.ortho_init}


class NormalizeConfig(_Strict):
    """VecNormalize settings (statistics are saved beside the model as vecnormalize.pkl)."""

    norm_obs: Flag = True
    norm_reward: Flag = True
    clip_obs: Real = Field(10.0, gt=0.0)
    clip_reward: Real = Field(10.0, gt=0.0)


class EvalConfig(_Strict):
    """Periodic evaluation (EvalCallback) on the held-out sites, with the same seed every time."""

    eval_freq: Integer = Field(50_000, ge=0, description="environment steps between evaluations (0: none)")
    n_eval_episodes: Integer = Field(1024, ge=1)
    n_envs: Integer = Field(256, ge=1)
    split: Literal["all", "train", "heldout"] = "heldout"
    seed: Integer = Field(1_000_000, ge=0, description="the evaluation episodes' seed (identical every evaluation)")


class CheckpointConfig(_Strict):
    save_freq: Integer = Field(100_000, ge=1, description="environment steps between checkpoints")
    keep: Integer = Field(3, ge=1, description="checkpoints kept (the oldest are deleted)")


def _learning_rate(v: Any) -> Union[float, str]:
    """A rate in (0, 1] or ``"lin_<rate>"`` (a linear schedule from that rate to 0)."""
    allowed = "a number in (0, 1] or 'lin_<number>' (a linear schedule)"
    if isinstance(v, str):
        try:
            rate = float(v[4:]) if v.startswith("lin_") else None
        except ValueError:
            rate = None
        if rate is None:
            raise ValueError(f"learning_rate must be {allowed}, got {v!r}")
    elif is_real_number(v):
        rate = float(v)
        v = rate
    else:
        raise ValueError(f"learning_rate must be {allowed}, got {v!r} ({type(v).__name__})")
    if not 0.0 < rate <= 1.0:
        raise ValueError(f"learning_rate must lie in (0, 1], got {v!r}")
    return v


class TrainConfig(_Strict):
    """Everything that defines one training run (see the module docstring)."""

    algo: Literal["ppo"] = "ppo"
    env: EnvSpec = Field(default_factory=EnvSpec)
    seed: Integer = Field(0, ge=0)
    n_timesteps: Integer = Field(ge=1, description="environment steps (= episodes: one release each)")
    n_envs: Integer = Field(256, ge=1, description="episodes per batched step (TMReleaseSB3VecEnv)")
    policy: Literal["MlpPolicy"] = "MlpPolicy"
    policy_kwargs: PolicyKwargs = Field(default_factory=PolicyKwargs)
    normalize: NormalizeConfig = Field(default_factory=NormalizeConfig)
    n_steps: Integer = Field(8, ge=1)
    batch_size: Integer = Field(512, ge=2)
    n_epochs: Integer = Field(10, ge=1)
    learning_rate: Union[float, str] = 3e-4
    gamma: Real = Field(0.0, ge=0.0, le=1.0, description="every episode is one step, so the return is the reward")
    gae_lambda: Real = Field(0.95, ge=0.0, le=1.0)
    clip_range: Real = Field(0.2, gt=0.0, le=1.0)
    ent_coef: Real = Field(0.0, ge=0.0)
    vf_coef: Real = Field(0.5, ge=0.0)
    max_grad_norm: Real = Field(0.5, gt=0.0)
    target_kl: OptionalReal = Field(None, gt=0.0)
    eval: EvalConfig = Field(default_factory=EvalConfig)
    checkpoint: CheckpointConfig = Field(default_factory=CheckpointConfig)
    torch_threads: Integer = Field(1, ge=1, description="torch intra-op threads (1 is fastest for small MLPs)")

    @field_validator("learning_rate", mode="before")
    @classmethod
    def _lr(cls, v: Any) -> Union[float, str]:
        return _learning_rate(v)

    @model_validator(mode="after")
    def _buffer(self) -> "TrainConfig":
        buffer = self.n_steps * self.n_envs
        if self.batch_size > buffer:
            raise ValueError(f"batch_size ({self.batch_size}) must not exceed n_steps * n_envs ({buffer})")
        return self

    def env_config(self, **extra: Any) -> TMReleaseConfig:
        return self.env.load(**extra)

    def ppo_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``stable_baselines3.PPO`` (without env, seed and logging)."""
        lr: Any = self.learning_rate
        if isinstance(lr, str):
            from stable_baselines3.common.utils import LinearSchedule

            rate = float(lr[4:])
            lr = LinearSchedule(rate, 0.0, 1.0)
        return dict(policy=self.policy, learning_rate=lr, n_steps=self.n_steps, batch_size=self.batch_size,
                    n_epochs=self.n_epochs, gamma=self.gamma, gae_lambda=self.gae_lambda,
                    clip_range=self.clip_range, ent_coef=self.ent_coef, vf_coef=self.vf_coef,
                    max_grad_norm=self.max_grad_norm, target_kl=self.target_kl,
                    policy_kwargs=self.policy_kwargs.to_sb3())


def load_train_config(config: "str | Path | dict[str, Any] | TrainConfig", **overrides: Any) -> TrainConfig:
    """A validated TrainConfig from a configs/train name, a YAML path or a dict, with top-level overrides.

    Raises ValueError naming the offending key (unknown keys, values out of range or of the wrong type),
    or the file, line and column of a YAML file that cannot be read.
    """
    source = "config"
    if isinstance(config, TrainConfig):
        data = config.model_dump(mode="json")
    elif isinstance(config, dict):
        data = dict(config)
    else:
        path = find_config("train", config)
        source = str(path)
        data = read_yaml(path, mapping=True, what="training-config keys")
    data.update({k: v for k, v in overrides.items() if v is not None})
    try:
        cfg = TrainConfig.model_validate(data)
    except ValidationError as exc:
        raise ValueError(f"invalid training config ({source}): {describe_validation_error(exc)}") from None
    try:
        cfg.env_config()  # the environment part must validate too
    except ValueError as exc:
        raise ValueError(f"invalid training config ({source}): env: {exc}") from None
    return cfg


def save_train_config(config: TrainConfig, path: Path) -> None:
    """Write the resolved config (every key, defaults included) as YAML."""
    path.write_text(yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False))
