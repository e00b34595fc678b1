"""Policies: one batched interface (observations (N, 14) -> actions (N, k)) and its implementations.

``make_policy(spec, env_config)`` builds one from a name — ``"analytic"`` (eq. 11), ``"nominal"``
(the mission's 20 cm/s from 100 m), ``"oracle"`` (per-site numerical optimum) — or from the path
of a PPO model saved by tmgym-train.
"""

from __future__ import annotations

import difflib
import zipfile
from pathlib import Path
from typing import Any

from .analytic import AnalyticPolicy
from .base import Policy, ReleasePolicy
from .nominal import NominalPolicy
from .oracle import OraclePolicy, OracleSettings

BASELINES = ("analytic", "nominal", "oracle")
MODEL_FILE = "model.zip"  # the same name as agents.policies.ppo.MODEL_FILE (not imported: that pulls in SB3)

__all__ = ["BASELINES", "AnalyticPolicy", "NominalPolicy", "OraclePolicy", "OracleSettings", "PPOPolicy",
           "Policy", "ReleasePolicy", "check_policy_spec", "make_policy"]

_ALLOWED = (f"allowed are {', '.join(repr(b) for b in BASELINES)} or the path of a PPO model saved by "
            f"tmgym-train (a .zip, or a run folder holding {MODEL_FILE})")


def check_policy_spec(spec: "str | Path") -> "str | Path":
    """The built-in name, or the model file's Path, that ``spec`` names - checked without loading anything.

    Cheap enough to run over every policy of a command before any body is built: a built-in name,
    or a file that exists and is a stable-baselines3 model archive (a zip with a ``data`` entry).
    Raises ValueError for an unknown name (with the nearest built-in name) or a file that is not a
    model, and FileNotFoundError for a path that does not exist.
    """
    if not isinstance(spec, (str, Path)) or not str(spec).strip():
        raise ValueError(f"policy must be a name or a path; {_ALLOWED}; got {spec!r}")
    text = str(spec)
    if text in BASELINES:
        return text
    path = Path(text).expanduser()
    if path.is_dir():
        if not (path / MODEL_FILE).is_file():
            raise FileNotFoundError(f"policy folder {text!r} holds no {MODEL_FILE}; {_ALLOWED}")
        path = path / MODEL_FILE
    elif not path.exists():
        if not path.suffix and len(path.parts) == 1:  # a bare word: a mistyped name rather than a file
            near = difflib.get_close_matches(text.lower(), BASELINES, n=1, cutoff=0.6)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise ValueError(f"unknown policy {text!r}{hint}: {_ALLOWED}")
        raise FileNotFoundError(f"policy file {text!r} does not exist (expected a PPO model .zip saved by "
                                f"tmgym-train, or one of the names {', '.join(repr(b) for b in BASELINES)})")
    elif not path.is_file():
        raise ValueError(f"policy {text!r} is not a regular file; {_ALLOWED}")
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
    except (zipfile.BadZipFile, OSError) as exc:
        raise ValueError(f"policy file {text!r} is not a loadable stable-baselines3 PPO model: {exc}") from None
    if "data" not in names:
        raise ValueError(f"policy file {text!r} is not a loadable stable-baselines3 PPO model: the zip has no "
                         f"'data' entry (it holds {sorted(names)[:5]})")
    return path


def make_policy(spec: "str | Path", env_config: Any = None, *, oracle_settings: OracleSettings | None = None,
                oracle_cache: "str | Path | None" = None, name: str | None = None) -> Policy:
    """The policy named by ``spec`` for the environment ``env_config`` (see the module docstring).

    ``spec`` is checked first by :func:`check_policy_spec`. Raises FileNotFoundError for a path that
    does not exist and ValueError for an unknown name or a model that does not fit the environment,
    before anything is simulated.
    """
    checked = check_policy_spec(spec)
    if checked == "analytic":
        policy: Policy = AnalyticPolicy(env_config)
    elif checked == "nominal":
        policy = NominalPolicy(env_config)
    elif checked == "oracle":
        policy = OraclePolicy(env_config, settings=oracle_settings, cache_path=oracle_cache)
    else:
        from .ppo import PPOPolicy

        policy = PPOPolicy(checked, env_config)
    if name is not None:
        policy.name = name
    return policy


def __getattr__(name: str) -> Any:
    if name == "PPOPolicy":  # imports stable-baselines3 and torch only when asked for
        from .ppo import PPOPolicy

        return PPOPolicy
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
