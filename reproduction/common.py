"""What every figure of the paper reproduction shares: the paper's parameters, the Monte Carlo sizes, the report
being built, the dispersed releases of the paper's Monte Carlo runs, and small statistics and table helpers.

Parameters (Scheeres, Sawai et al., sections "Optimal release" and "Monte Carlo"): release 100 m above the site,
10 m and 1 cm/s 1-sigma dispersion per axis, g = 0.222 mm/s^2 for eqs. (13)-(14), the nominal 2:1:1 ellipsoid of mean
radius 265 m, 3 g/cm^3, 19 h. Where the paper gives no parameter (the bag-of-balls masses and sizes, the sites) the
figure module that needs it states our choice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from reproduction.verdicts import Claim, Finding, judge, not_checked  # noqa: E402
from tmgym import analytic  # noqa: E402
from tmgym.bodies import Body, site_properties  # noqa: E402
from tmgym.bodies.geodesy import surface_distance  # noqa: E402
from tmgym.paths import CONFIG_DIR, shapes_dir  # noqa: E402
from tmgym.sim import simulate_batch  # noqa: E402

#: the real Castalia shape model (Fig. 5), beside the checkout and never committed
CASTALIA = shapes_dir() / "castalia.obj"
#: the bag-of-balls marker design that feeds the simulator
DESIGN = CONFIG_DIR / "marker" / "paper_1dof.yaml"

H = 100.0  # m, release altitude
G_PAPER = 0.222e-3  # m/s^2, the paper's surface gravity for eqs. (13)-(14)
POS_SD = 10.0  # m, 1-sigma release position error per axis
VEL_SD = 0.01  # m/s, 1-sigma release velocity error per axis
LEADING = (10.0, 45.0)  # (lat, lon) deg: longitude in (0, 90), the face that leads in the spin
TRAILING = (10.0, -45.0)  # its mirror image in the x-z plane
HOUR = 3600.0  # s


@dataclass(frozen=True)
class Sizes:
    """Monte Carlo sizes; ``quick`` is for the test suite (figures only, numbers not meaningful)."""

    fig4_runs: int = 300
    asym_runs: int = 300
    rotation_periods_h: tuple[float, ...] = (math.inf, 19.0, 12.0, 8.0)
    fig6_runs: int = 5000
    opt_runs: int = 100
    opt_speeds: int = 29
    opt_boot: int = 300
    castalia_runs: int = 100
    castalia_candidates: int = 400
    roughness_probes: int = 6000
    arrangements: int = 48
    e_ball_points: int = 41
    n_max: int = 15
    design_samples: int = 400
    bootstrap: int = 400

    @classmethod
    def quick(cls) -> "Sizes":
        return cls(fig4_runs=12, asym_runs=12, rotation_periods_h=(math.inf, 19.0, 8.0), fig6_runs=200, opt_runs=8,
                   opt_speeds=7, opt_boot=20, castalia_runs=4, castalia_candidates=30, roughness_probes=1500,
                   arrangements=3, e_ball_points=6, n_max=5, design_samples=12, bootstrap=20)


@dataclass
class Report:
    """The report being built: each figure step adds its findings, markdown sections, figures and numbers."""

    out: Path
    sizes: Sizes
    quick: bool
    findings: list[Finding] = field(default_factory=list)
    sections: list[str] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)
    numbers: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    castalia_field: str = "auto"

    def save(self, fig, name: str) -> str:
        """Write ``fig`` as ``name`` (PNG) into the report folder and close it; returns the name to link."""
        fig.savefig(self.out / name, dpi=110, bbox_inches="tight")
        plt.close(fig)
        self.figures.append(name)
        return name

    def judge(self, claim: Claim, measured, ours: str, note: str = "") -> Finding:
        """Apply the claim's (already fixed) rule to ``measured`` and add the finding to the claims table."""
        finding = judge(claim, measured, ours, note)
        self.findings.append(finding)
        return finding

    def skip(self, claim: Claim, reason: str) -> Finding:
        """Record that ``claim`` was not checked, and why."""
        finding = not_checked(claim, reason)
        self.findings.append(finding)
        return finding


