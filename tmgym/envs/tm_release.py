"""``tmgym/TMRelease-v0``: choose where and how to release a target marker above a site.

## Description
One decision per episode. ``reset()`` draws a target site and the marker's restitution and
observes them; the action is the release (an offset in the site's east/north plane, the
altitude, and the velocity); ``step()`` simulates the fall, the bounces and the settling, and
ends the episode (``terminated=True``).

## Action space
``Box(-1, 1, (k,), float32)``: one component per free release parameter, in the order of
``env.unwrapped.action_names``, scaled as in :mod:`tmgym.envs.release` (defaults: east/north
offset +-50 m, altitude pinned at 100 m, downward speed 0-0.6 m/s, east/north speed
+-0.1 m/s). Out-of-range actions are clipped (``info["action_clipped"]``); NaN or infinity,
a wrong shape and anything but real numbers (bool, complex, str, None) raise ValueError. float32
and float64 arrays, integer arrays and plain lists of floats are used in float64 as given.

## Observation space
``Box((14,), float32)``, see :mod:`tmgym.envs.observation`; ``env.unwrapped.decode(obs)`` or
:func:`tmgym.envs.observation.decode` give SI values.

## Reward
See :mod:`tmgym.envs.reward`. ``info`` carries the settling time, the miss, the travel from first
impact to rest, the impacts, the first impact and rest points (body frame and lat/lon), the
actual release after noise and the status.

## Arguments
``config`` (variant name such as ``"nominal"``, a YAML path, a dict or a TMReleaseConfig),
``render_mode`` (``"rgb_array"`` or ``"human"``) and any config key as a keyword override.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from . import observation as _obs
from .config import TMReleaseConfig, load_config
from .core import Episodes, ReleaseCore, StepOutcome, check_reset_options
from .release import check_actions

RENDER_MODES = ["rgb_array", "human"]


def _column(arr: np.ndarray) -> list[Any]:
    """The rows of one batched info array as the types a single env's info holds (see single_info)."""
    if arr.dtype == np.bool_:
        return arr.tolist()  # Python bool
    if arr.dtype == object:
        return [str(v) for v in arr]
    if arr.ndim > 1:
        return list(arr.copy())  # (3,) rows of a fresh array, so no row aliases the batch
    return list(arr)  # numpy scalars, as arr[i] gives


def single_info(info: dict[str, np.ndarray], i: int = 0) -> dict[str, Any]:
    """Row ``i`` of a batched info dict: numpy scalars, (3,) arrays, Python str and bool.

    These are the types Gymnasium's vector envs batch into float/int arrays, (N, 3) arrays,
    object arrays and bool arrays, which is what the native VectorEnv returns directly.
    """
    out: dict[str, Any] = {}
    for key, arr in info.items():
        v = arr[i]
        if arr.dtype == np.bool_:
            out[key] = bool(v)
        elif arr.dtype == object:
            out[key] = str(v)
        elif arr.ndim > 1:
            out[key] = v.copy()
        else:
            out[key] = v
    return out


def info_rows(info: dict[str, np.ndarray], n: int) -> list[dict[str, Any]]:
    """The ``n`` rows of a batched info dict, ``[single_info(info, i) for i in range(n)]`` built column by column."""
    if not info:
        return [{} for _ in range(n)]
    keys = list(info)
    columns = [_column(info[k]) for k in keys]
    return [dict(zip(keys, row)) for row in zip(*columns)]


class TMReleaseEnv(gym.Env):
    """Release one target marker per episode (see the module docstring)."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": 4}

    def __init__(self, config: Any = None, render_mode: str | None = None, **overrides: Any):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}")
        self.config: TMReleaseConfig = load_config(config, **overrides)
        self.core = ReleaseCore(self.config)
        self.observation_space = self.core.observation_space
        self.action_space = self.core.action_space
        self.render_mode = render_mode
        self._episodes: Episodes | None = None
        self._done = False
        self._last: tuple[Episodes, StepOutcome] | None = None
        self._window = None

    @property
    def body(self):
        return self.core.body

    @property
    def action_names(self) -> tuple[str, ...]:
        """The release parameter of each action component."""
        return self.core.scaling.names

    def decode(self, obs) -> dict[str, np.ndarray]:
        """SI values of an observation (see :func:`tmgym.envs.observation.decode`)."""
        return _obs.decode(obs)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        check_reset_options(options, 1)  # a refused reset changes nothing, not even the seed
        super().reset(seed=seed)
        self._episodes = self.core.new_episodes([self.np_random], options)
        self._done = False
        self._last = None
        return self.core.observe(self._episodes)[0], single_info(self.core.reset_info(self._episodes))

    def step(self, action):
        if self._episodes is None:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode has ended (one release per episode); call reset()")
        k = self.action_space.shape[0]
        check_actions(action, k)  # the dtype, shape and finiteness checks, naming ``action``
        if np.ndim(action) != 1:
            raise ValueError(f"action must have shape ({k},), got {np.shape(action)}")
        outcome = self.core.step(self._episodes, np.asarray(action, dtype=np.float64)[None, :], [self.np_random],
                                 record_trajectory=self.render_mode is not None)
        self._done = True
        self._last = (self._episodes, outcome)
        obs = self.core.observe(self._episodes)[0]
        if self.render_mode == "human":
            self.render()
        return obs, float(outcome.reward[0]), True, False, single_info(outcome.info)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from .render import render_episode, show

        frame = render_episode(self.core, self._episodes, self._last)
        if self.render_mode == "rgb_array":
            return frame
        self._window = show(frame, self._window)
        return None

    def close(self):
        if self._window is not None:
            from .render import close_window

            close_window(self._window)
            self._window = None
