"""Value types shared by the planner: poses, parameters, problems, results.

Frames and units: local ENU, metres; heading in radians, 0 along +x (east), counter-clockwise
positive. Every type here is immutable.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, slots=True)
class Pose2D:
    """A vehicle state n = {x, y, psi}: position in metres, heading in radians (ENU yaw)."""

    x: float
    y: float
    heading_rad: float

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.heading_rad)

    @classmethod
    def from_seq(cls, seq: Any) -> Pose2D:
        x, y, h = (float(v) for v in seq)
        return cls(x, y, h)

    def distance_to(self, other: Pose2D) -> float:
        return math.hypot(other.x - self.x, other.y - self.y)


@dataclass(frozen=True, slots=True)
class PlannerParams:
    """Planner parameters (paper §3, eq. 2: d_safe > d_min; §5.1 values as defaults).

    d_min_m:         hard clearance: no path point may come within this distance of an obstacle.
    d_safe_m:        desired clearance: the roadmap keeps this far away wherever it can.
    turn_radius_m:   minimum turn radius r of the Dubins motion model.
    buffer_quad_segs: shapely quad_segs used for every buffer (4 -> a disc is a 16-gon).
    sample_step_m:   spacing of the poses in the emitted path (<= 0.1 m by the plan format).
    sg_diameter_m:   diameter of the start/goal relief discs SG (None = max(4 r, d_safe), §3.4;
                     the paper's formula is lost in our copy of the text. 4 r is the smallest disc
                     that holds both turning circles of the pose, i.e. room for any Dubins
                     approach; with 3 r a waypoint beside a V′ edge, heading 38° off it, had no
                     approach — RobotX field leg 5).
    """

    d_min_m: float = 1.5
    d_safe_m: float = 5.0
    turn_radius_m: float = 2.5
    buffer_quad_segs: int = 4
    sample_step_m: float = 0.05
    sg_diameter_m: float | None = None

    def __post_init__(self) -> None:
        for name in ("d_min_m", "d_safe_m", "turn_radius_m", "sample_step_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"PlannerParams.{name} must be a finite number > 0, got {v!r}")
        if self.d_min_m >= self.d_safe_m:
            raise ValueError(
                f"PlannerParams: d_min_m ({self.d_min_m}) must be < d_safe_m ({self.d_safe_m})"
            )
        if self.buffer_quad_segs < 1:
            raise ValueError("PlannerParams.buffer_quad_segs must be >= 1")
        if self.sg_diameter_m is not None and not self.sg_diameter_m >= 0:
            raise ValueError("PlannerParams.sg_diameter_m must be >= 0 or None")

    @property
    def d_sg_m(self) -> float:
        """Start/goal relief diameter d_SG = max(4 r, d_safe) unless set explicitly."""
        if self.sg_diameter_m is not None:
            return self.sg_diameter_m
        return max(4.0 * self.turn_radius_m, self.d_safe_m)


class PlanStatus(str, enum.Enum):
    """Outcome of a planning query. Expected outcomes are values, not exceptions."""

    OPTIMAL = "optimal"            # roadmap complete (anytime queue emptied), best path returned
    INTERRUPTED = "interrupted"    # a termination condition fired; best path so far returned
    NO_PATH = "no_path"            # no path exists in the roadmap
    INVALID_START = "invalid_start"  # start inside K (closer than d_min to an obstacle)
    INVALID_GOAL = "invalid_goal"    # goal inside K


class TerminationReason(str, enum.Enum):
    COMPLETED = "completed"
    DEADLINE = "deadline"
    ITERATION_CAP = "iteration_cap"
    CANCELLED = "cancelled"
    NO_PATH_PROVEN = "no_path_proven"


@dataclass(frozen=True, slots=True)
class IterationEvent:
    """One anytime iteration (Alg. 3 main loop), emitted to callbacks and summarised in plans."""

    iteration: int
    t_s: float                      # elapsed since solve() started
    cost: float | None              # best cost so far (None: no path yet)
    objects_added: int
    nodes: int
    edges: int


@dataclass(frozen=True, slots=True)
class PlanResult:
    """A planning result. `poses` samples the final smoothed path (N, 3): x, y, heading_rad."""

    status: PlanStatus
    cost: float | None
    poses: NDArray[np.float64]
    first_path_s: float | None
    total_s: float
    termination: TerminationReason = TerminationReason.COMPLETED
    stats: dict[str, int] = field(default_factory=dict)
    iterations: tuple[IterationEvent, ...] = ()
    profile: dict[str, float] = field(default_factory=dict)

    @property
    def found(self) -> bool:
        return self.cost is not None and len(self.poses) > 0

    def to_json(self) -> dict[str, Any]:
        """The plan interchange format of DESIGN.md."""
        return {
            "status": self.status.value,
            "cost": None if self.cost is None else float(self.cost),
            "poses": [[float(a), float(b), float(c)] for a, b, c in np.asarray(self.poses)],
            "timing": {
                "first_path_s": self.first_path_s,
                "total_s": self.total_s,
            },
            "stats": {k: int(v) for k, v in self.stats.items()},
            "iterations": [
                {
                    "iteration": ev.iteration,
                    "t_s": ev.t_s,
                    "cost": ev.cost,
                    "objects_added": ev.objects_added,
                    "nodes": ev.nodes,
                    "edges": ev.edges,
                }
                for ev in self.iterations
            ],
        }


@dataclass(frozen=True)
class RoadmapSnapshot:
    """What the roadmap looks like after one anytime iteration (for recordings like the paper's
    Fig. 6). Built only when a snapshot callback is registered, so it costs nothing otherwise.

    safety_bounds / min_bounds: the B and K polygons (shapely) added so far.
    node_xy: (N, 2) roadmap node positions. edge_strips / voronoi_strips: polylines (M_i, 2).
    best_path_xy: (P, 2) best path so far (unsmoothed) or None.
    """

    iteration: int
    t_s: float
    safety_bounds: tuple[Any, ...]
    min_bounds: tuple[Any, ...]
    node_xy: NDArray[np.float64]
    edge_strips: tuple[NDArray[np.float64], ...]
    voronoi_strips: tuple[NDArray[np.float64], ...]
    best_path_xy: NDArray[np.float64] | None
    cost: float | None
