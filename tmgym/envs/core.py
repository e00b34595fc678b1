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
from typing import Any, Sequence

import numpy as np
from gymnasium import spaces

from ..bodies.base import Body, lat_lon_of
from ..bodies.geodesy import surface_distance
from ..sim import BatchResult, simulate_batch
from . import observation as _obs
from .config import TMReleaseConfig, resolve_path
from .release import ActionScaling, check_actions, release_state
from .reward import INVALID, SETTLED, STATUS_NAMES, reward
from .site_pool import SitePool, SiteTable, build_site_pool, site_table

_MAX_NOISE_REDRAWS = 32
RESET_OPTION_KEYS = ("lat_deg", "lon_deg", "restitution")


@functools.lru_cache(maxsize=8)
def _cached_body(spec_json: str) -> Body:
    from ..bodies import load_body

    spec = json.loads(spec_json)
    if isinstance(spec, str):  # a name ("nominal", "castalia", ...) or a body YAML path
        return load_body(str(resolve_path(spec)) if spec.endswith((".yaml", ".yml")) else spec)
    if isinstance(spec.get("path"), str):  # a shape file, from the working directory or the project root
        spec = {**spec, "path": str(resolve_path(spec["path"]))}
    return load_body(spec)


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
        self.body = make_body(config.body)
        self.pool: SitePool = build_site_pool(self.body, config)
        self.scaling = ActionScaling.from_config(config.release)
        self._pool_features = _obs.site_features(self.pool.table)
        _obs.check_in_bounds(self._pool_features[self.pool.active], "sites")
        self.observation_space = _obs.observation_space()
        k = len(self.scaling.free)
        if k == 0:
            raise ValueError("release: every parameter is pinned, so there is no action to take; "
                             "give at least one a [low, high] range")
        self.action_space = spaces.Box(low=-1.0, high=1.0, shape=(k,), dtype=np.float32)
        n = config.noise
        self._noise_scale = np.array([n.position_std_m] * 3 + [n.velocity_std_mps] * 3)
        if n.distribution == "uniform":
            self._noise_scale *= np.sqrt(3.0)

    # --- episodes ---------------------------------------------------------------------------
    def new_episodes(self, rngs: Sequence[np.random.Generator], options: dict[str, Any] | None = None) -> Episodes:
        """Draw a site and a restitution for each generator (two uniforms each), then apply reset options."""
        n = len(rngs)
        u = np.empty((n, 2))
        for i, g in enumerate(rngs):
            u[i] = g.random(2)
        idx = self.pool.draw(u[:, 0])
        lo, hi = self.config.restitution
        e = lo + (hi - lo) * u[:, 1]
        sites = self.pool.table.take(idx)
        features = self._pool_features[idx]
        if options:
            sites, features, e = self._apply_options(options, n, sites, features, e)
        return Episodes(sites=sites, features=features, restitution=e)

    def _apply_options(self, options: dict[str, Any], n: int, sites: SiteTable, features: np.ndarray,
                       e: np.ndarray) -> tuple[SiteTable, np.ndarray, np.ndarray]:
        unknown = set(options) - set(RESET_OPTION_KEYS)
        if unknown:
            raise ValueError(f"reset options: unknown keys {sorted(unknown)}; allowed: {list(RESET_OPTION_KEYS)}")
        if ("lat_deg" in options) != ("lon_deg" in options):
            raise ValueError("reset options: give lat_deg and lon_deg together")
        if "lat_deg" in options:
            lat = np.broadcast_to(np.asarray(options["lat_deg"], dtype=float), (n,))
            lon = np.broadcast_to(np.asarray(options["lon_deg"], dtype=float), (n,))
            custom = site_table(self.body, lat, lon)
            feats = _obs.site_features(custom)
            _obs.check_in_bounds(feats, "reset options")
            sites, features = custom, feats
        if "restitution" in options:
            r = np.broadcast_to(np.asarray(options["restitution"], dtype=float), (n,)).copy()
            if not np.all((r >= 0.0) & (r < 1.0)):
                raise ValueError(f"reset options: restitution must lie in [0, 1), got {options['restitution']!r}")
            e = r
        return sites, features, e

    def observe(self, episodes: Episodes) -> np.ndarray:
        return _obs.observe(episodes.features, episodes.restitution)

    # --- one batched step ---------------------------------------------------------------------
    def _draw_noise(self, rngs: Sequence[np.random.Generator], rows) -> np.ndarray:
        out = np.zeros((len(rows), 6))
        if not self.config.noise.enabled:
            return out
        gaussian = self.config.noise.distribution == "gaussian"
        for j, i in enumerate(rows):
            out[j] = rngs[i].standard_normal(6) if gaussian else rngs[i].uniform(-1.0, 1.0, 6)
        return out * self._noise_scale

    @staticmethod
    def _enu_to_body(v: np.ndarray, s: SiteTable) -> np.ndarray:
        return v[:, 0:1] * s.east + v[:, 1:2] * s.north + v[:, 2:3] * s.normal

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

        # which commanded points, and which dispersed ones, lie inside the body (one evaluation)
        rows = np.arange(n)
        noise = self._draw_noise(rngs, rows)
        pos = pos0 + self._enu_to_body(noise[:, :3], s)
        inside = self.body.surface_function(np.concatenate([pos0, pos])) <= 0.0
        blocked = inside[:n]
        bad = np.flatnonzero(~blocked & inside[n:])
        for _ in range(_MAX_NOISE_REDRAWS if self.config.noise.enabled else 0):
            if bad.size == 0:
                break  # a dispersed point inside the body is drawn again, from the same stream
            noise[bad] = self._draw_noise(rngs, bad)
            pos[bad] = pos0[bad] + self._enu_to_body(noise[bad, :3], s.take(bad))
            bad = bad[self.body.surface_function(pos[bad]) <= 0.0]
        blocked[bad] = True
        vel = vel0 + self._enu_to_body(noise[:, 3:], s)
        valid = ~blocked

        status = np.full(n, INVALID, dtype=np.int64)
        settling = np.full(n, np.nan)
        n_impacts = np.zeros(n, dtype=np.int64)
        first_impact = np.full((n, 3), np.nan)
        first_time = np.full(n, np.nan)
        final_pos = np.full((n, 3), np.nan)
        final_time = np.full(n, np.nan)
        tangential = np.full(n, np.nan)
        result = None
        if valid.any():
            c = self.config
            result = simulate_batch(self.body, pos[valid], vel[valid], restitution=episodes.restitution[valid],
                                    friction=c.friction, scale_height=c.scale_height, max_time=c.max_time,
                                    record_trajectory=record_trajectory)
            status[valid] = result.status_code
            settling[valid] = result.settling_time
            n_impacts[valid] = result.n_impacts
            first_impact[valid] = result.first_impact
            first_time[valid] = result.first_impact_time
            final_pos[valid] = result.final_position
            final_time[valid] = result.final_time
            tangential[valid] = result.final_tangential_speed

        settled = status == SETTLED
        rest = np.where(settled[:, None], final_pos, np.nan)
        miss = np.full(n, np.nan)
        travel = np.full(n, np.nan)
        if settled.any():
            m = int(settled.sum())  # one call for both distances
            d = surface_distance(self.body, np.concatenate([rest[settled], first_impact[settled]]),
                                 np.concatenate([s.point[settled], rest[settled]]))
            miss[settled], travel[settled] = d[:m], d[m:]
        lat, lon = _lat_lon(np.concatenate([first_impact, rest]))
        fi_lat, fi_lon, rest_lat, rest_lon = lat[:n], lon[:n], lat[n:], lon[n:]
        rew, time_cost, miss_cost = reward(status, settling, miss, self.config.reward)

        info = {
            "status": STATUS_NAMES[status],
            "status_code": status,
            "settling_time_s": settling,
            "miss_distance_m": miss,
            "first_impact_to_rest_m": travel,
            "n_impacts": n_impacts,
            "first_impact_time_s": first_time,
            "first_impact_point_m": first_impact,
            "first_impact_lat_deg": fi_lat,
            "first_impact_lon_deg": fi_lon,
            "rest_point_m": rest,
            "rest_lat_deg": rest_lat,
            "rest_lon_deg": rest_lon,
            "final_position_m": final_pos,
            "final_time_s": final_time,
            "final_tangential_speed_mps": tangential,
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


def _lat_lon(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lat = np.full(points.shape[0], np.nan)
    lon = np.full(points.shape[0], np.nan)
    ok = np.all(np.isfinite(points), axis=1) & np.any(points != 0.0, axis=1)
    if ok.any():
        la, lo = lat_lon_of(points[ok])
        lat[ok], lon[ok] = la, lo
    return lat, lon
