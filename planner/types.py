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


VARIANTS = ("default", "paper")


@dataclass(frozen=True, slots=True)
class PlannerOptions:
    """Every place where the planner departs from the paper's text, as a named option.

    Each field gives OUR default first and the PAPER's value second (`PlannerOptions.paper()`),
    with the section it comes from. `default()` is today's behaviour; `paper()` is the
    algorithm as the paper states it, as closely as the text allows (where it is silent we say
    what we chose). `for_variant(name)` resolves "default" / "paper"; `variant` names a set.

    sg_diameter_r      default 4.0 | paper 3.0 (§3.4: "d_SG is the larger value of 3 * r … and
                       d_safe"). d_SG = max(sg_diameter_r · r, d_safe) unless
                       PlannerParams.sg_diameter_m is set. Ours: 4r is the smallest disc that
                       holds both turning circles of the pose (room for any Dubins approach).
    sg_turning_discs   default True | paper False (§3.4: SG is "two circular regions"). Ours
                       unites each SG disc with the pose's two turning discs (radius r), so a
                       start/goal deep inside b may begin/end with a full turn.
    termination        default "escape_proof" | paper "paper" (§5.2). "paper": stop with no_path
                       once every object within 2r of n_s (n_g) is in R and no edge leaves n_s
                       (reaches n_g). "escape_proof": stop only on a proof (a hole of K separates
                       n_s and n_g, or no "arc + straight" motion gets 4r away; escape.py).
    object_order       default "segment" | paper "segment" (§4: "sort(O) sorts the objects
                       starting with the object closest to the line segment from n_s to n_g";
                       §5.2 speaks of "distance to n_s and n_g"). "terminals" = min(distance to
                       n_s, distance to n_g). Not a departure; an option for the study.
    deferred_vprime    default True | paper False (Alg. 3 l.15 builds V′ with its group). Ours
                       queues a group's V′ until the object queue is 2·d_safe past it (before
                       the first path) or until its turn in queue order (after it).
    manoeuvre_nodes    default True | paper False (not in the paper). Free "arc, then straight
                       to 4r" motions from a boxed-in n_s (into n_g) become roadmap nodes.
    channel_width_m    default 1.0 | paper 0.0 (§4: a group is the 2·d_safe-reachable objects,
                       i.e. buffers that overlap). Ours also joins groups whose buffers leave a
                       free channel narrower than this (capped at r) and keeps the medial axis
                       through the channel as V′ "bridges" (voronoi.py).
    concavity_vprime   default True | paper False (§3.2: V′ only between objects). Ours keeps
                       the centreline of a concavity of ONE object (θ-medial axis, medial.py).
    groups_per_step    default 6 | paper 1 (Alg. 3 adds one group per loop). Ours adds up to
                       this many groups per step after the first path (one A* per step).
    directed_vprime    default True | paper False (the paper's V′ is an undirected graph).
                       Ours never continues along V′ back the way it came (no reversal).
    edge_pruning       default True | paper False (insight 3 prunes objects only). Ours also
                       skips edges u → v with |n_s u| + len + |v n_g| ≥ the best cost.
    terminal_edges     default "tangent" | paper "all" (Alg. 2 l.7–8, Alg. 3 l.11–12: e_s =
                       Dubins(n_s, n_B)). "all": every boundary node; "tangent": boundary nodes
                       on a supporting line from n_s / to n_g, plus every one within d_SG.
    rank_by_smoothed   default True | paper False (§3.3 smooths the A* path; the result is the
                       path of the least ROADMAP cost). Ours keeps, among the roadmap paths the
                       anytime loop has smoothed, the one whose smoothed, checked path is
                       shortest: an "optimal" result is then never longer than one returned
                       earlier under a budget (the bound c used for pruning stays the roadmap
                       cost, so the roadmap itself is unchanged).
    defer_links        default True | paper False (Alg. 3 adds a group with all its edges).
                       Ours, before the first path: a group step adds its nodes, ∂b, V′, the
                       relief and the e_s / e_g edges, searches, and only then (the next step)
                       the bitangents and port curves of cases 2–4, pruned by the bound of the
                       path found meanwhile: a fast first path, and the same optimum.
    quick_route        default True | paper False (not in the paper). Before the roadmap, one
                       cheap route (planner/quick.py: a clearance-weighted grid search,
                       string-pulled, joined by Dubins curves and checked like any path) is
                       tried; if it is valid it is the first path, and it stays the result
                       unless a roadmap path smooths shorter. The roadmap itself, its bound c
                       and its schedule are unchanged (batch runs the same route, so anytime
                       == batch at completion still holds). A quick path as short as the
                       unobstructed Dubins curve n_s → n_g is optimal: the query ends there
                       (both modes), with no roadmap.
    outline_tolerance_m default 0.01 | paper 0.0 (the paper's objects are given polygons).
                       An object of more than 64 vertices (a perceived outline) is planned
                       around the Douglas–Peucker simplification at this tolerance grown by
                       it (geometry.working_outlines: contains the object, far fewer ring
                       nodes and Voronoi sites); 0 plans around the outline as given. Kept
                       small: the perceived docking slot leaves the goal 3 cm outside K, and
                       0.02 m already closes it (no_path).

    Tuning of the anytime loop (planner/api.py; the same in both variants, not departures):

    vprime_defer_factor  2.0: with deferred_vprime, before the first path a group's V′ waits
                       until the object queue is this many d_safe past the group.
    max_smoothing_fallbacks 8: when smoothing cannot keep clearance, the offending roadmap
                       edge is banned and A* re-run (next-best path) up to this many times.
    smoothing_grace_s  0.005: a smoothing (or the quick route, quick_route) running when the
                       termination condition fires may finish within this (s), so a path found
                       just before the deadline counts (at most half a deadline's budget:
                       2.5 ms at a 5 ms budget). 5 ms keeps the overshoot past a budget
                       under 10 ms (the stages between polls take up to ~5 ms); measured on
                       300-500 random objects, 10 ms budget, 2 runs: overshoot p99 6.4-8.2 ms,
                       against 9.1-14.8 ms with 0.010, and 24-26 / 30 paths either way.
    """

    sg_diameter_r: float = 4.0
    sg_turning_discs: bool = True
    termination: str = "escape_proof"
    object_order: str = "segment"
    deferred_vprime: bool = True
    manoeuvre_nodes: bool = True
    channel_width_m: float = 1.0
    concavity_vprime: bool = True
    groups_per_step: int = 6
    directed_vprime: bool = True
    edge_pruning: bool = True
    terminal_edges: str = "tangent"
    rank_by_smoothed: bool = True
    defer_links: bool = True
    quick_route: bool = True
    outline_tolerance_m: float = 0.01
    vprime_defer_factor: float = 2.0
    max_smoothing_fallbacks: int = 8
    smoothing_grace_s: float = 0.005

    def __post_init__(self) -> None:
        if not (isinstance(self.sg_diameter_r, (int, float)) and math.isfinite(self.sg_diameter_r)
                and self.sg_diameter_r >= 0):
            raise ValueError("PlannerOptions.sg_diameter_r must be >= 0, "
                             f"got {self.sg_diameter_r!r}")
        if self.termination not in ("escape_proof", "paper"):
            raise ValueError("PlannerOptions.termination must be 'escape_proof' or 'paper', "
                             f"got {self.termination!r}")
        if self.object_order not in ("segment", "terminals"):
            raise ValueError("PlannerOptions.object_order must be 'segment' or 'terminals', "
                             f"got {self.object_order!r}")
        if not (isinstance(self.channel_width_m, (int, float))
                and math.isfinite(self.channel_width_m) and self.channel_width_m >= 0):
            raise ValueError("PlannerOptions.channel_width_m must be >= 0, "
                             f"got {self.channel_width_m!r}")
        if not (isinstance(self.outline_tolerance_m, (int, float))
                and math.isfinite(self.outline_tolerance_m) and self.outline_tolerance_m >= 0):
            raise ValueError("PlannerOptions.outline_tolerance_m must be >= 0, "
                             f"got {self.outline_tolerance_m!r}")
        for name in ("vprime_defer_factor", "smoothing_grace_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"PlannerOptions.{name} must be >= 0, got {v!r}")
        if not (isinstance(self.max_smoothing_fallbacks, int)
                and self.max_smoothing_fallbacks >= 0):
            raise ValueError("PlannerOptions.max_smoothing_fallbacks must be an integer >= 0, "
                             f"got {self.max_smoothing_fallbacks!r}")
        if not (isinstance(self.groups_per_step, int) and self.groups_per_step >= 1):
            raise ValueError("PlannerOptions.groups_per_step must be an integer >= 1, "
                             f"got {self.groups_per_step!r}")
        if self.terminal_edges not in ("tangent", "all"):
            raise ValueError("PlannerOptions.terminal_edges must be 'tangent' or 'all', "
                             f"got {self.terminal_edges!r}")

    @classmethod
    def default(cls) -> PlannerOptions:
        """Today's planner (every departure on)."""
        return cls()

    @classmethod
    def paper(cls) -> PlannerOptions:
        """The paper's algorithm as written (every departure off)."""
        return cls(sg_diameter_r=3.0, sg_turning_discs=False, termination="paper",
                   object_order="segment", deferred_vprime=False, manoeuvre_nodes=False,
                   channel_width_m=0.0, concavity_vprime=False, groups_per_step=1,
                   directed_vprime=False, edge_pruning=False, terminal_edges="all",
                   rank_by_smoothed=False, defer_links=False, quick_route=False,
                   outline_tolerance_m=0.0)

    @classmethod
    def for_variant(cls, name: str) -> PlannerOptions:
        """The option set of a variant name ("default" or "paper")."""
        if name == "default":
            return cls.default()
        if name == "paper":
            return cls.paper()
        raise ValueError(f"unknown planner variant {name!r}; use one of {', '.join(VARIANTS)}")

    @property
    def variant(self) -> str:
        """"default" / "paper" when the options are exactly that set, else "custom"."""
        if self == PlannerOptions.default():
            return "default"
        if self == PlannerOptions.paper():
            return "paper"
        return "custom"

    def to_json(self) -> dict[str, Any]:
        return {f: getattr(self, f) for f in self.__dataclass_fields__}


# PlannerOptions fields that tune the anytime loop: the same in both variants, not departures.
LOOP_TUNING_FIELDS = frozenset({"vprime_defer_factor", "max_smoothing_fallbacks",
                                "smoothing_grace_s"})


@dataclass(frozen=True, slots=True)
class PlannerParams:
    """Planner parameters (paper §3, eq. 2: d_safe > d_min; §5.1 values as defaults).

    d_min_m:         hard clearance: no path point may come within this distance of an obstacle.
    d_safe_m:        desired clearance: the roadmap keeps this far away wherever it can.
    turn_radius_m:   minimum turn radius r of the Dubins motion model.
    buffer_quad_segs: shapely quad_segs used for every buffer (4 -> a disc is a 16-gon).
    sample_step_m:   spacing of the poses in the emitted path (<= 0.1 m by the plan format).
    sg_diameter_m:   diameter of the start/goal relief discs SG (None = max(k r, d_safe) with
                     k = options.sg_diameter_r: 4 ours, 3 the paper's §3.4 "the larger value of
                     3 * r … and d_safe"). 4 r is the smallest disc that holds both turning
                     circles of the pose, i.e. room for any Dubins approach; with 3 r a waypoint
                     beside a V′ edge, heading 38° off it, had no approach — RobotX field leg 5).
    options:         the departures from the paper (PlannerOptions; default = ours). Build a
                     named variant with `PlannerParams.for_variant("paper", d_min_m=...)`.
    """

    d_min_m: float = 1.5
    d_safe_m: float = 5.0
    turn_radius_m: float = 2.5
    buffer_quad_segs: int = 4
    sample_step_m: float = 0.05
    sg_diameter_m: float | None = None
    options: PlannerOptions = PlannerOptions()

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
        if not isinstance(self.options, PlannerOptions):
            raise TypeError("PlannerParams.options must be a PlannerOptions, "
                            f"got {type(self.options).__name__}")

    @classmethod
    def for_variant(cls, variant: str, **kw: Any) -> PlannerParams:
        """Params with the option set of a named variant ("default" or "paper")."""
        return cls(**kw, options=PlannerOptions.for_variant(variant))

    @property
    def variant(self) -> str:
        """The variant name of `options` ("default", "paper" or "custom")."""
        return self.options.variant

    @property
    def d_sg_m(self) -> float:
        """Start/goal relief diameter d_SG = max(k r, d_safe) unless set explicitly
        (k = options.sg_diameter_r: 4 ours, 3 the paper's)."""
        if self.sg_diameter_m is not None:
            return self.sg_diameter_m
        return max(self.options.sg_diameter_r * self.turn_radius_m, self.d_safe_m)


class PlanStatus(str, enum.Enum):
    """Outcome of a planning query. Expected outcomes are values, not exceptions."""

    OPTIMAL = "optimal"            # roadmap complete (anytime queue emptied), best path returned
    INTERRUPTED = "interrupted"    # a termination condition fired; best path so far returned
    NO_PATH = "no_path"            # no path exists in the roadmap
    # roadmap paths exist, but none of those tried survived smoothing (curvature <= 1/r with
    # clearance > d_min): not proof that no path exists, so not reported as no_path
    SMOOTHING_FAILED = "smoothing_failed"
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
    """A planning result. `poses` samples the final smoothed path (N, 3): x, y, heading_rad.

    cost: length of that smoothed path (m). roadmap_cost: A* cost in the roadmap R of the best
    roadmap path found (the bound c; None: none). With PlannerOptions.rank_by_smoothed the
    emitted path may come from an earlier, dearer roadmap path whose smoothed path is shorter.
    """

    status: PlanStatus
    cost: float | None
    poses: NDArray[np.float64]
    first_path_s: float | None
    total_s: float
    termination: TerminationReason = TerminationReason.COMPLETED
    stats: dict[str, int] = field(default_factory=dict)
    iterations: tuple[IterationEvent, ...] = ()
    profile: dict[str, float] = field(default_factory=dict)
    roadmap_cost: float | None = None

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
