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


@dataclass(frozen=True)
class PoolLayout:
    """What a pool is made of before any body is involved: its sites' directions and how they are split."""

    lat_deg: np.ndarray  # (M,) planetocentric
    lon_deg: np.ndarray  # (M,)
    weighting: str  # "area" or "direction"
    holdout_fraction: float
    split_seed: int

    def __len__(self) -> int:
        return int(self.lat_deg.shape[0])

    def split(self) -> tuple[np.ndarray, np.ndarray]:
        """(train, heldout) pool indices, sorted: a permutation fixed by ``split_seed`` alone."""
        n = len(self)
        perm = np.random.default_rng(np.random.SeedSequence(self.split_seed)).permutation(n)
        n_held = int(round(self.holdout_fraction * n))
        return np.sort(perm[n_held:]), np.sort(perm[:n_held])


def pool_layout(config: TMReleaseConfig) -> PoolLayout:
    """The site directions and split of ``config.sites`` (cheap: no body, no gravity)."""
    s = config.sites
    if isinstance(s, FixedSite):
        return PoolLayout(np.array([s.lat_deg]), np.array([s.lon_deg]), "direction", 0.0, 0)
    if isinstance(s, SiteList):
        arr = np.asarray(s.sites, dtype=float)
        return PoolLayout(arr[:, 0], arr[:, 1], "direction", s.holdout_fraction, s.split_seed)
    if isinstance(s, (UniformSites, BoxSites)):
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
        return PoolLayout(lat, lon, s.weighting, s.holdout_fraction, s.split_seed)
    raise ValueError(f"sites: unknown kind {type(s).__name__}")  # pragma: no cover - pydantic admits only these


def heldout_count(config: TMReleaseConfig) -> int:
    """How many sites ``config`` holds out from training (cheap: no body is built)."""
    return int(pool_layout(config).split()[1].size)


def checked_layout(config: TMReleaseConfig) -> tuple[PoolLayout, np.ndarray, np.ndarray, np.ndarray]:
    """(layout, train, heldout, active) of ``config``'s pool, or ValueError if its split selects no site.

    Body-free, so an environment refuses an empty split before it builds its body."""
    layout = pool_layout(config)
    train, heldout = layout.split()
    active = {"all": np.arange(len(layout)), "train": train, "heldout": heldout}[config.split]
    if active.size == 0:
        raise ValueError(f"split={config.split!r} selects no site: {len(layout)} site(s) with "
                         f"holdout_fraction={layout.holdout_fraction}; use split='all' or more sites")
    return layout, train, heldout, active


def build_site_pool(body: Body, config: TMReleaseConfig) -> SitePool:
    """The site pool of ``config.sites`` on ``body``, split by ``config.split``."""
    layout, train, heldout, active = checked_layout(config)
    table = site_table(body, layout.lat_deg, layout.lon_deg, index=np.arange(len(layout)))
    if layout.weighting == "area":
        cos_tilt = np.einsum("ij,ij->i", table.normal, table.point) / table.radius
        weights = table.radius**2 / np.maximum(cos_tilt, 1e-6)
    else:
        weights = np.ones(len(table))
    w = weights[active]
    cdf = np.cumsum(w / w.sum())
    cdf[-1] = 1.0
    return SitePool(table=table, active=active, cdf=cdf, train=train, heldout=heldout)
