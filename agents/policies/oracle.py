"""A numerical optimum per site: the release that minimises the expected cost of the environment.

For the site and restitution in each observation, CMA-ES (the ``cma`` package) searches the
action box [-1, 1]^k for the least mean cost (the environment's reward, negated) over a fixed
sample of dispersed releases; with a single free parameter a bounded Brent search does the same.
Every candidate is scored on the *same* sample (common random numbers: release j always draws its
noise from the generator seeded ``seed + j``), so differences between candidates carry no
sampling noise of their own, and one generation of candidates is one ``simulate_batch`` call
through the environment's own batched core. The search starts at the analytic optimum. Results
are cached by (site, restitution), in memory and optionally in a JSON file, so a site is
optimised once however many episodes ask for it.

The optimum is that of the sample (``samples`` releases): evaluate it on fresh seeds, as
:func:`agents.evaluation.run_site_episodes` does, for an unbiased cost.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from tqdm.auto import tqdm

from tmgym.bodies.base import lat_lon_of
from tmgym.config_types import integer_number, real_number
from tmgym.envs.config import RELEASE_DIMENSIONS
from tmgym.envs.core import ReleaseCore
from tmgym.envs.observation import decode

from .analytic import AnalyticPolicy
from .base import ReleasePolicy, check_observations


@dataclass(frozen=True)
class OracleSettings:
    """Budget of the per-site search (each generation simulates population x samples releases)."""

    samples: int = 128  # Monte Carlo releases per cost estimate (common random numbers)
    population: int = 12  # CMA-ES candidates per generation
    iterations: int = 30  # CMA-ES generations (or Brent evaluations / population for one parameter)
    initial_std: float = 0.3  # CMA-ES initial step size (action units, range [-1, 1])
    tolerance: float = 1e-4  # stop once the search has narrowed to this (action units)
    seed: int = 2_000_000_000  # seed of the sample and of CMA-ES (far from evaluation seeds)

    def __post_init__(self) -> None:
        for f in fields(self):  # type first: "10" or True would otherwise compare, or pass, as numbers
            value = getattr(self, f.name)
            check = integer_number if f.type in ("int", int) else real_number
            try:
                object.__setattr__(self, f.name, check(value, f"oracle setting {f.name}"))
            except ValueError:
                kind = "an integer" if check is integer_number else "a real number"
                raise ValueError(f"oracle setting {f.name} must be {kind}, got {value!r} "
                                 f"({type(value).__name__})") from None
        if not all(math.isfinite(getattr(self, n)) for n in ("initial_std", "tolerance")):
            raise ValueError(f"oracle settings initial_std and tolerance must be finite, got "
                             f"{self.initial_std!r} and {self.tolerance!r}")
        rules = {"samples": (self.samples >= 1, ">= 1"), "population": (self.population >= 4, ">= 4"),
                 "iterations": (self.iterations >= 1, ">= 1"), "initial_std": (self.initial_std > 0.0, "> 0"),
                 "tolerance": (self.tolerance > 0.0, "> 0"), "seed": (0 <= self.seed < 2**32 - self.samples,
                                                                         "in [0, 2**32 - samples)")}
        for name, (ok, allowed) in rules.items():
            if not ok:
                raise ValueError(f"oracle setting {name} must be {allowed}, got {getattr(self, name)!r}")


@dataclass
class OracleSolution:
    """The best action found for one (site, restitution) and how the search went."""

    lat_deg: float
    lon_deg: float
    restitution: float
    action: list[float]
    release: dict[str, float]
    sample_cost: float  # mean cost of the action on the search sample (optimistically biased)
    start_cost: float  # mean cost of the analytic start on the same sample
    generations: int  # CMA-ES generations (0 for the one-parameter Brent search)
    simulated: int  # releases simulated by the search
    history: list[float] = field(default_factory=list)  # best sample cost after each generation


class _Replay:
    """Stands in for ``gymnasium.utils.seeding.np_random(seed)[0]`` by replaying draws recorded from it.

    Creating thousands of generators per CMA-ES generation costs as much as a third of the search;
    the draws the environment's core makes per episode (two uniforms for the episode, then the
    noise) are recorded once per seed and handed out again. Should a call differ from the
    record, the generator is rebuilt from the seed and fast-forwarded, so the stream is always
    exactly the real one.
    """

    __slots__ = ("_seed", "_log", "_pos", "_live")

    def __init__(self, seed: int, log: list):
        self._seed, self._log, self._pos, self._live = seed, log, 0, None

    def _draw(self, name: str, *args: Any) -> Any:
        if self._live is None:
            if self._pos < len(self._log) and self._log[self._pos][0] == (name, args):
                self._pos += 1
                return self._log[self._pos - 1][1].copy()
            self._live = seeding.np_random(self._seed)[0]
            for (n, a), _ in self._log[: self._pos]:
                getattr(self._live, n)(*a)
        return getattr(self._live, name)(*args)

    def random(self, *args: Any) -> Any:
        return self._draw("random", *args)

    def standard_normal(self, *args: Any) -> Any:
        return self._draw("standard_normal", *args)

    def uniform(self, *args: Any) -> Any:
        return self._draw("uniform", *args)


def _record(seed: int, distribution: str) -> list:
    g = seeding.np_random(int(seed))[0]
    calls = [("random", (2,))]
    if distribution == "gaussian":
        calls.append(("standard_normal", (6,)))
    elif distribution == "uniform":
        calls.append(("uniform", (-1.0, 1.0, 6)))
    return [((n, a), np.asarray(getattr(g, n)(*a))) for n, a in calls]


class CommonNumbers:
    """The M seeded episode generators of a search, replayable any number of times."""

    def __init__(self, seeds: np.ndarray, distribution: str):
        self.seeds = np.asarray(seeds, dtype=np.int64)
        self._logs = [_record(int(s), distribution) for s in self.seeds]

    def generators(self, copies: int) -> list[_Replay]:
        return [_Replay(int(s), log) for _ in range(copies) for s, log in zip(self.seeds, self._logs)]


def sample_costs(core: ReleaseCore, lat_deg: float, lon_deg: float, restitution: float, actions: np.ndarray,
                 seeds: "np.ndarray | CommonNumbers") -> np.ndarray:
    """(P, M) costs of P actions (P, k), each on the M releases seeded ``seeds`` (common random numbers):
    release j of every action is exactly the environment's episode seeded ``seeds[j]``."""
    crn = seeds if isinstance(seeds, CommonNumbers) else CommonNumbers(seeds, core.config.noise.distribution)
    p, m = actions.shape[0], crn.seeds.shape[0]
    rngs = crn.generators(p)
    episodes = core.new_episodes(rngs, {"lat_deg": lat_deg, "lon_deg": lon_deg, "restitution": restitution})
    outcome = core.step(episodes, np.repeat(actions, m, axis=0), rngs)
    return -outcome.reward.reshape(p, m)


