"""Planning one request on one obstacle map: the planner parameters and budget of a task file,
the planning bounds, the chain of poses a request visits, the planner call per leg and the
concatenated plan. Shared by the replay pipeline (eval.pipeline) and replanning (eval.replan);
it knows nothing of logs, run folders or recordings.

`ReusingPlanner` is the real planner as a PlanFn: it keeps one planner.api.VVPlanner per
obstacle set, so the legs of a waypoint request and replans on an unchanged map share what the
planner built.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from eval.errors import InputError
from planner.termination import Deadline, TerminationCondition
from planner.types import PlannerParams, PlanResult, PlanStatus, Pose2D, TerminationReason

PlanFn = Callable[..., PlanResult]


class ReusingPlanner:
    """The real planner as a PlanFn that keeps one planner.api.VVPlanner per obstacle set, so
    the legs of a waypoint request (same map) share its buffers and groups, as the planner's
    design intends; a different obstacle list, params or bounds builds a new one."""

    def __init__(self) -> None:
        self._obstacles: list[Any] | None = None
        self._key: tuple[Any, ...] | None = None
        self._vv: Any = None

    def __call__(
        self,
        obstacles: Sequence[Any],
        start: Pose2D,
        goal: Pose2D,
        *,
        params: PlannerParams,
        mode: str = "anytime",
        termination: TerminationCondition | None = None,
        bounds: tuple[float, float, float, float] | None = None,
        on_iteration: Callable[..., None] | None = None,
        on_snapshot: Callable[..., None] | None = None,
    ) -> PlanResult:
        from planner.api import VVPlanner

        obstacles = list(obstacles)
        same = (
            self._obstacles is not None
            and len(self._obstacles) == len(obstacles)
            and all(a is b for a, b in zip(self._obstacles, obstacles, strict=True))
            and self._key == (params, bounds)
        )
        if not same:
            self._vv = VVPlanner(obstacles, params, bounds=bounds)
            self._obstacles = obstacles
            self._key = (params, bounds)
        return self._vv.plan(
            start,
            goal,
            mode=mode,
            termination=termination,
            on_iteration=on_iteration,
            on_snapshot=on_snapshot,
        )


@dataclass(frozen=True)
class RequestPlan:
    """The outcome of one request: the plan-format dict written to plans/<name>.json, the
    resolved start/goal and the per-leg planner results (one leg unless waypoints)."""

    name: str
    plan: dict[str, Any]
    start: Pose2D
    goal: Pose2D
    chain: tuple[Pose2D, ...]
    legs: tuple[PlanResult, ...]

    @property
    def found(self) -> bool:
        return bool(self.plan["poses"])


def planner_params(
    params: Mapping[str, Any], *, source: str, variant: str = "default"
) -> PlannerParams:
    """PlannerParams from a task file's params (d_min, d_safe, turn_radius; defaults §5.1) with
    the option set of `variant`."""
    kw: dict[str, float] = {}
    for key, attr in (
        ("d_min", "d_min_m"),
        ("d_safe", "d_safe_m"),
        ("turn_radius", "turn_radius_m"),
    ):
        if params.get(key) is not None:
            kw[attr] = float(params[key])
    try:
        return PlannerParams.for_variant(variant, **kw)
    except ValueError as exc:
        raise InputError(str(exc), path=source, field="params") from exc


def budget_seconds(config_budget_ms: float | None, params: Mapping[str, Any]) -> float | None:
    """Budget in seconds (None = run to completion): the flag wins over the task file."""
    ms = config_budget_ms if config_budget_ms is not None else params.get("budget_ms")
    if ms is None:
        return None
    ms = float(ms)
    if not ms >= 0:
        raise InputError(f"planning budget must be >= 0 ms, got {ms}", field="budget_ms")
    if ms == 0 or math.isinf(ms):
        return None
    return ms / 1e3


def plan_bounds(
    poses: Sequence[Pose2D], obstacles: Sequence[Any], *, margin_m: float
) -> tuple[float, float, float, float]:
    """Axis-aligned operating area: bbox of the poses and obstacles, grown by margin_m."""
    xy = np.array([[p.x, p.y] for p in poses], dtype=np.float64).reshape(-1, 2)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    if len(obstacles):
        b = shapely.bounds(np.asarray(list(obstacles), dtype=object))
        b = b[np.isfinite(b).all(axis=1)]
        if len(b):
            lo = np.minimum(lo, b[:, :2].min(axis=0))
            hi = np.maximum(hi, b[:, 2:].max(axis=0))
    return (
        float(lo[0] - margin_m),
        float(lo[1] - margin_m),
        float(hi[0] + margin_m),
        float(hi[1] + margin_m),
    )


def _same_pose(a: Pose2D, b: Pose2D, tol: float = 1e-6) -> bool:
    dh = (a.heading_rad - b.heading_rad + math.pi) % (2 * math.pi) - math.pi
    return abs(a.x - b.x) <= tol and abs(a.y - b.y) <= tol and abs(dh) <= tol


def request_chain(request: Any, start: Pose2D) -> tuple[Pose2D, ...]:
    """The poses a request visits: (start, goal), or for waypoints [start,] w0, w1, ... (start is
    prepended only when it differs from w0)."""
    if request.waypoints:
        wps = tuple(Pose2D.from_seq(w) for w in request.waypoints)
        return wps if _same_pose(start, wps[0]) else (start, *wps)
    if request.goal is None:
        raise InputError(
            f"request {request.name!r} has neither goal nor waypoints", field="requests"
        )
    return (start, Pose2D.from_seq(request.goal))


def _termination(budget_s: float | None) -> TerminationCondition | None:
    return None if budget_s is None else Deadline(budget_s)


_STATUS_RANK = {
    PlanStatus.OPTIMAL: 0,
    PlanStatus.INTERRUPTED: 1,
    PlanStatus.NO_PATH: 2,
    PlanStatus.INVALID_START: 3,
    PlanStatus.INVALID_GOAL: 3,
}


def concatenate_legs(legs: Sequence[PlanResult], chain: Sequence[Pose2D]) -> dict[str, Any]:
    """One plan-format dict from consecutive legs (leg k goes chain[k] -> chain[k+1]).

    poses: leg poses joined, dropping each later leg's first pose (= the previous leg's last
    pose, the shared waypoint); cost and times are sums (first_path_s = the sum of the legs'
    times to a first path); status: optimal if all legs are optimal, interrupted if all found a
    path, otherwise the first leg without a path gives the status (no_path, invalid_*, or
    interrupted = the budget ran out before a first path) with no poses and cost null. Iterations are
    numbered on across legs, t_s offset by the earlier legs' total time, and carry "leg"."""
    if len(legs) != len(chain) - 1 or not legs:
        raise ValueError("concatenate_legs: need len(chain) - 1 >= 1 legs")
    found = all(r.found for r in legs)
    if found:
        poses = _joined_poses(legs)
        cost: float | None = float(sum(float(r.cost or 0.0) for r in legs))
        status = (
            PlanStatus.INTERRUPTED
            if any(r.status == PlanStatus.INTERRUPTED for r in legs)
            else PlanStatus.OPTIMAL
        )
        fps = [r.first_path_s for r in legs if r.first_path_s is not None]
        first_path_s = float(sum(fps)) if len(fps) == len(legs) else None
    else:
        poses = np.zeros((0, 3))
        cost = None
        status = next(r.status for r in legs if not r.found)
        first_path_s = None
    termination = max((r.termination for r in legs), key=lambda t: t != TerminationReason.COMPLETED)
    stats: dict[str, int] = {}
    for r in legs:
        for name, v in r.stats.items():
            stats[name] = stats.get(name, 0) + int(v)
    iterations, leg_info = _iterations_and_legs(legs, chain, found=found)
    return {
        "status": status.value,
        "cost": cost,
        "poses": [[float(a), float(b), float(c)] for a, b, c in poses],
        "timing": {"first_path_s": first_path_s, "total_s": float(sum(r.total_s for r in legs))},
        "stats": stats,
        "iterations": iterations,
        "termination": termination.value,
        "legs": leg_info,
    }


