"""The finite set of target sites an environment draws from, and its train/held-out split.

Every site kind becomes a pool of sites whose geometry and gravity are computed once, so a reset
only draws an index. ``uniform`` and ``box`` pools are Fibonacci lattices of directions; with
``weighting: area`` each lattice site is drawn with probability proportional to the surface area
it stands for, r^2 / (n . r_hat) per unit solid angle, so draws are uniform over the surface
rather than over directions. The split is a permutation of the pool fixed by ``split_seed``
alone: the same sites are held out whatever the episode seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..bodies.base import Body
from ..bodies.sites import fibonacci_directions, site_properties
from ..bodies.base import lat_lon_of
from .config import BoxSites, FixedSite, SiteList, TMReleaseConfig, UniformSites

_MAX_LATTICE = 4_000_000


@dataclass(frozen=True)
class SiteTable:
    """Sites as arrays with N leading (SI, body frame); ``index`` is the pool index (-1: a custom site)."""

    index: np.ndarray  # (N,) int64
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    point: np.ndarray  # (N, 3) m
    normal: np.ndarray  # (N, 3)
    east: np.ndarray  # (N, 3)
    north: np.ndarray  # (N, 3)
    gravity_enu: np.ndarray  # (N, 3) m/s^2, effective gravity in (east, north, up)
    gravity_magnitude: np.ndarray  # (N,) m/s^2
    normal_gravity: np.ndarray  # (N,) m/s^2, -n . g_eff
    slope_deg: np.ndarray  # (N,)
    surface_speed: np.ndarray  # (N,) m/s, |omega x r|
    radius: np.ndarray  # (N,) m, distance from the centre of mass

    def __len__(self) -> int:
        return int(self.index.shape[0])

    def take(self, idx: np.ndarray) -> "SiteTable":
        return SiteTable(*(getattr(self, f.name)[idx] for f in fields(self)))

    def where(self, mask: np.ndarray, other: "SiteTable") -> "SiteTable":
        """Rows of ``other`` where ``mask``, else of self (both of the same length)."""
        out = []
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            m = mask.reshape((-1,) + (1,) * (a.ndim - 1))
            out.append(np.where(m, b, a))
        return SiteTable(*out)


def site_table(body: Body, lat_deg, lon_deg, index=None) -> SiteTable:
    """Geometry and gravity of the given sites, as a :class:`SiteTable`."""
    sp = site_properties(body, lat_deg, lon_deg)
    n = len(sp)
    up = sp.normal
    g = sp.effective_gravity
    g_enu = np.stack([np.einsum("ij,ij->i", g, sp.east), np.einsum("ij,ij->i", g, sp.north),
                      np.einsum("ij,ij->i", g, up)], axis=1)
    speed = np.linalg.norm(body.surface_velocity(sp.point).reshape(n, 3), axis=1)
    idx = np.full(n, -1, dtype=np.int64) if index is None else np.asarray(index, dtype=np.int64)
    return SiteTable(index=idx, lat_deg=sp.lat_deg, lon_deg=sp.lon_deg, point=sp.point, normal=sp.normal,
                     east=sp.east, north=sp.north, gravity_enu=g_enu, gravity_magnitude=sp.gravity_magnitude,
                     normal_gravity=sp.normal_gravity, slope_deg=sp.slope_deg, surface_speed=speed,
                     radius=np.linalg.norm(sp.point, axis=1))


def _in_lon_band(lon: np.ndarray, lo: float, hi: float) -> np.ndarray:
    width = (hi - lo) % 360.0 or 360.0
    return (lon - lo) % 360.0 <= width


def _lattice_sizes(cfg: BoxSites) -> int:
    lat_frac = (math.sin(math.radians(cfg.lat_deg[1])) - math.sin(math.radians(cfg.lat_deg[0]))) / 2.0
    lon_frac = (((cfg.lon_deg[1] - cfg.lon_deg[0]) % 360.0) or 360.0) / 360.0
    return int(math.ceil(cfg.n_sites / max(lat_frac * lon_frac, 1e-12)))


@dataclass(frozen=True)
class SitePool:
    """All candidate sites, the ones this split uses, and the cumulative draw weights over those."""

    table: SiteTable  # the whole pool
    active: np.ndarray  # (M,) pool indices of this split
    cdf: np.ndarray  # (M,) cumulative draw probabilities, last = 1
    train: np.ndarray  # pool indices of the training split
    heldout: np.ndarray  # pool indices of the held-out split

    def draw(self, u: np.ndarray) -> np.ndarray:
        """Pool indices for uniform variates u in [0, 1)."""
        k = np.searchsorted(self.cdf, u, side="right")
        return self.active[np.minimum(k, len(self.active) - 1)]


def build_site_pool(body: Body, config: TMReleaseConfig) -> SitePool:
    """The site pool of ``config.sites`` on ``body``, split by ``config.split``."""
    s = config.sites
    if isinstance(s, FixedSite):
        lat, lon = np.array([s.lat_deg]), np.array([s.lon_deg])
        weighting, holdout, split_seed = "direction", 0.0, 0
    elif isinstance(s, SiteList):
        arr = np.asarray(s.sites, dtype=float)
        lat, lon = arr[:, 0], arr[:, 1]
        weighting, holdout, split_seed = "direction", s.holdout_fraction, s.split_seed
    elif isinstance(s, (UniformSites, BoxSites)):
        n = s.n_sites if isinstance(s, UniformSites) else _lattice_sizes(s)
        if n > _MAX_LATTICE:
            raise ValueError(f"sites: the box is too small for n_sites={s.n_sites} "
                             f"(would need a lattice of {n} directions); enlarge it or lower n_sites")
        lat, lon = lat_lon_of(fibonacci_directions(n))
        lat, lon = np.atleast_1d(lat), np.atleast_1d(lon)
        if isinstance(s, BoxSites):
            keep = (lat >= s.lat_deg[0]) & (lat <= s.lat_deg[1]) & _in_lon_band(lon, *s.lon_deg)
            lat, lon = lat[keep], lon[keep]
            if lat.size == 0:
                raise ValueError(f"sites: the box lat_deg={list(s.lat_deg)}, lon_deg={list(s.lon_deg)} "
                                 "contains no lattice site; enlarge it or raise n_sites")
        weighting, holdout, split_seed = s.weighting, s.holdout_fraction, s.split_seed
    else:  # pragma: no cover - pydantic admits only the kinds above
        raise ValueError(f"sites: unknown kind {type(s).__name__}")

    table = site_table(body, lat, lon, index=np.arange(lat.size))
    if weighting == "area":
        cos_tilt = np.einsum("ij,ij->i", table.normal, table.point) / table.radius
        weights = table.radius**2 / np.maximum(cos_tilt, 1e-6)
    else:
        weights = np.ones(len(table))

    perm = np.random.default_rng(np.random.SeedSequence(split_seed)).permutation(len(table))
    n_held = int(round(holdout * len(table)))
    heldout, train = np.sort(perm[:n_held]), np.sort(perm[n_held:])
    active = {"all": np.arange(len(table)), "train": train, "heldout": heldout}[config.split]
    if active.size == 0:
        raise ValueError(f"split={config.split!r} selects no site: {len(table)} site(s) with "
                         f"holdout_fraction={holdout}; use split='all' or more sites")
    w = weights[active]
    cdf = np.cumsum(w / w.sum())
    cdf[-1] = 1.0
    return SitePool(table=table, active=active, cdf=cdf, train=train, heldout=heldout)