def _brent(cost, start: float, s: OracleSettings) -> tuple[np.ndarray, int]:
    from scipy.optimize import minimize_scalar

    res = minimize_scalar(lambda a: float(cost(np.array([[a]]))[0]), bounds=(-1.0, 1.0), method="bounded",
                          options={"xatol": s.tolerance, "maxiter": s.iterations * s.population})
    return np.array([res.x]), int(res.nfev)


def _cma(cost, start: np.ndarray, s: OracleSettings, history: list[float]) -> tuple[np.ndarray, int]:
    import cma

    es = cma.CMAEvolutionStrategy(start, s.initial_std, {
        "bounds": [-1.0, 1.0], "popsize": s.population, "maxiter": s.iterations, "seed": s.seed % 2**31 + 1,
        "tolx": s.tolerance, "verbose": -9})
    n = 0
    while not es.stop():
        cand = np.asarray(es.ask())
        f = cost(cand)
        n += cand.shape[0]
        es.tell(list(cand), list(f))
        history.append(float(es.result.fbest))
    return np.asarray(es.result.xfavorite, dtype=float), n


def optimise_site(core: ReleaseCore, lat_deg: float, lon_deg: float, restitution: float, start: np.ndarray,
                  settings: OracleSettings) -> OracleSolution:
    """Minimise the sample-mean cost at one site from ``start`` (k,) (see the module docstring)."""
    s = settings
    crn = CommonNumbers(s.seed + np.arange(s.samples), core.config.noise.distribution)

    def cost(actions: np.ndarray) -> np.ndarray:
        return sample_costs(core, lat_deg, lon_deg, restitution, np.clip(actions, -1.0, 1.0), crn).mean(axis=1)

    start = np.clip(np.asarray(start, dtype=float), -1.0, 1.0)
    history: list[float] = []
    if start.shape[0] == 1:
        best, n = _brent(cost, float(start[0]), s)
    else:
        best, n = _cma(cost, start, s, history)
    best = np.clip(best, -1.0, 1.0)
    final_cost, start_cost = cost(np.vstack([best, start]))
    params = core.scaling.to_release(best[None, :])[0]
    return OracleSolution(lat_deg=lat_deg, lon_deg=lon_deg, restitution=restitution,
                          action=[float(x) for x in best],
                          release={d: float(v) for d, v in zip(RELEASE_DIMENSIONS, params)},
                          sample_cost=float(final_cost), start_cost=float(start_cost),
                          generations=len(history), simulated=(n + 2) * s.samples, history=history)


