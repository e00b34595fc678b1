"""The Gymnasium face of tmgym: ``tmgym/TMRelease-v0`` and its batched versions.

Importing this package only registers the environment (cheap); the classes load on first use:
``TMReleaseEnv`` (single), ``TMReleaseVectorEnv`` (native ``gymnasium.vector.VectorEnv``, the
registered ``vector_entry_point``, Gymnasium's NEXT_STEP autoreset by default) with its per-sub-env
views ``TMReleaseSubEnv``, and ``TMReleaseSB3VecEnv`` (stable-baselines3 ``VecEnv``).

The id exists only where this package was imported (Gymnasium 1.x loads no plugins): in worker
processes started by forkserver or spawn, make it as ``"tmgym:" + ENV_ID``, which imports it first.
"""

from __future__ import annotations

import importlib
from typing import Any

from gymnasium.envs.registration import register, registry

ENV_ID = "tmgym/TMRelease-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="tmgym.envs.tm_release:TMReleaseEnv",
             vector_entry_point="tmgym.envs.vector:TMReleaseVectorEnv")

_LAZY = {
    "TMReleaseEnv": "tm_release",
    "TMReleaseVectorEnv": "vector",
    "TMReleaseSubEnv": "vector",
    "TMReleaseSB3VecEnv": "sb3",
    "TMReleaseConfig": "config",
    "load_config": "config",
    "release_for_action": "release",
    "action_for_release": "release",
    "decode": "observation",
}

__all__ = ["ENV_ID", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
