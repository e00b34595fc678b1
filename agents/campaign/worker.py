"""What runs inside a worker: one chunk -> one Arrow table of episodes.

A :class:`CampaignContext` (the validated spec and the body, built once by the driver and shipped
to every worker: through Ray's object store, or a process pool's initializer) is all a worker
needs. Policies are made once per worker process and reused for every chunk it runs. The unit of
work inside a chunk is :func:`agents.evaluation.run_site_episodes`, i.e. one ``simulate_batch``
call over the chunk's releases.

The oracle optimises each (site, restitution) once per worker process that meets it: give oracle
campaigns ``chunk_size >= releases_per_site`` (one block per site), or each block's worker repeats
the search (same result, wasted time).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import pandas as pd
import pyarrow as pa

from tmgym.bodies.base import Body

from .chunks import Chunk
from .spec import CampaignSpec, body_spec_dict

#: Columns of run_site_episodes that the dataset keeps in its partition path instead.
_PARTITION_COLUMNS = ("policy",)


@dataclass(frozen=True)
class CampaignContext:
    """The spec and the body: everything a worker needs to run any chunk of the campaign."""

    spec: CampaignSpec
    body: Body
    threads_per_worker: int = 1

    @property
    def key(self) -> str:
        return self.spec.result_hash


def build_body(spec: CampaignSpec, field: str | None = None) -> Body:
    """The campaign's body, built as ``tmgym.bodies.load_body`` builds it (a polyhedron's precomputed field
    is built or read from the disk cache here). ``field`` overrides the gravity evaluation of an irregular
    body ("direct" for geometry only: nothing to precompute)."""
    from tmgym.bodies.registry import parse_body_spec

    data, base_dir = body_spec_dict(spec.body)
    if field is not None and data.get("kind") in ("polyhedron", "embedded_irregular"):
        data = {**data, "field": field}
    return parse_body_spec(data).build(base_dir)


def make_policy_for(spec: CampaignSpec, name: str, env_config: Any):
    """The campaign policy ``name`` (agents.policies.make_policy) for ``env_config``."""
    from agents.policies import make_policy

    p = spec.policy(name)
    kwargs: dict[str, Any] = {"name": p.name}
    if p.spec == "oracle":
        kwargs["oracle_settings"] = spec.oracle_settings()
    policy = make_policy(p.resolved_spec, env_config, **kwargs)
    if hasattr(policy, "progress"):
        policy.progress = False  # one bar per campaign, in the driver
    return policy


class _ProcessCache:
    """What a worker process keeps between chunks of one campaign: the context (its body with the compiled
    model built once), the base env config and the policies."""

    def __init__(self, ctx: CampaignContext):
        self.key = ctx.key
        self.ctx = ctx
        self.base_config = ctx.spec.base_env_config(ctx.body)
        self.policies: dict[str, Any] = {}


_CACHE: _ProcessCache | None = None


def _cached(ctx: CampaignContext) -> _ProcessCache:
    global _CACHE
    if _CACHE is None or _CACHE.key != ctx.key:
        _CACHE = _ProcessCache(ctx)
    return _CACHE


def cached_context(key: str, load: Callable[[], CampaignContext]) -> CampaignContext:
    """The context of campaign ``key`` this process already holds, else ``load()`` (e.g. a ray.get) once."""
    if _CACHE is not None and _CACHE.key == key:
        return _CACHE.ctx
    return _cached(load()).ctx


def set_threads(n: int) -> None:
    """Threads the simulator may use in this process (a worker gets one core: 1)."""
    os.environ["TMGYM_NUM_THREADS"] = str(int(n))


def run_chunk(ctx: CampaignContext, chunk: Chunk) -> pa.Table:
    """The episodes of one chunk as an Arrow table: run_site_episodes' columns (less the partition
    ones) plus ``release`` (index among the site's releases) and ``block``."""
    from agents.evaluation import run_site_episodes

    spec = ctx.spec
    cache = _cached(ctx)
    env_config = spec.env_config_for(ctx.body, chunk.lat_deg, chunk.lon_deg, chunk.restitution,
                                     base=cache.base_config)
    policies = cache.policies
    if chunk.policy not in policies:
        policies[chunk.policy] = make_policy_for(spec, chunk.policy, env_config)
    df = run_site_episodes(policies[chunk.policy], env_config, chunk.lat_deg, chunk.lon_deg, chunk.restitution,
                           chunk.n_releases, chunk.seed)
    if len(df) != chunk.n_releases:
        raise RuntimeError(f"chunk {chunk.key}: run_site_episodes returned {len(df)} rows, expected "
                           f"{chunk.n_releases}")
    df = df.drop(columns=[c for c in _PARTITION_COLUMNS if c in df.columns])
    df.insert(0, "release", np.arange(chunk.first_release, chunk.first_release + chunk.n_releases, dtype=np.int64))
    df.insert(1, "block", np.full(chunk.n_releases, chunk.block, dtype=np.int64))
    return pa.Table.from_pandas(df, preserve_index=False)


def site_table(body: Body, lat_deg: np.ndarray, lon_deg: np.ndarray) -> pd.DataFrame:
    """Per-site geometry and gravity: what the report explains results with.

    ``long_end_angle_deg`` is the angle between the site's direction and the body's long (x) axis,
    either end; ``normal_gravity_mps2`` is -n . g_eff, the g of the paper's eq. (11).
    """
    from tmgym.bodies import site_properties

    sp = site_properties(body, lat_deg, lon_deg)
    r = np.linalg.norm(sp.point, axis=1)
    speed = np.linalg.norm(np.atleast_2d(body.surface_velocity(sp.point)), axis=1)
    return pd.DataFrame({
        "site": np.arange(len(sp), dtype=np.int64), "lat": sp.lat_deg, "lon": sp.lon_deg,
        "x_m": sp.point[:, 0], "y_m": sp.point[:, 1], "z_m": sp.point[:, 2], "radius_m": r,
        "slope_deg": sp.slope_deg, "normal_gravity_mps2": sp.normal_gravity,
        "gravity_magnitude_mps2": sp.gravity_magnitude, "surface_speed_mps": speed,
        "long_end_angle_deg": np.degrees(np.arccos(np.clip(np.abs(sp.point[:, 0]) / r, 0.0, 1.0))),
    })
