"""A native Gymnasium VectorEnv: N releases per step in one batched simulator call.

Sub-env i of ``reset(seed=s)`` draws exactly what ``TMReleaseEnv.reset(seed=s + i)`` draws
(Gymnasium's convention, which SyncVectorEnv follows too), each from its own
``Generator(PCG64(SeedSequence(s + i)))``; ``reset()`` with no seed on a fresh env spawns N
children of one fresh SeedSequence. Steps, rewards and infos match a SyncVectorEnv over
TMReleaseEnv with the same autoreset mode, key for key, but come from one ``simulate_batch``.

Every episode is one step. ``autoreset_mode`` SAME_STEP (default, as SB3 expects) returns the
next episodes' observations at once, with the finished ones in ``info["final_obs"]`` and their
infos in ``info["final_info"]``; NEXT_STEP returns the finished episodes' observations and resets
on the following call, whose reward is 0.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import observation as _obs
from .config import TMReleaseConfig, load_config
from .core import Episodes, ReleaseCore, StepOutcome
from .tm_release import RENDER_MODES


def _with_masks(info: dict[str, Any], n: int) -> dict[str, Any]:
    """Gymnasium's vector info layout: every key paired with an all-True boolean ``_key`` mask.

    The masks are rows of one block (one allocation), each its own (n,) array as in SyncVectorEnv.
    """
    masks = np.ones((len(info), n), dtype=np.bool_)
    out: dict[str, Any] = {}
    for (key, value), m in zip(info.items(), masks):
        out[key] = value
        out[f"_{key}"] = m
    return out


class TMReleaseVectorEnv(VectorEnv):
    """N TMRelease episodes stepped together (see the module docstring)."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": 4, "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 1, config: Any = None, render_mode: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP, **overrides: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}")
        mode = AutoresetMode(autoreset_mode) if isinstance(autoreset_mode, str) else autoreset_mode
        if mode not in (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP):
            raise ValueError(f"autoreset_mode must be SAME_STEP or NEXT_STEP, got {autoreset_mode!r}")
        overrides.pop("max_episode_steps", None)  # every episode is one step
        self.config: TMReleaseConfig = load_config(config, **overrides)
        self.core = ReleaseCore(self.config)
        self.num_envs = int(num_envs)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.render_mode = render_mode
        self.single_observation_space = self.core.observation_space
        self.single_action_space = self.core.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] | None = None
        self._episodes: Episodes | None = None
        self._obs: np.ndarray | None = None
        self._pending_reset = np.zeros(self.num_envs, dtype=np.bool_)
        self._last: tuple[Episodes, StepOutcome] | None = None

    @property
    def body(self):
        return self.core.body

    @property
    def action_names(self) -> tuple[str, ...]:
        return self.core.scaling.names

    @property
    def np_random_generators(self) -> list[np.random.Generator]:
        """The per-sub-env generators (created on the first reset)."""
        if self._rngs is None:
            self._seed(None)
        return self._rngs

    @property
    def episodes(self) -> Episodes | None:
        """The current episode of every sub-env (site, observation features, restitution)."""
        return self._episodes

    @property
    def last_outcome(self) -> tuple[Episodes, StepOutcome] | None:
        """The episodes and batched outcome of the last simulated step (None before one)."""
        return self._last

    def decode(self, obs) -> dict[str, np.ndarray]:
        return _obs.decode(obs)

    def _seed(self, seed) -> None:
        n = self.num_envs
        if seed is None:
            children = np.random.SeedSequence().spawn(n)
            self._rngs = [np.random.Generator(np.random.PCG64(c)) for c in children]
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            self._rngs = [seeding.np_random(int(seed) + i)[0] for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must be an int, None or a list of {n} seeds, got {len(seeds)} seeds")
            rngs = self._rngs
            self._rngs = [seeding.np_random(s)[0] if s is not None else
                          (rngs[i] if rngs is not None else seeding.np_random(None)[0]) for i, s in enumerate(seeds)]

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        if seed is not None or self._rngs is None:
            self._seed(seed)
        self._episodes = self.core.new_episodes(self._rngs, options)
        self._pending_reset[:] = False
        self._last = None
        self._obs = self.core.observe(self._episodes)
        return self._obs.copy(), _with_masks(self.core.reset_info(self._episodes), self.num_envs)

    def step(self, actions):
        if self._episodes is None:
            raise RuntimeError("call reset() before step()")
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and self._pending_reset.any():
            return self._next_step_reset()
        outcome = self.core.step(self._episodes, actions, self._rngs, record_trajectory=self.render_mode is not None)
        self._last = (self._episodes, outcome)
        n = self.num_envs
        rewards = outcome.reward.copy()
        terminated = np.ones(n, dtype=np.bool_)
        truncated = np.zeros(n, dtype=np.bool_)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._pending_reset[:] = True
            return self._obs.copy(), rewards, terminated, truncated, _with_masks(outcome.info, n)
        final_obs = np.empty(n, dtype=object)
        final_obs[:] = list(self._obs)  # rows of the finished batch, which is never handed out itself
        self._episodes = self.core.new_episodes(self._rngs)
        self._obs = self.core.observe(self._episodes)
        info = {"final_obs": final_obs, "_final_obs": np.ones(n, dtype=np.bool_),
                "final_info": _with_masks(outcome.info, n), "_final_info": np.ones(n, dtype=np.bool_)}
        info.update(_with_masks(self.core.reset_info(self._episodes), n))
        return self._obs.copy(), rewards, terminated, truncated, info

    def _next_step_reset(self):
        """NEXT_STEP: the call after the episodes ended starts new ones (all sub-envs end together)."""
        n = self.num_envs
        self._episodes = self.core.new_episodes(self._rngs)
        self._pending_reset[:] = False
        self._obs = self.core.observe(self._episodes)
        info = _with_masks(self.core.reset_info(self._episodes), n)
        return self._obs.copy(), np.zeros(n), np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_), info

    def render(self):
        """Pictures of every sub-env's last episode (a tuple of (H, W, 3) arrays) in rgb_array mode."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        from .render import render_episode

        frames = []
        for i in range(self.num_envs):
            ep = None if self._episodes is None else _row(self._episodes, i)
            last = None
            if self._last is not None:
                ep_last, out = self._last
                ep = _row(ep_last, i)
                last = (ep, _row_outcome(out, i))
            frames.append(render_episode(self.core, ep, last))
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        self._episodes = None


def _row(ep: Episodes, i: int) -> Episodes:
    idx = np.array([i])
    return Episodes(sites=ep.sites.take(idx), features=ep.features[idx], restitution=ep.restitution[idx])


class _OneRow:
    """Row i of a batch result, looked up in the simulated subset."""

    def __init__(self, result, j: int):
        self._r, self._j = result, j

    def __getitem__(self, k: int):
        return self._r[self._j]


def _row_outcome(out: StepOutcome, i: int) -> StepOutcome:
    info = {k: v[i:i + 1] for k, v in out.info.items()}
    simulated = out.simulated[i:i + 1]
    result = _OneRow(out.result, int(np.sum(out.simulated[:i]))) if out.simulated[i] else None
    return StepOutcome(reward=out.reward[i:i + 1], info=info, result=result, simulated=simulated)
