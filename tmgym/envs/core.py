"""The one batched core under every face of the environment.

:class:`ReleaseCore` turns N episodes (a site and a restitution each) and N actions into N
releases, runs them in one :func:`tmgym.sim.simulate_batch` call and turns the results into
rewards and info arrays. The single env is a batch of one; the Gymnasium VectorEnv and the SB3
VecEnv are batches of N; so the three can never disagree. Randomness comes only from the
per-episode generators passed in (one per sub-env), never from a global RNG.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from gymnasium import spaces

from ..bodies.base import Body, lat_lon_of
from ..bodies.geodesy import surface_distance
from ..config_types import real_array
from ..sim import BatchResult, simulate_batch
from . import observation as _obs
from .config import TMReleaseConfig
from .release import ActionScaling, check_actions, release_state
from .reward import INVALID, SETTLED, STATUS_NAMES, reward
from .site_pool import SitePool, SiteTable, build_site_pool, checked_layout, site_table

_MAX_NOISE_REDRAWS = 32
RESET_OPTION_KEYS = ("lat_deg", "lon_deg", "restitution")
#: The closed (or half-open, for restitution) range of each reset option.
_OPTION_RANGES = {"lat_deg": (-90.0, 90.0, "[-90, 90] deg"), "lon_deg": (-360.0, 360.0, "[-360, 360] deg"),
                  "restitution": (0.0, 1.0, "[0, 1)")}


def check_reset_options(options: Any, n: int) -> dict[str, np.ndarray]:
    """The reset options as (n,) float64 arrays, one value per sub-env (a number is used for all n).

    ``options`` may hold ``lat_deg`` and ``lon_deg`` (together: a custom site) and ``restitution``.
    Raises ValueError naming the option for an unknown key, a value that is not real numbers of
    shape () or (n,), a non-finite value or one out of its range.
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(f"reset options must be a dict with keys from {list(RESET_OPTION_KEYS)}, "
                         f"got {type(options).__name__}")
    unknown = [k for k in options if k not in RESET_OPTION_KEYS]
    if unknown:
        raise ValueError(f"reset options: unknown keys {sorted(map(str, unknown))}; allowed: {list(RESET_OPTION_KEYS)}")
    if ("lat_deg" in options) != ("lon_deg" in options):
        raise ValueError("reset options: give lat_deg and lon_deg together")
    out = {}
    for key in RESET_OPTION_KEYS:
        if key not in options:
            continue
        lo, hi, text = _OPTION_RANGES[key]
        shapes = f"a number or an array of shape ({n},)" + (" (one per sub-env)" if n > 1 else "")
        value = real_array(options[key], f"reset options: {key} must be {shapes} of real numbers in {text}")
        if value.shape not in ((), (n,)):
            raise ValueError(f"reset options: {key} must be {shapes}, got shape {value.shape}")
        if not np.all(np.isfinite(value)):
            raise ValueError(f"reset options: {key} must be finite, got {options[key]!r}")
        inside = (value >= lo) & ((value < hi) if key == "restitution" else (value <= hi))
        if not np.all(inside):
            raise ValueError(f"reset options: {key} must lie in {text}, got {options[key]!r}")
        out[key] = np.broadcast_to(value, (n,)).copy()
    return out


@functools.lru_cache(maxsize=8)
def _cached_body(spec_json: str) -> Body:
    """The body of a spec (a name, a body YAML path or a spec dict); files are found by tmgym.paths' lookup:
    the working directory, then the project root."""
    from ..bodies import load_body

    return load_body(json.loads(spec_json))


def make_body(spec: "str | dict[str, Any] | Body") -> Body:
    """The Body of a config's ``body`` entry: a name (``"nominal"``, ``"embedded_irregular"``, a file stem
    of configs/bodies), a body YAML or a spec dict for :func:`tmgym.bodies.load_body`, or a Body.
    Bodies built from the same spec are shared between environments."""
    if isinstance(spec, Body):
        return spec
    return _cached_body(json.dumps(spec, sort_keys=True))


