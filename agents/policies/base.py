"""The one policy interface: a batch of observations in, a batch of actions out.

Every policy acts in the action space of the environment config it was made for
(:func:`agents.policies.make_policy`), so the same observation gives the same release whatever
the policy's origin. Baselines are written in release parameters and turned into actions with
:func:`tmgym.envs.release.action_for_release`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from tmgym.envs import observation as _obs
from tmgym.envs.config import TMReleaseConfig, load_config
from tmgym.envs.release import ActionScaling


@runtime_checkable
class Policy(Protocol):
    """Maps (N, obs_dim) observations to (N, act_dim) actions in [-1, 1]."""

    name: str

    def act(self, observations: np.ndarray) -> np.ndarray:
        """Actions for a batch of observations (deterministic)."""
        ...


def as_env_config(env_config: Any) -> TMReleaseConfig:
    """A validated environment config from anything :func:`tmgym.envs.load_config` takes (None: nominal)."""
    return env_config if isinstance(env_config, TMReleaseConfig) else load_config(env_config)


def check_observations(observations: Any) -> np.ndarray:
    """(N, 14) float64 observations, or ValueError naming the expected shape."""
    obs = np.asarray(observations, dtype=np.float64)
    if obs.ndim == 1:
        obs = obs[None, :]
    if obs.ndim != 2 or obs.shape[1] != _obs.SIZE:
        raise ValueError(f"observations must have shape (N, {_obs.SIZE}), got {np.shape(observations)}")
    if not np.all(np.isfinite(obs)):
        raise ValueError("observations must be finite (no NaN or infinity)")
    return obs


class ReleasePolicy:
    """Base of the policies written in release parameters under one environment config."""

    name = "release"

    def __init__(self, env_config: Any = None):
        self.env_config = as_env_config(env_config)
        self.scaling = ActionScaling.from_config(self.env_config.release)

    @property
    def action_dim(self) -> int:
        return int(len(self.scaling.free))

    def pinned_or(self, dimension: str, value: float) -> float:
        """``value`` if the config lets ``dimension`` take it, else ValueError naming the allowed range."""
        lo, hi = getattr(self.env_config.release, dimension)
        if not lo <= value <= hi:
            raise ValueError(f"policy {self.name!r} needs {dimension} = {value}, but the environment config "
                             f"allows [{lo}, {hi}]")
        return value

    def act(self, observations: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError
