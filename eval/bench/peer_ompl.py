"""OMPL's BIT* in the Dubins state space as a peer for `vvplan bench --peer ompl` (issue 13,
part 7): the same scenarios, the same machine, the same run.

Problem as OMPL states it: `ompl.base.DubinsStateSpace(r)` bounded by the scenario's operating
area; a state is valid when its point lies outside K = ∪ buffer(o, d_min + 2 cm) (the 2 cm cover
the polygonal buffer and the motion-check resolution, `_RESOLUTION_M`); path length objective;
`ompl.geometric.BITstar` with OMPL's defaults. BIT* is anytime without an end, so it runs for
the whole budget; it is called in `_STEP_S` slices so that the time of its first exact solution
is seen (the Python bindings take no intermediate-solution callback). The path is interpolated
to ≤ 0.1 m and certified by eval.judges.check like vvplan's (its d_min clearance is then checked
exactly). OMPL's random generator takes one seed per process (the bench's --seed, before the
first scenario), so a run reproduces as a whole when the scenarios come in the same order.

Row figures (as vvplan's rows in eval/bench/runner.py): status ("interrupted" with or without a
path: BIT* never proves optimality or no path), found, cost, first_path_s, total_s, wall_s,
overshoot_ms (wall past the budget), d_safe_share (share of the path length closer than d_safe
to an obstacle), check_ok, peak RSS of the process.
"""

from __future__ import annotations

import math
import resource
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

_RESOLUTION_M = 0.1
_K_MARGIN_M = 0.02
_STEP_S = 0.001
_SEEDED = False


def available() -> bool:
    try:
        import ompl.base  # noqa: F401
        import ompl.geometric  # noqa: F401
    except ImportError:
        return False
    return True


def plan_ompl(scenario: Any, *, budget_s: float, seed: int = 0) -> dict[str, Any]:
    """Plan `scenario` (eval.formats.plans.Scenario) with BIT* for `budget_s` seconds; a result row."""
    from eval.bench.ablation import inside_share
    from eval.judges.check import check_plan

    _seed_once(seed)
    p = scenario.params
    t_wall = time.perf_counter()
    polys = list(scenario.obstacles)
    k = (shapely.union_all(shapely.buffer(np.asarray(polys, dtype=object),
                                          p.d_min_m + _K_MARGIN_M, quad_segs=8))
         if polys else shapely.Polygon())
    shapely.prepare(k)
    problem = _OmplProblem.build(scenario, k)
    first, total_s = problem.solve(budget_s)
    found = bool(problem.pdef.hasExactSolution())
    poses, cost = problem.solution() if found else (np.empty((0, 3)), None)
    wall_s = time.perf_counter() - t_wall
    plan = {"status": "interrupted", "cost": cost, "poses": poses.tolist()}
    rep = check_plan(scenario, plan)
    return {
        "planner": "ompl_bitstar",
        "status": "interrupted",
        "found": found,
        "cost": cost,
        "first_path_s": first,
        "total_s": total_s,
        "wall_s": wall_s,
        "overshoot_ms": 1000.0 * (wall_s - budget_s),
        "d_safe_share": inside_share(poses, polys, p.d_safe_m) if found else None,
        "check_ok": bool(rep.ok),
        "check_violations": sorted({v.rule for v in rep.violations}),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def _seed_once(seed: int) -> None:
    """Quiet OMPL's log and seed its generator: once per process, before its first sample."""
    import ompl.util as ou

    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    global _SEEDED
    if not _SEEDED:
        ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)
        _SEEDED = True


@dataclass
class _OmplProblem:
    """One scenario as OMPL states it: the SimpleSetup, its problem definition, and the Python
    objects the bindings call back into (kept referenced for the setup's lifetime)."""

    ss: Any
    pdef: Any
    keep: tuple[Any, ...]

    @classmethod
    def build(cls, scenario: Any, k: Any) -> _OmplProblem:
        """Dubins space in the operating area, valid outside `k`, BIT*, path length objective."""
        import ompl.base as ob
        import ompl.geometric as og

        p = scenario.params
        space = ob.DubinsStateSpace(p.turn_radius_m)
        bounds = ob.RealVectorBounds(2)
        x0, y0, x1, y1 = scenario.bounds
        bounds.setLow(0, x0)
        bounds.setLow(1, y0)
        bounds.setHigh(0, x1)
        bounds.setHigh(1, y1)
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)

        def valid(state: Any) -> bool:
            return not shapely.contains_xy(k, state.getX(), state.getY())

        ss.setStateValidityChecker(valid)
        start, goal = space.allocState(), space.allocState()
        for st, pose in ((start, scenario.start), (goal, scenario.goal)):
            st.setX(pose.x)
            st.setY(pose.y)
            st.setYaw(pose.heading_rad)
        ss.setStartAndGoalStates(start, goal)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(_RESOLUTION_M / max(space.getMaximumExtent(), 1e-9))
        ss.setPlanner(og.BITstar(si))
        pdef = ss.getProblemDefinition()
        pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
        ss.setup()
        return cls(ss=ss, pdef=pdef, keep=(space, bounds, valid, start, goal, si))

    def solve(self, budget_s: float) -> tuple[float | None, float]:
        """Run BIT* for the whole budget in `_STEP_S` slices: (first exact solution s, total s)."""
        first: float | None = None
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < budget_s:
            self.ss.solve(min(_STEP_S, max(budget_s - (time.perf_counter() - t0), 1e-4)))
            if first is None and self.pdef.hasExactSolution():
                first = time.perf_counter() - t0
        return first, time.perf_counter() - t0

    def solution(self) -> tuple[np.ndarray, float]:
        """The solution path interpolated to <= 0.1 m as (N, 3) poses, and its length."""
        path = self.ss.getSolutionPath()
        path.interpolate(max(2, int(math.ceil(path.length() / 0.09)) + 1))
        poses = np.array([[s.getX(), s.getY(), s.getYaw()] for s in
                          (path.getState(i) for i in range(path.getStateCount()))])
        return poses, float(np.hypot(*np.diff(poses[:, :2], axis=0).T).sum())