@dataclass(frozen=True)
class Episodes:
    """The current episode of each sub-env: its site, observation features and restitution."""

    sites: SiteTable
    features: np.ndarray  # (N, 14) float64, restitution column unset
    restitution: np.ndarray  # (N,)

    def __len__(self) -> int:
        return len(self.sites)


@dataclass(frozen=True)
class StepOutcome:
    """What one batched step produced: rewards, info arrays, and the raw simulator results."""

    reward: np.ndarray  # (N,) float64
    info: dict[str, np.ndarray]
    result: BatchResult | None  # for the simulated (valid) releases only
    simulated: np.ndarray  # (N,) bool: rows of ``result`` in order


class ReleaseCore:
    """Sites, actions, releases, simulation and rewards for a batch of episodes under one config."""

    def __init__(self, config: TMReleaseConfig):
        self.config = config
        self.scaling = ActionScaling.from_config(config.release)
        k = len(self.scaling.free)
        if k == 0:
            raise ValueError("release: every parameter is pinned, so there is no action to take; "
                             "give at least one a [low, high] range")
        checked_layout(config)  # an empty split or box is refused before the body is built
        self.body = make_body(config.body)
        self.pool: SitePool = build_site_pool(self.body, config)
        self._pool_features = _obs.site_features(self.pool.table)
        _obs.check_in_bounds(self._pool_features[self.pool.active], "sites")
        self.observation_space = _obs.observation_space()
        self.action_space = spaces.Box(low=-1.0, high=1.0, shape=(k,), dtype=np.float32)
        n = config.noise
        self._noise_scale = np.array([n.position_std_m] * 3 + [n.velocity_std_mps] * 3)
        if n.distribution == "uniform":
            self._noise_scale *= np.sqrt(3.0)

    # --- episodes ---------------------------------------------------------------------------
    def new_episodes(self, rngs: Sequence[np.random.Generator], options: dict[str, Any] | None = None) -> Episodes:
        """Draw a site and a restitution for each generator (two uniforms each), then apply reset options."""
        n = len(rngs)
        values = check_reset_options(options, n)  # before any draw: a refused reset leaves the streams as they were
        u = np.empty((n, 2))
        for g, row in zip(rngs, u):
            _draw_into(row, g, "random")
        idx = self.pool.draw(u[:, 0])
        lo, hi = self.config.restitution
        e = lo + (hi - lo) * u[:, 1]
        sites = self.pool.table.take(idx)
        features = self._pool_features[idx]
        if values:
            sites, features, e = self._apply_options(values, sites, features, e)
        return Episodes(sites=sites, features=features, restitution=e)

    def _apply_options(self, values: dict[str, np.ndarray], sites: SiteTable, features: np.ndarray,
                       e: np.ndarray) -> tuple[SiteTable, np.ndarray, np.ndarray]:
        """The episodes' sites, features and restitutions with the checked reset options put in."""
        if "lat_deg" in values:
            custom = site_table(self.body, values["lat_deg"], values["lon_deg"])
            feats = _obs.site_features(custom)
            _obs.check_in_bounds(feats, "reset options")
            sites, features = custom, feats
        if "restitution" in values:
            e = values["restitution"]
        return sites, features, e

    def observe(self, episodes: Episodes) -> np.ndarray:
        return _obs.observe(episodes.features, episodes.restitution)

    # --- one batched step ---------------------------------------------------------------------
    def _draw_noise(self, rngs: Sequence[np.random.Generator], rows: np.ndarray | None = None) -> np.ndarray:
        """(len(rows), 6) dispersions, one draw of six per generator ``rngs[i]``, i in ``rows`` (None: all).

        See :func:`_draw_into` for how each row is filled.
        """
        gens = rngs if rows is None else [rngs[i] for i in rows]
        out = np.zeros((len(gens), 6))
        if not self.config.noise.enabled:
            return out
        if self.config.noise.distribution == "gaussian":
            for g, row in zip(gens, out):
                _draw_into(row, g, "standard_normal")
        else:
            for g, row in zip(gens, out):
                row[:] = g.uniform(-1.0, 1.0, 6)
        return out * self._noise_scale

    @staticmethod
    def _enu_to_body(v: np.ndarray, s: SiteTable) -> np.ndarray:
        return v[:, 0:1] * s.east + v[:, 1:2] * s.north + v[:, 2:3] * s.normal

    def _disperse(self, episodes: Episodes, pos0: np.ndarray, vel0: np.ndarray,
                  rngs: Sequence[np.random.Generator]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Dispersed release states (pos, vel), the noise (N, 6) and ``blocked`` (N,) bool.

        A commanded point inside the body is blocked; a dispersed point inside is drawn again from
        the same stream, up to ``_MAX_NOISE_REDRAWS`` times, then blocked. One surface evaluation
        covers the commanded and the dispersed points.
        """
        s = episodes.sites
        n = len(episodes)
        noise = self._draw_noise(rngs)
        pos = pos0 + self._enu_to_body(noise[:, :3], s)
        inside = self.body.surface_function(np.concatenate([pos0, pos])) <= 0.0
        blocked = inside[:n]
        bad = np.flatnonzero(~blocked & inside[n:])
        for _ in range(_MAX_NOISE_REDRAWS if self.config.noise.enabled else 0):
            if bad.size == 0:
                break
            noise[bad] = self._draw_noise(rngs, bad)
            pos[bad] = pos0[bad] + self._enu_to_body(noise[bad, :3], s.take(bad))
            bad = bad[self.body.surface_function(pos[bad]) <= 0.0]
        blocked[bad] = True
        vel = vel0 + self._enu_to_body(noise[:, 3:], s)
        return pos, vel, noise, blocked

    def step(self, episodes: Episodes, actions, rngs: Sequence[np.random.Generator],
             record_trajectory: bool = False) -> StepOutcome:
        """Release, simulate and score every episode; ``actions`` is (N, k)."""
        n = len(episodes)
        a, clipped, _ = check_actions(actions, len(self.scaling.free))
        if a.shape[0] != n:
            raise ValueError(f"action must have shape ({n}, {len(self.scaling.free)}), got {np.shape(actions)}")
        s = episodes.sites
        params = self.scaling.to_release(a)
        pos0, vel0 = release_state(params, s.point, s.normal, s.east, s.north)
        pos, vel, noise, blocked = self._disperse(episodes, pos0, vel0, rngs)
        valid = ~blocked

        result = None
        if valid.any():
            c = self.config
            result = simulate_batch(self.body, pos[valid], vel[valid], restitution=episodes.restitution[valid],
                                    friction=c.friction, scale_height=c.scale_height, max_time=c.max_time,
                                    record_trajectory=record_trajectory)
        sim = _SimColumns.of(result, valid)

        settled = sim.status == SETTLED
        rest = np.where(settled[:, None], sim.final_pos, np.nan)
        miss = np.full(n, np.nan)
        travel = np.full(n, np.nan)
        if settled.any():
            m = int(settled.sum())  # one call for both distances
            d = surface_distance(self.body, np.concatenate([rest[settled], sim.first_impact[settled]]),
                                 np.concatenate([s.point[settled], rest[settled]]))
            miss[settled], travel[settled] = d[:m], d[m:]
        lat, lon = _lat_lon(np.concatenate([sim.first_impact, rest]))
        rew, time_cost, miss_cost = reward(sim.status, sim.settling, miss, self.config.reward)

        info = {
            "status": STATUS_NAMES[sim.status],
            "status_code": sim.status,
            "settling_time_s": sim.settling,
            "miss_distance_m": miss,
            "first_impact_to_rest_m": travel,
            "n_impacts": sim.n_impacts,
            "first_impact_time_s": sim.first_time,
            "first_impact_point_m": sim.first_impact,
            "first_impact_lat_deg": lat[:n],
            "first_impact_lon_deg": lon[:n],
            "rest_point_m": rest,
            "rest_lat_deg": lat[n:],
            "rest_lon_deg": lon[n:],
            "final_position_m": sim.final_pos,
            "final_time_s": sim.final_time,
            "final_tangential_speed_mps": sim.tangential,
            "release_position_m": pos,
            "release_velocity_mps": vel,
            "position_noise_enu_m": noise[:, :3],
            "velocity_noise_enu_mps": noise[:, 3:],
            "offset_east_m": params[:, 0],
            "offset_north_m": params[:, 1],
            "altitude_m": params[:, 2],
            "speed_down_mps": params[:, 3],
            "velocity_east_mps": params[:, 4],
            "velocity_north_mps": params[:, 5],
            "action_clipped": clipped,
            "site_index": s.index.copy(),
            "site_lat_deg": s.lat_deg.copy(),
            "site_lon_deg": s.lon_deg.copy(),
            "site_point_m": s.point.copy(),
            "restitution": episodes.restitution.copy(),
            "time_cost": time_cost,
            "miss_cost": miss_cost,
        }
        return StepOutcome(reward=rew, info=info, result=result, simulated=valid)

    def reset_info(self, episodes: Episodes) -> dict[str, np.ndarray]:
        """The info of a reset: which site and restitution the new episodes got."""
        s = episodes.sites
        return {"site_index": s.index.copy(), "site_lat_deg": s.lat_deg.copy(), "site_lon_deg": s.lon_deg.copy(),
                "restitution": episodes.restitution.copy()}


@dataclass(frozen=True)
class _SimColumns:
    """The simulator's per-release outputs over all N rows (invalid releases: INVALID, NaN, 0 impacts)."""

    status: np.ndarray  # (N,) int64
    settling: np.ndarray
    n_impacts: np.ndarray  # (N,) int64
    first_impact: np.ndarray  # (N, 3)
    first_time: np.ndarray
    final_pos: np.ndarray  # (N, 3)
    final_time: np.ndarray
    tangential: np.ndarray

    @classmethod
    def of(cls, result: BatchResult | None, valid: np.ndarray) -> "_SimColumns":
        """Scatter ``result`` (one row per valid release, or None) into new (N, ...) arrays."""
        n = valid.shape[0]
        every = result is not None and len(result) == n

        def col(name: str, fill: float, dtype: type = np.float64, width: tuple[int, ...] = ()) -> np.ndarray:
            if every:  # a copy, so the info arrays never alias the BatchResult
                return np.array(getattr(result, name), dtype=dtype)
            out = np.full((n,) + width, fill, dtype=dtype)
            if result is not None:
                out[valid] = getattr(result, name)
            return out

        return cls(status=col("status_code", INVALID, np.int64), settling=col("settling_time", np.nan),
                   n_impacts=col("n_impacts", 0, np.int64), first_impact=col("first_impact", np.nan, width=(3,)),
                   first_time=col("first_impact_time", np.nan), final_pos=col("final_position", np.nan, width=(3,)),
                   final_time=col("final_time", np.nan), tangential=col("final_tangential_speed", np.nan))


def _draw_into(row: np.ndarray, g, method: str) -> None:
    """Fill ``row`` with ``g.<method>(row.size)``: for a numpy Generator through ``out=`` (the same values from the
    same stream, without a new array); a stand-in with the Generator's methods (the agents' oracle replays
    recorded draws) is called as it records them."""
    if isinstance(g, np.random.Generator):
        getattr(g, method)(out=row)
    else:
        row[:] = getattr(g, method)(row.size)


def _lat_lon(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Latitude and longitude (deg) of (M, 3) points; NaN for rows that are not finite or are the origin."""
    ok = np.isfinite(points).all(axis=1) & points.any(axis=1)
    if ok.all():
        return lat_lon_of(points)
    lat = np.full(points.shape[0], np.nan)
    lon = np.full(points.shape[0], np.nan)
    if ok.any():
        lat[ok], lon[ok] = lat_lon_of(points[ok])
    return lat, lon
