"""Result objects of the simulator: one trajectory, or a batch as a structure of arrays."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np

from .engine import STATUS_NAMES

_STATUS = np.array(STATUS_NAMES)


def _trajectory(points: np.ndarray, length: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
    pts = points[i, : int(length[i])]
    return pts[:, 0].copy(), pts[:, 1:].copy()


class Impact(NamedTuple):
    """One bounce: time (s), point (m), velocity before and after (m/s), outward normal; body frame."""

    time: float
    point: np.ndarray
    velocity_in: np.ndarray
    velocity_out: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True)
class SimulationResult:
    """Outcome of one release (all vectors in the body-fixed frame, SI units).

    ``status`` is "settled" (at rest by the settling rule no later than ``max_time``), "escaped",
    "timeout" (the simulated time reached ``max_time``: in flight, within the tail of hops, or in a
    slide still moving) or "budget" (a compute budget was spent: ``max_steps``, ``max_impacts`` or
    ``max_slide_steps``); see :mod:`tmgym.sim.engine`.
    ``settling_time`` (s) is the paper's: time of the last simulated impact plus the geometric
    series of the remaining hops (plus the sliding time when friction is on); NaN unless settled,
    and never later than ``max_time``.
    ``final_position`` is the rest point when settled (the last impact point without friction),
    otherwise the last simulated state (the last rebound when the tail of hops would outlast
    ``max_time``; the slide's state where a slide was cut). ``final_tangential_speed`` is the
    tangential speed the marker has there (zero after a friction slide has come to rest; NaN when
    it ended in flight). ``n_steps`` counts integration steps (accepted and rejected),
    ``n_slide_steps`` the steps of all its slides, and ``sliding_time``, ``sliding_distance`` their sums (a slide
    can lift off where the surface stops pressing on the marker, which then flies on).
    """

    status: str
    settling_time: float
    n_impacts: int
    first_impact: np.ndarray
    first_impact_time: float
    final_position: np.ndarray
    final_velocity: np.ndarray
    final_tangential_speed: float
    final_time: float
    sliding_time: float
    sliding_distance: float
    n_steps: int
    n_slide_steps: int
    impact_table: np.ndarray = field(repr=False)
    trajectory: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    @cached_property
    def impacts(self) -> list[Impact]:
        """The recorded impacts, in order (see ``impact_table`` for the same as a (K, 13) array)."""
        return [Impact(float(r[0]), r[1:4], r[4:7], r[7:10], r[10:13]) for r in self.impact_table]

    @classmethod
    def from_outputs(cls, out, i: int, with_trajectory: bool) -> "SimulationResult":
        """Trajectory i of a :class:`BatchResult` or of the engine's raw :class:`~tmgym.sim.engine.Outputs`."""
        return cls(
            status=STATUS_NAMES[out.status_code[i]],
            settling_time=float(out.settling_time[i]),
            n_impacts=int(out.n_impacts[i]),
            first_impact=out.first_impact[i].copy(),
            first_impact_time=float(out.first_impact_time[i]),
            final_position=out.final_position[i].copy(),
            final_velocity=out.final_velocity[i].copy(),
            final_tangential_speed=float(out.final_tangential_speed[i]),
            final_time=float(out.final_time[i]),
            sliding_time=float(out.sliding_time[i]),
            sliding_distance=float(out.sliding_distance[i]),
            n_steps=int(out.n_steps[i]),
            n_slide_steps=int(out.n_slide_steps[i]),
            impact_table=out.impacts[i, : min(int(out.n_impacts[i]), out.impacts.shape[1])].copy(),
            trajectory=_trajectory(out.trajectory_points, out.trajectory_length, i) if with_trajectory else None,
        )

    @property
    def settled(self) -> bool:
        return self.status == "settled"

    @property
    def travel_after_first_impact(self) -> float:
        """Straight-line distance (m) from the first impact to the final position (NaN if no impact)."""
        return float(np.linalg.norm(self.final_position - self.first_impact))


@dataclass(frozen=True)
class BatchResult:
    """Outcomes of N releases as arrays with N leading; ``batch[i]`` is a :class:`SimulationResult`.

    ``impacts`` holds the first K impacts per trajectory as (N, K, 13) rows of
    (time, point xyz, velocity-in xyz, velocity-out xyz, normal xyz); ``n_impacts`` counts all.
    """

    status_code: np.ndarray
    settling_time: np.ndarray
    n_impacts: np.ndarray
    first_impact: np.ndarray
    first_impact_time: np.ndarray
    final_position: np.ndarray
    final_velocity: np.ndarray
    final_tangential_speed: np.ndarray
    final_time: np.ndarray
    sliding_time: np.ndarray
    sliding_distance: np.ndarray
    n_steps: np.ndarray
    n_slide_steps: np.ndarray
    impacts: np.ndarray = field(repr=False)
    trajectory_points: np.ndarray | None = field(default=None, repr=False)
    trajectory_length: np.ndarray | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return int(self.status_code.shape[0])

    @property
    def status(self) -> np.ndarray:
        """(N,) status names: "settled", "escaped", "timeout" or "budget" (see :class:`SimulationResult`)."""
        return _STATUS[self.status_code]

    @property
    def settled(self) -> np.ndarray:
        return self.status_code == 0

    @property
    def travel_after_first_impact(self) -> np.ndarray:
        """(N,) straight-line distance (m) from first impact to final position."""
        return np.linalg.norm(self.final_position - self.first_impact, axis=1)

    @classmethod
    def from_outputs(cls, out, with_trajectory: bool) -> "BatchResult":
        """Wrap the engine's raw output arrays (:class:`tmgym.sim.engine.Outputs`)."""
        return cls(
            status_code=out.status_code, settling_time=out.settling_time, n_impacts=out.n_impacts,
            first_impact=out.first_impact, first_impact_time=out.first_impact_time,
            final_position=out.final_position, final_velocity=out.final_velocity,
            final_tangential_speed=out.final_tangential_speed, final_time=out.final_time,
            sliding_time=out.sliding_time, sliding_distance=out.sliding_distance, n_steps=out.n_steps,
            n_slide_steps=out.n_slide_steps, impacts=out.impacts,
            trajectory_points=out.trajectory_points if with_trajectory else None,
            trajectory_length=out.trajectory_length if with_trajectory else None,
        )

    def trajectory(self, i: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(times (K,), states (K, 6)) of trajectory i, if recorded.

        Interior dense-output samples carry NaN velocities (positions only).
        """
        if self.trajectory_points is None or self.trajectory_length is None:
            return None
        return _trajectory(self.trajectory_points, self.trajectory_length, i)

    def __getitem__(self, i: int) -> SimulationResult:
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"index {i} out of range for a batch of {n}")
        return SimulationResult.from_outputs(self, i % n, self.trajectory_points is not None)

    def to_columns(self) -> dict[str, np.ndarray]:
        """Flat columns (one row per trajectory) for tables and Parquet files."""
        cols: dict[str, np.ndarray] = {"status": self.status, "settling_time": self.settling_time,
                                       "n_impacts": self.n_impacts, "first_impact_time": self.first_impact_time,
                                       "final_tangential_speed": self.final_tangential_speed,
                                       "final_time": self.final_time, "sliding_time": self.sliding_time,
                                       "sliding_distance": self.sliding_distance, "n_steps": self.n_steps,
                                       "n_slide_steps": self.n_slide_steps}
        for name in ("first_impact", "final_position", "final_velocity"):
            arr = getattr(self, name)
            for j, ax in enumerate("xyz"):
                cols[f"{name}_{ax}"] = arr[:, j]
        return cols