def _config_fingerprint(core: ReleaseCore, settings: OracleSettings) -> str:
    try:
        text = core.config.model_dump_json()
    except Exception:  # a Body object in the config: fall back to its repr
        text = repr(core.config)
    return hashlib.sha256((text + json.dumps(asdict(settings), sort_keys=True)).encode()).hexdigest()[:16]


class OraclePolicy(ReleasePolicy):
    """Per-site CMA-ES optimum of the expected cost (see the module docstring)."""

    name = "oracle"

    def __init__(self, env_config: Any = None, settings: OracleSettings | None = None,
                 cache_path: str | os.PathLike | None = None, progress: bool = True):
        super().__init__(env_config)
        self.settings = settings or OracleSettings()
        self.core = ReleaseCore(self.env_config)
        self._start = AnalyticPolicy(self.env_config)
        self.cache_path = Path(cache_path) if cache_path is not None else None
        self.progress = progress
        self._fingerprint = _config_fingerprint(self.core, self.settings)
        self.solutions: dict[tuple[float, float, float], OracleSolution] = {}
        self._load_cache()

    @property
    def fingerprint(self) -> str:
        """Hash of the environment config and search settings (what the evaluation cache keys on)."""
        return f"oracle-{self._fingerprint}"

    @staticmethod
    def site_key(observations: np.ndarray) -> np.ndarray:
        """(N, 3) rounded (lat_deg, lon_deg, restitution) of each observation: the cache key."""
        d = decode(observations)
        lat, lon = lat_lon_of(d["site_direction"])
        return np.stack([np.round(np.atleast_1d(lat), 4), np.round(np.atleast_1d(lon), 4),
                         np.round(d["restitution"], 6)], axis=1)

    def solve(self, lat_deg: float, lon_deg: float, restitution: float) -> OracleSolution:
        """The (cached) optimum for one site and restitution."""
        key = (float(lat_deg), float(lon_deg), float(restitution))
        if key not in self.solutions:
            feats = self.core.new_episodes([np.random.default_rng(0)],
                                           {"lat_deg": key[0], "lon_deg": key[1], "restitution": key[2]})
            start = self._start.act(self.core.observe(feats))[0]
            self.solutions[key] = optimise_site(self.core, *key, start=start, settings=self.settings)
            self._save_cache()
        return self.solutions[key]

    def act(self, observations: np.ndarray) -> np.ndarray:
        obs = check_observations(observations)
        keys = self.site_key(obs)
        unique, inverse = np.unique(keys, axis=0, return_inverse=True)
        todo = [tuple(map(float, u)) for u in unique if tuple(map(float, u)) not in self.solutions]
        for key in tqdm(todo, desc="oracle sites", disable=not self.progress or len(todo) < 2, leave=False):
            self.solve(*key)
        table = np.array([self.solutions[tuple(map(float, u))].action for u in unique])
        return table[np.asarray(inverse).reshape(-1)]

    # --- persistent cache ------------------------------------------------------------------
    def _load_cache(self) -> None:
        if self.cache_path is None or not self.cache_path.exists():
            return
        data = json.loads(self.cache_path.read_text())
        for row in data.get(self._fingerprint, []):
            sol = OracleSolution(**row)
            self.solutions[(sol.lat_deg, sol.lon_deg, sol.restitution)] = sol

    def _save_cache(self) -> None:
        if self.cache_path is None:
            return
        data = json.loads(self.cache_path.read_text()) if self.cache_path.exists() else {}
        data[self._fingerprint] = [asdict(s) for s in self.solutions.values()]
        self.cache_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.cache_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data, indent=1))
        tmp.replace(self.cache_path)
