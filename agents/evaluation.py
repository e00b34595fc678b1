"""Evaluate any policy at one site: N seeded Monte Carlo releases in one batch, and their statistics.

:func:`run_site_episodes` is the reusable unit (campaign runners call it per site): episode i is
exactly ``TMReleaseEnv(config).reset(seed=seed + i, options={lat_deg, lon_deg, restitution})``
followed by the policy's action, so the same seed gives every policy the same release noise
(common random numbers: policies compare pairwise). All N episodes run in one
:class:`~tmgym.envs.vector.TMReleaseVectorEnv` step, i.e. one ``simulate_batch`` call.
:func:`summarise` turns the rows of one (policy, site, restitution) into the per-site statistics.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from gymnasium.vector import AutoresetMode

from tmgym.envs.vector import TMReleaseVectorEnv

from .policies.base import Policy, as_env_config

#: Columns of :func:`summarise`, in order (SI units: s, m).
SUMMARY_COLUMNS = ("policy", "lat", "lon", "restitution", "episodes", "mean_cost", "sem_cost",
                   "mean_settling_time", "median_settling_time", "p95_settling_time", "mean_miss",
                   "cep90_miss", "escape_rate", "timeout_rate", "budget_rate", "invalid_rate", "settled_rate",
                   "mean_travel_from_first_impact", "mean_time_cost", "mean_miss_cost",
                   "offset_east_m", "offset_north_m", "altitude_m", "speed_down_mps",
                   "velocity_east_mps", "velocity_north_mps")

_COMMANDED = ("offset_east_m", "offset_north_m", "altitude_m", "speed_down_mps", "velocity_east_mps",
              "velocity_north_mps")


def _check_site(lat_deg: float, lon_deg: float, restitution: float, episodes: int, seed: int) -> None:
    def bad(name: str, value: Any, allowed: str) -> ValueError:
        return ValueError(f"{name} must be {allowed}, got {value!r}")

    if not (isinstance(lat_deg, (int, float, np.number)) and math.isfinite(lat_deg) and -90 <= lat_deg <= 90):
        raise bad("lat_deg", lat_deg, "a number in [-90, 90] deg")
    if not (isinstance(lon_deg, (int, float, np.number)) and math.isfinite(lon_deg) and -360 <= lon_deg <= 360):
        raise bad("lon_deg", lon_deg, "a number in [-360, 360] deg")
    if not (isinstance(restitution, (int, float, np.number)) and 0.0 <= restitution < 1.0):
        raise bad("restitution", restitution, "a number in [0, 1)")
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise bad("episodes", episodes, "an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise bad("seed", seed, "an integer >= 0")


def run_site_episodes(policy: Policy, env_config: Any, lat_deg: float, lon_deg: float, restitution: float,
                      episodes: int, seed: int) -> pd.DataFrame:
    """One row per episode of ``policy`` at one site (see the module docstring).

    Columns: policy, lat, lon, restitution, episode, seed, cost (= -reward), reward, settling_time
    (s; NaN unless settled), miss_distance (m, along the surface to the target), travel_from_first_impact
    (m), status, n_impacts, first_impact_lat/lon, rest_lat/lon (deg), first_impact_east_m/north_m and
    rest_east_m/north_m (displacement from the target along the site's east/north axes), time_cost, miss_cost, the
    commanded release (offset_east_m, offset_north_m, altitude_m, speed_down_mps, velocity_east_mps,
    velocity_north_mps) and the release after noise (the same names prefixed ``release_``).
    """
    _check_site(lat_deg, lon_deg, restitution, episodes, seed)
    config = as_env_config(env_config)
    venv = TMReleaseVectorEnv(num_envs=int(episodes), config=config, autoreset_mode=AutoresetMode.NEXT_STEP)
    options = {"lat_deg": float(lat_deg), "lon_deg": float(lon_deg), "restitution": float(restitution)}
    obs, _ = venv.reset(seed=int(seed), options=options)
    actions = np.asarray(policy.act(obs), dtype=np.float64)
    expected = (int(episodes),) + venv.single_action_space.shape
    if actions.shape != expected or not np.all(np.isfinite(actions)):
        raise ValueError(f"policy {getattr(policy, 'name', policy)!r} returned actions of shape {actions.shape} "
                         f"(finite: {bool(np.all(np.isfinite(actions)))}); the environment needs finite {expected}")
    _, reward, _, _, info = venv.step(actions)
    sites = venv.last_outcome[0].sites
    venv.close()
    n = int(episodes)
    pos_noise, vel_noise = info["position_noise_enu_m"], info["velocity_noise_enu_mps"]
    data: dict[str, Any] = {
        "policy": [policy.name] * n,
        "lat": np.full(n, float(lat_deg)),
        "lon": np.full(n, float(lon_deg)),
        "restitution": np.full(n, float(restitution)),
        "episode": np.arange(n),
        "seed": int(seed) + np.arange(n),
        "cost": -reward.astype(np.float64),
        "reward": reward.astype(np.float64),
        "settling_time": info["settling_time_s"],
        "miss_distance": info["miss_distance_m"],
        "travel_from_first_impact": info["first_impact_to_rest_m"],
        "status": info["status"].astype(str),
        "n_impacts": info["n_impacts"],
        "first_impact_lat": info["first_impact_lat_deg"],
        "first_impact_lon": info["first_impact_lon_deg"],
        "rest_lat": info["rest_lat_deg"],
        "rest_lon": info["rest_lon_deg"],
        "time_cost": info["time_cost"],
        "miss_cost": info["miss_cost"],
    }
    for where, key in (("first_impact", "first_impact_point_m"), ("rest", "rest_point_m")):
        d = info[key] - sites.point  # displacement from the target, on the site's tangent plane
        data[f"{where}_east_m"] = np.einsum("ij,ij->i", d, sites.east)
        data[f"{where}_north_m"] = np.einsum("ij,ij->i", d, sites.north)
    for name in _COMMANDED:
        data[name] = info[name]
    data["release_offset_east_m"] = info["offset_east_m"] + pos_noise[:, 0]
    data["release_offset_north_m"] = info["offset_north_m"] + pos_noise[:, 1]
    data["release_altitude_m"] = info["altitude_m"] + pos_noise[:, 2]
    data["release_speed_down_mps"] = info["speed_down_mps"] - vel_noise[:, 2]
    data["release_velocity_east_mps"] = info["velocity_east_mps"] + vel_noise[:, 0]
    data["release_velocity_north_mps"] = info["velocity_north_mps"] + vel_noise[:, 1]
    return pd.DataFrame(data)


def _nan_stat(values: np.ndarray, fn) -> float:
    return float(fn(values)) if values.size else float("nan")


def summarise(df: pd.DataFrame) -> pd.Series:
    """Per-site statistics of the episodes of one (policy, site, restitution): the SUMMARY_COLUMNS.

    Settling-time statistics are over the settled episodes (s); ``cep90_miss`` is the 90th
    percentile of the miss (m), escapes/time-outs/invalid releases counting as infinitely far
    (NaN if more than 10% did not settle); ``sem_cost`` is the standard error of the mean cost.
    """
    if df.empty:
        raise ValueError("summarise: no episodes")
    keys = df[["policy", "lat", "lon", "restitution"]].drop_duplicates()
    if len(keys) != 1:
        raise ValueError(f"summarise: expected the episodes of one (policy, lat, lon, restitution), got {len(keys)}; "
                         "group first, e.g. df.groupby(['policy', 'lat', 'lon', 'restitution']).apply(summarise)")
    n = len(df)
    cost = df["cost"].to_numpy(dtype=float)
    settled = (df["status"] == "settled").to_numpy()
    t = df["settling_time"].to_numpy(dtype=float)[settled]
    miss = np.where(settled, df["miss_distance"].to_numpy(dtype=float), np.inf)
    with np.errstate(invalid="ignore"):  # inf (unsettled) entries: the percentile may be inf or nan
        p90 = float(np.percentile(miss, 90))
    cep90 = p90 if math.isfinite(p90) else float("nan")
    row = {
        "policy": keys["policy"].iloc[0], "lat": float(keys["lat"].iloc[0]), "lon": float(keys["lon"].iloc[0]),
        "restitution": float(keys["restitution"].iloc[0]), "episodes": n,
        "mean_cost": float(cost.mean()),
        "sem_cost": float(cost.std(ddof=1) / math.sqrt(n)) if n > 1 else float("nan"),
        "mean_settling_time": _nan_stat(t, np.mean),
        "median_settling_time": _nan_stat(t, np.median),
        "p95_settling_time": _nan_stat(t, lambda x: np.percentile(x, 95)),
        "mean_miss": _nan_stat(miss[settled], np.mean),
        "cep90_miss": cep90,
        "escape_rate": float((df["status"] == "escaped").mean()),
        "timeout_rate": float((df["status"] == "timeout").mean()),
        "budget_rate": float((df["status"] == "budget").mean()),
        "invalid_rate": float((df["status"] == "invalid").mean()),
        "settled_rate": float(settled.mean()),
        "mean_travel_from_first_impact": _nan_stat(df["travel_from_first_impact"].to_numpy(dtype=float)[settled],
                                                   np.mean),
        "mean_time_cost": float(df["time_cost"].mean()),
        "mean_miss_cost": float(df["miss_cost"].mean()),
    }
    for name in _COMMANDED:
        row[name] = float(df[name].mean())
    return pd.Series(row, index=list(SUMMARY_COLUMNS))


def summarise_all(df: pd.DataFrame) -> pd.DataFrame:
    """One :func:`summarise` row per (policy, lat, lon, restitution), in order of first appearance."""
    groups = df.groupby(["policy", "lat", "lon", "restitution"], sort=False)
    return pd.DataFrame([summarise(g) for _, g in groups]).reset_index(drop=True)


def heldout_sites(env_config: Any, n: int) -> list[tuple[float, float]]:
    """``n`` well-spread sites of the config's held-out split (never trained on), deterministic.

    Farthest-point sampling over the held-out pool's directions, starting from its first site,
    so the sites cover the body rather than cluster. Raises ValueError if the split has fewer.
    """
    from tmgym.envs.core import ReleaseCore

    config = as_env_config(env_config)
    core = ReleaseCore(config.model_copy(update={"split": "all"}) if config.split != "all" else config)
    held = core.pool.heldout
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= len(held):
        raise ValueError(f"n must be an integer in [1, {len(held)}] (the held-out sites of this config), got {n!r}")
    t = core.pool.table.take(held)
    u = t.point / t.radius[:, None]
    chosen = [0]
    dist = 1.0 - u @ u[0]
    for _ in range(n - 1):
        j = int(np.argmax(dist))
        chosen.append(j)
        dist = np.minimum(dist, 1.0 - u @ u[j])
    return [(float(t.lat_deg[j]), float(t.lon_deg[j])) for j in chosen]
