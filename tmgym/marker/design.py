"""A marker design and the restitution it gives the simulator, nominal or as a Monte Carlo spread.

A :class:`MarkerDesign` holds the bag-of-balls parameters (the same names as
:func:`~tmgym.marker.bag_of_balls.simulate_marker_impact`) and the design's manufacturing spread:
1-sigma scatter of the ball and bag restitutions (normal, truncated to [0, 1]) and, when
``random_arrangement`` is set, a fresh random ball arrangement per sample. Pass the samples as the
per-release ``restitution`` of ``tmgym.sim.simulate_batch``::

    e = design.restitution_samples(len(positions), seed=1)
    result = simulate_batch(body, positions, velocities, restitution=e)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.stats import truncnorm

from ..paths import find_config
from ..yaml_io import read_yaml
from .bag_of_balls import simulate_marker_impact


class MarkerDesign(BaseModel):
    """Bag-of-balls marker design (SI units) with its spread; validated on construction."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    n_balls: int = Field(ge=0, le=200, description="number of balls")
    e_ball: float = Field(ge=0.0, le=1.0, description="ball-ball (and ball-wall) restitution")
    e_bag: float = Field(ge=0.0, le=1.0, description="bag-ground restitution")
    e_wall: float | None = Field(default=None, ge=0.0, le=1.0, description="ball-wall restitution (None: e_ball)")
    ball_mass: float = Field(default=0.01, gt=0.0, description="kg")
    bag_mass: float = Field(default=0.01, gt=0.0, description="kg")
    ball_diameter: float = Field(default=0.01, gt=0.0, description="m")
    gap: float = Field(default=0.002, gt=0.0, description="m of free length per space (n+1 spaces)")
    e_ball_sd: float = Field(default=0.0, ge=0.0, le=0.5, description="1-sigma spread of e_ball")
    e_bag_sd: float = Field(default=0.0, ge=0.0, le=0.5, description="1-sigma spread of e_bag")
    random_arrangement: bool = Field(default=True, description="draw the ball arrangement per sample")

    def _impact_kwargs(self) -> dict:
        return dict(ball_mass=self.ball_mass, bag_mass=self.bag_mass, ball_diameter=self.ball_diameter,
                    gap=self.gap, e_wall=self.e_wall)

    def restitution(self) -> float:
        """Nominal total restitution e_T (nominal e's, evenly spaced balls)."""
        return simulate_marker_impact(self.n_balls, self.e_ball, self.e_bag, arrangement="even",
                                      **self._impact_kwargs()).e_total

    def restitution_samples(self, n_samples: int, seed: int | np.random.SeedSequence | None = None) -> np.ndarray:
        """(n_samples,) total restitutions drawn over the design's spread (reproducible from ``seed``)."""
        if isinstance(n_samples, bool) or int(n_samples) != n_samples or n_samples < 1:
            raise ValueError(f"n_samples must be an integer >= 1, got {n_samples!r}")
        n = int(n_samples)
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        rng = np.random.default_rng(ss)
        e_ball = _truncated_normal(rng, self.e_ball, self.e_ball_sd, n)
        e_bag = _truncated_normal(rng, self.e_bag, self.e_bag_sd, n)
        e_wall = None if self.e_wall is None else _truncated_normal(rng, self.e_wall, self.e_ball_sd, n)
        seeds = rng.integers(0, 2**63 - 1, size=n)
        kwargs = self._impact_kwargs()
        out = np.empty(n)
        for i in range(n):
            kwargs["e_wall"] = None if e_wall is None else e_wall[i]
            out[i] = simulate_marker_impact(self.n_balls, e_ball[i], e_bag[i],
                                            arrangement="random" if self.random_arrangement else "even",
                                            seed=int(seeds[i]), **kwargs).e_total
        return out

    @classmethod
    def from_yaml(cls, path: str | Path) -> "MarkerDesign":
        """Load and validate a design from a YAML mapping with the field names above: a configs/marker name
        (``"paper_1dof"``) or a YAML path (from the working directory, then the project root)."""
        return cls(**read_yaml(find_config("marker", path), mapping=True, what="MarkerDesign fields"))


def _truncated_normal(rng: np.random.Generator, mean: float, sd: float, n: int) -> np.ndarray:
    if sd == 0.0:
        return np.full(n, mean)
    lo, hi = (0.0 - mean) / sd, (1.0 - mean) / sd
    return truncnorm.rvs(lo, hi, loc=mean, scale=sd, size=n, random_state=rng)


@dataclass(frozen=True)
class RestitutionSpread:
    """Summary of a Monte Carlo over a design: mean, standard deviation and 5/50/95 % quantiles of e_T."""

    mean: float
    std: float
    p05: float
    p50: float
    p95: float
    samples: np.ndarray


def restitution_spread(design: MarkerDesign, n_samples: int = 200, seed: int | None = 0) -> RestitutionSpread:
    """Monte Carlo of e_T over the design's spread, summarised."""
    s = design.restitution_samples(n_samples, seed)
    p05, p50, p95 = np.percentile(s, [5, 50, 95])
    return RestitutionSpread(float(s.mean()), float(s.std(ddof=1)) if s.size > 1 else 0.0, float(p05), float(p50),
                             float(p95), s)


def balls_for_target(target: float, e_ball: float, e_bag: float, max_balls: int = 60, **kwargs) -> int:
    """Fewest balls whose nominal e_T is at most ``target`` (ValueError if max_balls is not enough).

    ``kwargs`` are further :class:`MarkerDesign` fields (masses, sizes).
    """
    t = float(target)
    if not (0.0 <= t <= 1.0):
        raise ValueError(f"target must lie in [0, 1], got {target!r}")
    for n in range(0, int(max_balls) + 1):
        if MarkerDesign(n_balls=n, e_ball=e_ball, e_bag=e_bag, **kwargs).restitution() <= t:
            return n
    raise ValueError(f"no design with up to max_balls={max_balls} balls reaches e_T <= {t}")
