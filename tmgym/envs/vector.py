"""A native Gymnasium VectorEnv: N releases per step in one batched simulator call.

Sub-env i of ``reset(seed=s)`` draws exactly what ``TMReleaseEnv.reset(seed=s + i)`` draws
(Gymnasium's convention, which SyncVectorEnv follows too), each from its own
``Generator(PCG64(SeedSequence(s + i)))``; ``reset()`` with no seed on a fresh env spawns N
children of one fresh SeedSequence. Observations, rewards, flags and infos match a SyncVectorEnv
over TMReleaseEnv in the same autoreset mode, key for key and bit for bit (partial resets
included), but the releases of a step come from one ``simulate_batch``.

Every episode is one step. ``autoreset_mode`` is Gymnasium's:

* ``NEXT_STEP`` (default, as SyncVectorEnv and Gymnasium's vector wrappers expect): a step returns
  the finished episodes' observations; the next call starts new episodes instead of simulating
  (reward 0, not terminated), so a release costs two calls.
* ``SAME_STEP`` (what the SB3 adapter uses): a step returns the next episodes' observations at once,
  the finished ones in ``info["final_obs"]`` and their infos in ``info["final_info"]``.
* ``DISABLED``: nothing resets by itself; after a step call ``reset()`` (or
  ``reset(options={"reset_mask": mask})``) before the next one.

``reset(options={"reset_mask": mask})`` resets only the sub-envs where the (N,) bool ``mask`` is
True, as in SyncVectorEnv. ``envs`` holds a :class:`TMReleaseSubEnv` view of each sub-env, and
``call``/``get_attr``/``set_attr`` act on them as SyncVectorEnv's do on its sub-envs.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import observation as _obs
from .config import TMReleaseConfig, load_config
from .core import Episodes, ReleaseCore, StepOutcome, check_reset_options
from .site_pool import SiteTable
from .tm_release import RENDER_MODES, TMReleaseEnv

AUTORESET_MODES = tuple(AutoresetMode)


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


def _scatter_info(n: int, parts: Sequence[tuple[np.ndarray, dict[str, np.ndarray]]]) -> dict[str, Any]:
    """One vector info from batched infos of disjoint row sets, laid out as SyncVectorEnv's ``_add_info`` does.

    ``parts`` pairs row indices with an info of those rows. A key's array is zero (None for objects) and its
    ``_key`` mask False in the rows whose info lacks it.
    """
    out: dict[str, Any] = {}
    for rows, info in parts:
        for key, value in info.items():
            if key not in out:
                shape = (n,) + value.shape[1:]
                out[key] = (np.full(shape, None, dtype=object) if value.dtype == object
                            else np.zeros(shape, dtype=value.dtype))
                out[f"_{key}"] = np.zeros(n, dtype=np.bool_)
            out[key][rows] = value
            out[f"_{key}"][rows] = True
    return out


def _take_episodes(ep: Episodes, rows: np.ndarray) -> Episodes:
    return Episodes(sites=ep.sites.take(rows), features=ep.features[rows], restitution=ep.restitution[rows])


def _put_episodes(ep: Episodes, rows: np.ndarray, new: Episodes) -> Episodes:
    """``ep`` with its ``rows`` replaced by the episodes of ``new`` (one per row, in order); ``ep`` is unchanged."""
    fields = {}
    for f in dataclasses.fields(SiteTable):
        a = getattr(ep.sites, f.name).copy()
        a[rows] = getattr(new.sites, f.name)
        fields[f.name] = a
    features, restitution = ep.features.copy(), ep.restitution.copy()
    features[rows], restitution[rows] = new.features, new.restitution
    return Episodes(sites=SiteTable(**fields), features=features, restitution=restitution)


def _check_seed(seed: Any, name: str = "seed") -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{name} must be an integer >= 0 or None, got {seed!r}")
    return int(seed)


def _seeds_per_sub_env(seed: Any, n: int) -> list[int | None]:
    """The seed of each of ``n`` sub-envs from ``reset(seed=...)``'s int (s + i) or list, checked."""
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        base = _check_seed(seed)
        return [base + i for i in range(n)]
    if not isinstance(seed, (list, tuple, np.ndarray)):
        raise ValueError(f"seed must be an integer >= 0, None or a list of {n} of them, got {seed!r}")
    if len(seed) != n:
        raise ValueError(f"seed must be an int, None or a list of {n} seeds (one per sub-env), got {len(seed)} seeds")
    return [None if s is None else _check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]


