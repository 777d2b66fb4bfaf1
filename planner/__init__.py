"""Anytime Visibility-Voronoi (V-V) roadmap planner with Dubins motion curves for USVs.

Usable on its own with shapely polygons and numpy: imports nothing from replay/perception/eval.

    from planner import plan, Pose2D
    res = plan(polygons, Pose2D(0, 0, 0), Pose2D(100, 0, 0), bounds=(-50, -50, 150, 50))
"""

from planner.api import VVPlanner, plan
from planner.termination import Cancel, Deadline, MaxIterations, any_of, deadline, max_iterations
from planner.types import (
    VARIANTS,
    IterationEvent,
    PlannerOptions,
    PlannerParams,
    PlanResult,
    PlanStatus,
    Pose2D,
    RoadmapSnapshot,
    TerminationReason,
)

__all__ = [
    "Cancel",
    "Deadline",
    "IterationEvent",
    "MaxIterations",
    "PlanResult",
    "PlanStatus",
    "PlannerOptions",
    "PlannerParams",
    "Pose2D",
    "RoadmapSnapshot",
    "TerminationReason",
    "VARIANTS",
    "VVPlanner",
    "any_of",
    "deadline",
    "max_iterations",
    "plan",
]