def _joined_poses(legs: Sequence[PlanResult]) -> np.ndarray:
    """The legs' poses end to end, each later leg's first pose (the shared waypoint) once."""
    parts = [np.asarray(legs[0].poses, dtype=np.float64).reshape(-1, 3)]
    for r in legs[1:]:
        p = np.asarray(r.poses, dtype=np.float64).reshape(-1, 3)
        prev = parts[-1][-1]
        if len(p) and np.allclose(p[0, :2], prev[:2], atol=1e-6):
            p = p[1:]
        parts.append(p)
    return np.concatenate(parts)


def _iterations_and_legs(
    legs: Sequence[PlanResult], chain: Sequence[Pose2D], *, found: bool
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The legs' iterations numbered on (t_s offset by the earlier legs' total time, with
    "leg") and one summary per leg (with its range of the joined poses when all found one)."""
    iterations: list[dict[str, Any]] = []
    t_off = 0.0
    it_off = 0
    leg_info: list[dict[str, Any]] = []
    i0 = 0
    for k, r in enumerate(legs):
        for ev in r.iterations:
            iterations.append(
                {
                    "iteration": it_off + ev.iteration,
                    "t_s": t_off + ev.t_s,
                    "cost": ev.cost,
                    "objects_added": ev.objects_added,
                    "nodes": ev.nodes,
                    "edges": ev.edges,
                    "leg": k,
                }
            )
        a = 0 if k == 0 else i0 - 1  # the shared waypoint pose belongs to both legs
        leg_info.append(
            {
                "leg": k,
                "from": list(chain[k].as_tuple()),
                "to": list(chain[k + 1].as_tuple()),
                "status": r.status.value,
                "termination": r.termination.value,
                "cost": None if r.cost is None else float(r.cost),
                "timing": {"first_path_s": r.first_path_s, "total_s": r.total_s},
                "stats": {kk: int(v) for kk, v in r.stats.items()},
                "pose_range": [a, a + len(r.poses)] if found else None,
            }
        )
        i0 = a + len(r.poses)
        t_off += r.total_s
        it_off += len(r.iterations)
    return iterations, leg_info


def plan_request(
    request: Any,
    *,
    obstacles: Sequence[Any],
    start: Pose2D,
    params: PlannerParams,
    budget_s: float | None,
    bounds: tuple[float, float, float, float] | None,
    planner: PlanFn,
) -> RequestPlan:
    """Plan one request (see module docstring). Timed runs have no callbacks."""
    chain = request_chain(request, start)
    legs: list[PlanResult] = []
    for a, b in zip(chain[:-1], chain[1:], strict=True):
        legs.append(
            planner(
                list(obstacles),
                a,
                b,
                params=params,
                mode="anytime",
                termination=_termination(budget_s),
                bounds=bounds,
            )
        )
    if request.waypoints:
        plan = concatenate_legs(legs, chain)
    else:
        r = legs[0]
        plan = r.to_json()
        plan["termination"] = r.termination.value
    return RequestPlan(
        name=request.name, plan=plan, start=chain[0], goal=chain[-1], chain=chain, legs=tuple(legs)
    )


