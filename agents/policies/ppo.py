"""A trained stable-baselines3 PPO policy, loaded with its observation-normalisation statistics.

``PPOPolicy(path, env_config)`` reads ``path`` (a ``.zip`` saved by tmgym-train, or a run folder
holding ``model.zip``), the VecNormalize statistics saved beside it and, when the run folder has
one, the training config: the policy's actions are release parameters under the *training*
environment's ranges and are re-expressed in the evaluation environment's action space, so a
policy can be evaluated on any variant whose pinned parameters it agrees with. Everything is
checked on load, before any simulation: a missing file, a file that is not a PPO model, or a model
trained for another observation or action space is a clear error.
"""

from __future__ import annotations

import hashlib
import pickle
import re
from pathlib import Path
from typing import Any

import numpy as np

from tmgym.envs import observation as _obs
from tmgym.envs.config import TMReleaseConfig
from tmgym.envs.release import ActionScaling, action_for_release

from .base import as_env_config, check_observations

VECNORMALIZE_FILE = "vecnormalize.pkl"
MODEL_FILE = "model.zip"
RUN_CONFIG_FILE = "config.yaml"
_CHECKPOINT = re.compile(r"^(?P<prefix>.+)_(?P<steps>\d+)_steps$")


def vecnormalize_path(model_path: Path) -> Path | None:
    """The VecNormalize statistics that belong to a saved model, if any.

    ``ckpt_<N>_steps.zip`` -> ``ckpt_vecnormalize_<N>_steps.pkl`` (CheckpointCallback's names);
    ``<name>.zip`` -> ``<name>_vecnormalize.pkl``, else ``vecnormalize.pkl`` in its folder, else
    ``<name>/vecnormalize.pkl`` (rl-zoo3's layout).
    """
    m = _CHECKPOINT.match(model_path.stem)
    candidates = []
    if m:
        candidates.append(model_path.with_name(f"{m['prefix']}_vecnormalize_{m['steps']}_steps.pkl"))
    candidates += [model_path.with_name(f"{model_path.stem}_vecnormalize.pkl"), model_path.with_name(VECNORMALIZE_FILE),
                   model_path.parent / model_path.stem / VECNORMALIZE_FILE]
    return next((p for p in candidates if p.is_file()), None)


def run_folder(model_path: Path) -> Path | None:
    """The training run folder of a model (the one with config.yaml: its own folder or the parent)."""
    for folder in (model_path.parent, model_path.parent.parent):
        if (folder / RUN_CONFIG_FILE).is_file():
            return folder
    return None


def _space_text(space: Any) -> str:
    return f"{type(space).__name__}(shape={getattr(space, 'shape', None)})"


class PPOPolicy:
    """Deterministic actions of a saved PPO model (see the module docstring)."""

    def __init__(self, model_path: str | Path, env_config: Any = None, name: str = "ppo"):
        path = Path(model_path).expanduser()
        if path.is_dir():
            path = path / MODEL_FILE
        if not path.is_file():
            raise FileNotFoundError(f"policy file {str(path)!r} does not exist (expected a PPO model .zip saved "
                                    "by tmgym-train, or one of the names 'analytic', 'nominal', 'oracle')")
        self.name = name
        self.path = path
        self.env_config: TMReleaseConfig = as_env_config(env_config)
        from stable_baselines3 import PPO

        try:
            self.model = PPO.load(path, device="cpu")
        except Exception as exc:  # a zip of something else, a truncated file, ...
            raise ValueError(f"policy file {str(path)!r} is not a loadable stable-baselines3 PPO model: {exc}") from exc
        expected = _obs.observation_space()
        if self.model.observation_space.shape != expected.shape:
            raise ValueError(f"policy file {str(path)!r} was trained for observations "
                             f"{_space_text(self.model.observation_space)}, but tmgym/TMRelease-v0 observes "
                             f"{_space_text(expected)}; retrain it for this environment")
        self.train_env_config = self._training_env_config()
        self._train_scaling = ActionScaling.from_config(self.train_env_config.release)
        self._eval_scaling = ActionScaling.from_config(self.env_config.release)
        k = len(self._train_scaling.free)
        if self.model.action_space.shape != (k,):
            raise ValueError(f"policy file {str(path)!r} acts in {_space_text(self.model.action_space)}, but its "
                             f"environment config has {k} free release parameters; the model and config disagree")
        self._remap = not (np.array_equal(self._train_scaling.low, self._eval_scaling.low)
                           and np.array_equal(self._train_scaling.high, self._eval_scaling.high))
        if self._remap:  # pinned values must agree; fail now rather than at the first batch
            self._to_eval(np.zeros((1, k)))
        self.vecnormalize = self._load_vecnormalize()

    @property
    def fingerprint(self) -> str:
        """Hash of the model file and its normalisation statistics (what the evaluation cache keys on)."""
        h = hashlib.sha256(self.path.read_bytes())
        stats = vecnormalize_path(self.path)
        if stats is not None:
            h.update(stats.read_bytes())
        return f"ppo-{h.hexdigest()[:16]}"

    def _training_env_config(self) -> TMReleaseConfig:
        folder = run_folder(self.path)
        if folder is None:
            return self.env_config
        from ..train_config import load_train_config

        return load_train_config(folder / RUN_CONFIG_FILE).env_config()

    def _load_vecnormalize(self):
        stats = vecnormalize_path(self.path)
        if stats is None:
            return None
        with open(stats, "rb") as fh:
            vn = pickle.load(fh)
        shape = getattr(getattr(vn, "observation_space", None), "shape", None)
        if shape != _obs.observation_space().shape:
            raise ValueError(f"normalisation statistics {str(stats)!r} are for observations of shape {shape}, "
                             f"not {_obs.observation_space().shape}")
        return vn

    def _to_eval(self, actions: np.ndarray) -> np.ndarray:
        params = self._train_scaling.to_release(np.clip(actions, -1.0, 1.0))
        names = ("offset_east_m", "offset_north_m", "altitude_m", "speed_down_mps", "velocity_east_mps",
                 "velocity_north_mps")
        try:
            return np.atleast_2d(action_for_release(**{n: params[:, i] for i, n in enumerate(names)},
                                                    config=self._eval_scaling))
        except ValueError as exc:
            raise ValueError(f"policy file {str(self.path)!r} was trained with release ranges the evaluation "
                             f"environment does not admit: {exc}") from exc

    def act(self, observations: np.ndarray) -> np.ndarray:
        obs = check_observations(observations).astype(np.float32)
        if self.vecnormalize is not None:
            obs = self.vecnormalize.normalize_obs(obs)
        actions, _ = self.model.predict(obs, deterministic=True)
        actions = np.asarray(actions, dtype=np.float64).reshape(obs.shape[0], -1)
        return self._to_eval(actions) if self._remap else actions