def _reset_mask(mask: Any, n: int) -> np.ndarray:
    """The (n,) bool ``reset_mask`` of a partial reset, checked as SyncVectorEnv checks it."""
    if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (n,):
        got = f"{type(mask).__name__} of dtype {mask.dtype} and shape {mask.shape}" if isinstance(mask, np.ndarray) \
            else repr(mask)
        raise ValueError(f"reset options: reset_mask must be a numpy bool array of shape ({n},), got {got}")
    if not mask.any():
        raise ValueError("reset options: reset_mask must be True for at least one sub-env")
    return mask


def _options_for_rows(options: dict[str, Any], rows: np.ndarray, n: int) -> dict[str, Any]:
    """Reset options for a subset of the sub-envs: per-sub-env arrays (length n) cut to ``rows``, scalars kept."""
    out = {}
    for key, value in options.items():
        a = np.asarray(value)
        out[key] = a[rows] if a.ndim == 1 and a.shape[0] == n else value
    return out


class TMReleaseVectorEnv(VectorEnv):
    """N TMRelease episodes stepped together (see the module docstring)."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": 4, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, config: Any = None, render_mode: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **overrides: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode must be a gymnasium.vector.AutoresetMode or one of "
                             f"{[m.value for m in AUTORESET_MODES]}, got {autoreset_mode!r}") from None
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
        self._seeds: list[int] = [-1] * self.num_envs
        self._episodes: Episodes | None = None
        self._obs: np.ndarray | None = None
        self._ended = np.zeros(self.num_envs, dtype=np.bool_)  # episode over, sub-env not reset yet
        self._last: tuple[Episodes, StepOutcome] | None = None
        self._last_rows = np.arange(0)  # sub-envs of the last simulated step, rows of self._last
        self._last_row_of = np.full(self.num_envs, -1)  # sub-env -> its row in self._last, -1: none to show
        self.envs: tuple[TMReleaseSubEnv, ...] = tuple(TMReleaseSubEnv(self, i) for i in range(self.num_envs))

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
            self._seed(None, np.arange(self.num_envs))
        return self._rngs

    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        """Each sub-env's generator, as SyncVectorEnv's ``np_random`` gives them."""
        return tuple(self.np_random_generators)

    @property
    def np_random_seed(self) -> tuple[int, ...]:
        """Each sub-env's seed (-1 where its generator came from no integer seed), as in SyncVectorEnv."""
        _ = self.np_random_generators  # seeds every sub-env on first use, as the generators do
        return tuple(self._seeds)

    @property
    def episodes(self) -> Episodes | None:
        """The current episode of every sub-env (site, observation features, restitution)."""
        return self._episodes

    @property
    def last_outcome(self) -> tuple[Episodes, StepOutcome] | None:
        """The episodes and batched outcome of the last simulated step (None before one).

        Its rows are the sub-envs in ``last_outcome_rows``: all of them, except in a NEXT_STEP step after a
        partial reset, which simulates only the sub-envs that were not due to reset.
        """
        return self._last

    @property
    def last_outcome_rows(self) -> np.ndarray:
        """The sub-env of each row of ``last_outcome``."""
        return self._last_rows.copy()

    def decode(self, obs) -> dict[str, np.ndarray]:
        return _obs.decode(obs)

    # --- Gymnasium's sub-env access (as SyncVectorEnv) and the gym.Env attribute protocol ---------------
    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """``name`` of every sub-env view, called with the arguments when callable (SyncVectorEnv.call)."""
        out = []
        for env in self.envs:
            f = env.get_wrapper_attr(name)
            out.append(f(*args, **kwargs) if callable(f) else f)
        return tuple(out)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """``name`` of every sub-env view (SyncVectorEnv.get_attr, which is ``call``)."""
        return self.call(name)

    def set_attr(self, name: str, values: Any) -> None:
        """Set ``name`` on the sub-envs: a list/tuple of one value each, or one value for all (SyncVectorEnv.set_attr).

        Attributes the sub-envs share (the config, spaces, ...; see :class:`TMReleaseSubEnv`) take one value for all.
        """
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr({name!r}): give one value per sub-env ({self.num_envs}) or a single value, "
                             f"got {len(values)} values")
        if name in TMReleaseSubEnv.SHARED:
            if any(v is not values[0] and v != values[0] for v in values[1:]):
                raise ValueError(f"set_attr({name!r}): the sub-envs share {name!r} (they are rows of one batch); "
                                 f"give every sub-env the same value")
            TMReleaseSubEnv.check_settable(name)
            if name == "render_mode" and values[0] is not None and values[0] not in RENDER_MODES:
                raise ValueError(f"render_mode must be one of {RENDER_MODES} or None, got {values[0]!r}")
            setattr(self, name, values[0])
            return
        for env, value in zip(self.envs, values):
            env.set_wrapper_attr(name, value)

    def has_wrapper_attr(self, name: str) -> bool:
        return hasattr(self, name)

    def get_wrapper_attr(self, name: str) -> Any:
        return getattr(self, name)

    def set_wrapper_attr(self, name: str, value: Any, *, force: bool = True) -> bool:
        """Set ``name`` on this env (gym.Env.set_wrapper_attr: unless ``force``, only an attribute it has)."""
        if force or hasattr(self, name):
            setattr(self, name, value)
            return True
        return False

    # --- seeding and reset ------------------------------------------------------------------------------
    def _seed(self, seed: Any, rows: np.ndarray) -> None:
        """New generators for the sub-envs ``rows`` from ``seed`` (an int s gives sub-env i the seed s + i).

        ``None`` keeps the generators (on a fresh env: N children of one fresh SeedSequence), as does a None entry
        of a seed list. Every seed is checked before any generator changes.
        """
        n = self.num_envs
        if seed is None:
            if self._rngs is None:
                self._rngs = [np.random.Generator(np.random.PCG64(c)) for c in np.random.SeedSequence().spawn(n)]
                self._seeds = [-1] * n
            return
        per_row = _seeds_per_sub_env(seed, n)
        if self._rngs is None:
            self._rngs = [None] * n  # the first reset resets every sub-env, so every row is filled below
        for i in rows:
            s = per_row[i]
            if s is None and self._rngs[i] is not None:
                continue
            rng, used = seeding.np_random(s)
            self._rngs[i], self._seeds[i] = rng, int(used)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """Start new episodes in every sub-env, or in those where ``options["reset_mask"]`` is True."""
        n = self.num_envs
        options = dict(options) if options else {}
        mask = _reset_mask(options.pop("reset_mask"), n) if "reset_mask" in options else None
        check_reset_options(options or None, n)  # every option named before any generator changes
        if mask is None or mask.all():
            rows = np.arange(n)
            self._seed(seed, rows)
            self._episodes = self.core.new_episodes(self._rngs, options or None)
            self._obs = self.core.observe(self._episodes)
            info = _with_masks(self.core.reset_info(self._episodes), n)
        else:
            if self._episodes is None:
                raise ValueError("reset options: reset_mask needs every sub-env reset once before (call reset() "
                                 "without a mask first)")
            rows = np.flatnonzero(mask)
            self._seed(seed, rows)
            new = self.core.new_episodes([self._rngs[i] for i in rows], _options_for_rows(options, rows, n) or None)
            self._episodes = _put_episodes(self._episodes, rows, new)
            self._obs = self._obs.copy()
            self._obs[rows] = self.core.observe(new)
            info = _scatter_info(n, [(rows, self.core.reset_info(new))])
        self._ended[rows] = False
        self._last_row_of[rows] = -1
        return self._obs.copy(), info

    # --- step ---------------------------------------------------------------------------------------------
    def step(self, actions):
        if self._episodes is None:
            raise RuntimeError("call reset() before step()")
        ended = self._ended
        if ended.any():
            if self.autoreset_mode == AutoresetMode.DISABLED:
                idx = np.flatnonzero(ended)
                which = f"{idx[:8].tolist()}{' ...' if idx.size > 8 else ''} ({idx.size} of {self.num_envs})"
                raise RuntimeError(f"the episodes of sub-envs {which} have ended (one release per episode) and "
                                   f"autoreset_mode is DISABLED: call reset(), or reset(options={{'reset_mask': mask}}) "
                                   f"with mask True for them, before the next step")
            if ended.all():
                return self._next_step_reset()
            return self._next_step_mixed(actions, ended)
        outcome = self._simulate(np.arange(self.num_envs), self._episodes, actions)
        n = self.num_envs
        rewards = outcome.reward.copy()
        terminated = np.ones(n, dtype=np.bool_)
        truncated = np.zeros(n, dtype=np.bool_)
        if self.autoreset_mode != AutoresetMode.SAME_STEP:
            self._ended[:] = True
            return self._obs.copy(), rewards, terminated, truncated, _with_masks(outcome.info, n)
        final_obs = np.empty(n, dtype=object)
        final_obs[:] = list(self._obs)  # rows of the finished batch, which is never handed out itself
        self._episodes = self.core.new_episodes(self._rngs)
        self._obs = self.core.observe(self._episodes)
        info = {"final_obs": final_obs, "_final_obs": np.ones(n, dtype=np.bool_),
                "final_info": _with_masks(outcome.info, n), "_final_info": np.ones(n, dtype=np.bool_)}
        info.update(_with_masks(self.core.reset_info(self._episodes), n))
        return self._obs.copy(), rewards, terminated, truncated, info

    def _simulate(self, rows: np.ndarray, episodes: Episodes, actions) -> StepOutcome:
        """Release, simulate and score the sub-envs ``rows`` (their episodes and actions in that order)."""
        outcome = self.core.step(episodes, actions, [self._rngs[i] for i in rows],
                                 record_trajectory=self.render_mode is not None)
        self._last = (episodes, outcome)
        self._last_rows = rows
        self._last_row_of[:] = -1
        self._last_row_of[rows] = np.arange(rows.size)
        return outcome

    def _next_step_reset(self):
        """NEXT_STEP: the call after every episode ended starts new ones."""
        n = self.num_envs
        self._episodes = self.core.new_episodes(self._rngs)
        self._ended[:] = False
        self._last_row_of[:] = -1
        self._obs = self.core.observe(self._episodes)
        info = _with_masks(self.core.reset_info(self._episodes), n)
        return self._obs.copy(), np.zeros(n), np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_), info

    def _next_step_mixed(self, actions, ended: np.ndarray):
        """NEXT_STEP after a partial reset: the ended sub-envs start new episodes, the others are simulated."""
        n, k = self.num_envs, self.single_action_space.shape[0]
        if np.ndim(actions) != 2 or np.shape(actions)[0] != n:
            raise ValueError(f"action must have shape ({n}, {k}), got {np.shape(actions)}")
        go, new_rows = np.flatnonzero(~ended), np.flatnonzero(ended)
        outcome = self._simulate(go, _take_episodes(self._episodes, go), np.asarray(actions)[go])
        new = self.core.new_episodes([self._rngs[i] for i in new_rows])
        self._episodes = _put_episodes(self._episodes, new_rows, new)
        self._obs = self._obs.copy()
        self._obs[new_rows] = self.core.observe(new)
        self._ended = ~ended
        self._last_row_of[new_rows] = -1
        rewards = np.zeros(n)
        rewards[go] = outcome.reward
        info = _scatter_info(n, [(go, outcome.info), (new_rows, self.core.reset_info(new))])
        return self._obs.copy(), rewards, ~ended, np.zeros(n, dtype=np.bool_), info

    # --- rendering and closing ------------------------------------------------------------------------------
    def render(self):
        """Pictures of every sub-env (a tuple of (H, W, 3) arrays) in rgb_array mode: its last release until it is reset
        by ``reset()`` or a NEXT_STEP reset step, else its current episode."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        return tuple(self.render_sub_env(i) for i in range(self.num_envs))

    def render_sub_env(self, i: int) -> np.ndarray:
        """The picture of sub-env ``i`` alone (see :meth:`render`)."""
        from .render import render_episode

        ep = None if self._episodes is None else _row(self._episodes, i)
        last = None
        j = int(self._last_row_of[i])
        if self._last is not None and j >= 0:
            ep_last, out = self._last
            ep = _row(ep_last, j)
            last = (ep, _row_outcome(out, j))
        return render_episode(self.core, ep, last)

    def close_extras(self, **kwargs: Any) -> None:
        self._episodes = None


class TMReleaseSubEnv(gym.Env):
    """Sub-env ``i`` of a :class:`TMReleaseVectorEnv` (``venv.envs[i]``), for clients that inspect sub-envs.

    A view, not an env of its own: the sub-envs are rows of one batch, so they cannot step or reset
    alone (``step``/``reset`` raise; step the vector env). The single-env attributes in ``SHARED`` are
    the vector env's, the same for every row and read-only here except ``render_mode`` (set it for all
    with ``venv.set_attr``); ``np_random`` and ``np_random_seed`` are row i's own; ``render()`` draws
    row i; any other attribute a client sets is kept on this row alone.
    """

    SHARED = frozenset({"config", "core", "body", "action_names", "observation_space", "action_space",
                        "render_mode", "metadata", "spec"})
    SETTABLE = frozenset({"render_mode"})

    def __init__(self, venv: TMReleaseVectorEnv, index: int):
        object.__setattr__(self, "_venv", venv)
        object.__setattr__(self, "_index", int(index))

    @classmethod
    def check_settable(cls, name: str) -> None:
        if name in cls.SHARED and name not in cls.SETTABLE:
            raise ValueError(f"{name!r} is shared by every sub-env of the batched TMReleaseVectorEnv and cannot be "
                             f"set after it is made; make a new env with the change (settable: {sorted(cls.SETTABLE)})")

    def __setattr__(self, name: str, value: Any) -> None:
        if name in self.SHARED:
            self.check_settable(name)
            raise ValueError(f"{name!r} is shared by all {self._venv.num_envs} sub-envs (rows of one batch); set it for "
                             f"all of them: venv.set_attr({name!r}, value)")
        if name == "np_random":
            if not isinstance(value, np.random.Generator):
                raise ValueError(f"np_random must be a numpy.random.Generator, got {type(value).__name__}")
            venv = self._venv
            venv.np_random_generators[self._index] = value
            venv._seeds[self._index] = -1  # as gym.Env's setter: a generator set directly has no seed
            return
        if name == "np_random_seed":
            raise ValueError("np_random_seed is read-only; reset the vector env with a seed instead")
        object.__setattr__(self, name, value)

    @property
    def index(self) -> int:
        return self._index

    @property
    def unwrapped(self) -> "TMReleaseSubEnv":
        return self

    @property
    def config(self) -> TMReleaseConfig:
        return self._venv.config

    @property
    def core(self) -> ReleaseCore:
        return self._venv.core

    @property
    def body(self):
        return self._venv.body

    @property
    def action_names(self) -> tuple[str, ...]:
        return self._venv.action_names

    @property
    def observation_space(self):
        return self._venv.single_observation_space

    @property
    def action_space(self):
        return self._venv.single_action_space

    @property
    def render_mode(self) -> str | None:
        return self._venv.render_mode

    @property
    def metadata(self) -> dict[str, Any]:
        return dict(TMReleaseEnv.metadata)

    @property
    def spec(self):
        """The single env's spec: the vector env's, without the vector arguments (None when it was made directly)."""
        spec = self._venv.spec
        if spec is None:
            return None
        kwargs = {k: v for k, v in spec.kwargs.items() if k not in ("num_envs", "vectorization_mode", "vector_kwargs",
                                                                     "autoreset_mode")}
        return dataclasses.replace(spec, kwargs=kwargs)

    @property
    def np_random(self) -> np.random.Generator:
        return self._venv.np_random_generators[self._index]

    @property
    def np_random_seed(self) -> int:
        return self._venv.np_random_seed[self._index]

    def decode(self, obs) -> dict[str, np.ndarray]:
        return _obs.decode(obs)

    def render(self):
        """Row i's picture in rgb_array mode (see :meth:`TMReleaseVectorEnv.render`)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        return self._venv.render_sub_env(self._index)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        raise RuntimeError(f"sub-env {self._index} is a row of a batched TMReleaseVectorEnv and cannot reset alone: "
                           f"reset the vector env (options={{'reset_mask': mask}} resets some sub-envs)")

    def step(self, action):
        raise RuntimeError(f"sub-env {self._index} is a row of a batched TMReleaseVectorEnv and cannot step alone: "
                           f"step the vector env with one action per sub-env")

    def close(self) -> None:
        """Nothing to free here: the vector env's close() closes every sub-env."""

    def __repr__(self) -> str:
        return f"<TMReleaseSubEnv {self._index} of {self._venv.num_envs}>"


def _row(ep: Episodes, i: int) -> Episodes:
    return _take_episodes(ep, np.array([i]))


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
