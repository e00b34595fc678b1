"""A stable-baselines3 VecEnv over the same batched core: N releases in one simulator call.

SB3 does not take a Gymnasium VectorEnv, so this adapter speaks SB3's API (same-step reset,
``dones``, a list of info dicts with ``terminal_observation`` and ``TimeLimit.truncated``) on
top of :class:`~tmgym.envs.vector.TMReleaseVectorEnv`. Its episodes match a ``DummyVecEnv``
over ``TMReleaseEnv`` seeded alike (``venv.seed(s)`` gives sub-env i the seed s + i), key for key.
Wrap it in ``VecMonitor`` for episode statistics and ``VecNormalize`` as usual.

The sub-envs are rows of one batch: ``envs[i]`` is the :class:`~tmgym.envs.vector.TMReleaseSubEnv`
view of row i (as ``DummyVecEnv.envs[i]`` is its i-th env), and ``get_attr``, ``set_attr`` and
``env_method`` act on those views as DummyVecEnv's do on its envs. Attributes the rows share (the
config, the spaces, the render mode, ...) can be set only for all of them at once. After a step,
``render()`` draws each sub-env's finished release (a DummyVecEnv's envs have already reset and draw
the new episode).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from .tm_release import info_rows
from .vector import TMReleaseSubEnv, TMReleaseVectorEnv


class TMReleaseSB3VecEnv(VecEnv):
    """``num_envs`` TMRelease episodes per step for stable-baselines3 (see the module docstring)."""

    def __init__(self, num_envs: int = 8, config: Any = None, render_mode: str | None = None, **overrides: Any):
        self.venv = TMReleaseVectorEnv(num_envs=num_envs, config=config, render_mode=render_mode,
                                       autoreset_mode=AutoresetMode.SAME_STEP, **overrides)
        self._actions: np.ndarray | None = None
        self._obs: np.ndarray | None = None
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self.reset_infos = [{} for _ in range(num_envs)]

    @property
    def config(self):
        return self.venv.config

    @property
    def core(self):
        return self.venv.core

    def _reset_options_arrays(self) -> dict[str, Any] | None:
        opts = self._options
        if not any(opts):
            return None
        keys = set(opts[0])
        if any(set(o) != keys for o in opts):
            raise ValueError("set_options: every sub-env must get the same option keys")
        return {k: np.array([o[k] for o in opts], dtype=float) for k in keys}

    def reset(self) -> VecEnvObs:
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        obs, info = self.venv.reset(seed=seeds, options=self._reset_options_arrays())
        self._reset_seeds()
        self._reset_options()
        self._obs = obs
        self.reset_infos = info_rows(self.venv.core.reset_info(self.venv.episodes), self.num_envs)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        old_obs = self._obs
        obs, rewards, terminated, truncated, _ = self.venv.step(self._actions)
        self._actions = None
        _, outcome = self.venv.last_outcome
        infos = info_rows(outcome.info, self.num_envs)
        for d, terminal in zip(infos, old_obs.copy()):
            d["TimeLimit.truncated"] = False
            d["terminal_observation"] = terminal
        self.reset_infos = info_rows(self.venv.core.reset_info(self.venv.episodes), self.num_envs)
        self._obs = obs
        return obs.copy(), rewards.astype(np.float32), terminated | truncated, infos

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return list(self.venv.render())

    @property
    def envs(self) -> tuple[TMReleaseSubEnv, ...]:
        """The view of each sub-env (see the module docstring)."""
        return self.venv.envs

    def _targets(self, indices: VecEnvIndices) -> list[TMReleaseSubEnv]:
        return [self.venv.envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [env.get_wrapper_attr(attr_name) for env in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        targets = self._targets(indices)
        if attr_name in TMReleaseSubEnv.SHARED:
            if {env.index for env in targets} != set(range(self.num_envs)):
                raise ValueError(f"set_attr({attr_name!r}): the sub-envs share {attr_name!r} (rows of one batch); "
                                 f"set it for all of them (indices=None)")
            self.venv.set_attr(attr_name, value)
            if attr_name == "render_mode":  # SB3's VecEnv keeps its own copy, which get_images reads
                self.render_mode = value
            return
        for env in targets:
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return [env.get_wrapper_attr(method_name)(*method_args, **method_kwargs) for env in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        from stable_baselines3.common.env_util import is_wrapped

        return [is_wrapped(env, wrapper_class) for env in self._targets(indices)]