def releases(body: Body, lat, lon, e: float, n: int, rng: np.random.Generator, speed=None):
    """n releases 100 m above each site along its normal at the analytic optimal speed (eq. 11, local
    normal effective gravity) with the paper's dispersion. lat/lon are scalars or (n,) arrays.

    Returns positions (n, 3), velocities (n, 3), the site properties (n rows) and the nominal speeds (n,).
    """
    lat = np.broadcast_to(np.asarray(lat, float), (n,))
    lon = np.broadcast_to(np.asarray(lon, float), (n,))
    sp = site_properties(body, lat, lon)
    v = analytic.optimal_release_speed(H, sp.normal_gravity, e) if speed is None else np.broadcast_to(speed, (n,))
    pos = sp.point + H * sp.normal + rng.normal(0.0, POS_SD, (n, 3))
    vel = -np.asarray(v)[:, None] * sp.normal + rng.normal(0.0, VEL_SD, (n, 3))
    return pos, vel, sp, np.asarray(v)


@dataclass
class SiteRun:
    """The settled releases of one Monte Carlo run at one site (lat/lon in degrees)."""

    first_lat: np.ndarray
    first_lon: np.ndarray
    rest_lat: np.ndarray
    rest_lon: np.ndarray
    travel: np.ndarray  # m, surface distance first impact -> rest point (settled runs)
    shift: float  # m, length of the mean displacement first impact -> rest point (the downstream motion)
    spread: float  # m, RMS scatter of those displacements about their mean (the cloud's own size)
    settling_time: np.ndarray  # s
    n_settled: int
    n: int


def run_site(body: Body, site: tuple[float, float], e: float, n: int, seed: int) -> SiteRun:
    """The paper's Monte Carlo run: n dispersed releases above ``site`` (lat, lon deg) with restitution e."""
    rng = np.random.default_rng(seed)
    pos, vel, _, _ = releases(body, site[0], site[1], e, n, rng)
    b = simulate_batch(body, pos, vel, restitution=e)
    ok = b.status_code == 0
    first = b.first_impact[ok]
    rest = b.final_position[ok]
    flat, flon = body.lat_lon(first)
    rlat, rlon = body.lat_lon(rest)
    travel = surface_distance(body, first, rest) if ok.any() else np.zeros(0)
    d = rest - first
    shift = float(np.linalg.norm(d.mean(axis=0))) if ok.any() else math.nan
    spread = rms_spread(d) if ok.any() else math.nan
    return SiteRun(np.atleast_1d(flat), np.atleast_1d(flon), np.atleast_1d(rlat), np.atleast_1d(rlon),
                   np.atleast_1d(travel), shift, spread, b.settling_time[ok], int(ok.sum()), n)


def boot_ratio(a: np.ndarray, b: np.ndarray, stat: Callable, n_boot: int,
               rng: np.random.Generator) -> tuple[float, float, float]:
    """stat(a)/stat(b) and its bootstrap 5-95 % interval (NaN bounds when there is too little to resample)."""
    r = stat(a) / stat(b)
    if n_boot < 2 or a.size < 2 or b.size < 2:
        return r, math.nan, math.nan
    rs = [stat(rng.choice(a, a.size)) / stat(rng.choice(b, b.size)) for _ in range(n_boot)]
    lo, hi = np.percentile(rs, [5, 95])
    return float(r), float(lo), float(hi)


def unwrap(lon: np.ndarray, center: float) -> np.ndarray:
    """Longitudes (deg) shifted by whole turns to lie within 180 deg of ``center`` (no jump at +-180)."""
    return center + (np.asarray(lon) - center + 180.0) % 360.0 - 180.0


def rms_spread(points: np.ndarray) -> float:
    """RMS distance of ``points`` (n, 3) from their mean."""
    return float(np.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=1))))


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub markdown table: one header row, the alignment row, then ``rows``; a "|" inside a cell is escaped."""
    def cell(c: object) -> str:
        return str(c).replace("|", "\\|")

    lines = ["| " + " | ".join(map(cell, header)) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(map(cell, row)) + " |" for row in rows]
    return "\n".join(lines)
