"""Cutting a campaign into chunks, each with its own seed derived from what it is, not when it runs.

A chunk is one (site, policy, restitution, block of releases): one simulator batch. Its seed is
``SeedSequence(spec.seed, spawn_key=(site_id, restitution in millionths, block))`` reduced to a
63-bit integer, so

* results never depend on scheduling, worker count or which chunks were already written;
* every policy at the same site, restitution and block sees the same seed (common random
  numbers), so the policy gain over the analytic optimum is a paired difference;
* adding a site, a policy or a restitution value leaves every existing chunk's seed unchanged.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from tmgym.bodies.sites import fibonacci_directions
from tmgym.bodies.base import lat_lon_of
from tmgym.envs.config import SiteList

from .spec import CampaignSpec, GridSites, LatticeSites, restitution_key


@dataclass(frozen=True)
class Chunk:
    """One unit of work: ``n_releases`` releases (``first_release`` onwards) at one site, policy and e."""

    policy: str
    site_id: int
    lat_deg: float
    lon_deg: float
    restitution_index: int
    restitution: float
    block: int
    first_release: int
    n_releases: int
    seed: int

    @property
    def key(self) -> str:
        """A stable identifier, also the chunk's path in the dataset (without ``.parquet``)."""
        return f"policy={self.policy}/site={self.site_id}/e{self.restitution:.6f}-b{self.block:05d}"

    def as_dict(self) -> dict:
        return asdict(self)


def site_coordinates(spec: CampaignSpec) -> tuple[np.ndarray, np.ndarray]:
    """(lat_deg, lon_deg), each (n_sites,), of the campaign's sites in site-id order."""
    s = spec.sites
    if isinstance(s, LatticeSites):
        lat, lon = lat_lon_of(fibonacci_directions(s.n_sites))
        return np.atleast_1d(lat).astype(float), np.atleast_1d(lon).astype(float)
    if isinstance(s, GridSites):
        lat_c = -90.0 + (np.arange(s.n_lat) + 0.5) * (180.0 / s.n_lat)
        lon_c = -180.0 + (np.arange(s.n_lon) + 0.5) * (360.0 / s.n_lon)
        lat, lon = np.meshgrid(lat_c, lon_c, indexing="ij")
        return lat.ravel(), lon.ravel()
    if isinstance(s, SiteList):
        arr = np.asarray(s.sites, dtype=float).reshape(-1, 2)
        return arr[:, 0].copy(), arr[:, 1].copy()
    raise TypeError(f"unknown site set {type(s).__name__}")  # pragma: no cover - pydantic rules it out


def chunk_seed(campaign_seed: int, site_id: int, restitution: float, block: int) -> int:
    """The 63-bit seed of one chunk (the same for every policy; see the module docstring)."""
    ss = np.random.SeedSequence(int(campaign_seed), spawn_key=(int(site_id), restitution_key(restitution),
                                                               int(block)))
    hi, lo = (int(x) for x in ss.generate_state(2, np.uint32))
    return ((hi << 32) | lo) & (2**63 - 1)


def make_chunks(spec: CampaignSpec) -> list[Chunk]:
    """Every chunk of the campaign, block-major (all sites' first blocks first, so a campaign stopped
    early covers the whole body), policies innermost (paired chunks finish together)."""
    lat, lon = site_coordinates(spec)
    chunks = []
    for block in range(spec.blocks_per_site):
        first = block * spec.chunk_size
        n = min(spec.chunk_size, spec.releases_per_site - first)
        for site_id in range(len(lat)):
            for ri, e in enumerate(spec.restitution):
                seed = chunk_seed(spec.seed, site_id, e, block)
                for p in spec.policies:
                    chunks.append(Chunk(policy=p.name, site_id=site_id, lat_deg=float(lat[site_id]),
                                        lon_deg=float(lon[site_id]), restitution_index=ri, restitution=float(e),
                                        block=block, first_release=first, n_releases=n, seed=seed))
    return chunks
