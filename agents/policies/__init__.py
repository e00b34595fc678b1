"""Policies: one batched interface (observations (N, 14) -> actions (N, k)) and its implementations.

``make_policy(spec, env_config)`` builds one from a name — ``"analytic"`` (eq. 11), ``"nominal"``
(the mission's 20 cm/s from 100 m), ``"oracle"`` (per-site numerical optimum) — or from the path
of a PPO model saved by tmgym-train.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .analytic import AnalyticPolicy
from .base import Policy, ReleasePolicy
from .nominal import NominalPolicy
from .oracle import OraclePolicy, OracleSettings

BASELINES = ("analytic", "nominal", "oracle")

__all__ = ["BASELINES", "AnalyticPolicy", "NominalPolicy", "OraclePolicy", "OracleSettings", "PPOPolicy",
           "Policy", "ReleasePolicy", "make_policy"]


def make_policy(spec: "str | Path", env_config: Any = None, *, oracle_settings: OracleSettings | None = None,
                oracle_cache: "str | Path | None" = None, name: str | None = None) -> Policy:
    """The policy named by ``spec`` for the environment ``env_config`` (see the module docstring).

    Raises FileNotFoundError for a path that does not exist and ValueError for a model that does
    not fit the environment, before anything is simulated.
    """
    text = str(spec)
    if text == "analytic":
        policy: Policy = AnalyticPolicy(env_config)
    elif text == "nominal":
        policy = NominalPolicy(env_config)
    elif text == "oracle":
        policy = OraclePolicy(env_config, settings=oracle_settings, cache_path=oracle_cache)
    else:
        from .ppo import PPOPolicy

        policy = PPOPolicy(text, env_config)
    if name is not None:
        policy.name = name
    return policy


def __getattr__(name: str) -> Any:
    if name == "PPOPolicy":  # imports stable-baselines3 and torch only when asked for
        from .ppo import PPOPolicy

        return PPOPolicy
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
