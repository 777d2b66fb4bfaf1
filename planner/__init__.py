"""Anytime Visibility-Voronoi (V-V) roadmap planner with Dubins motion curves for USVs.

Usable on its own with shapely polygons and numpy: imports nothing from replay/perception/eval.
"""

from planner.types import (
    IterationEvent,
    PlannerParams,
    PlanResult,
    PlanStatus,
    Pose2D,
    TerminationReason,
)

__all__ = [
    "IterationEvent",
    "PlanResult",
    "PlanStatus",
    "PlannerParams",
    "Pose2D",
    "TerminationReason",
]
