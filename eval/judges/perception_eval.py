"""Perceived obstacle maps measured against a truth file (eval/formats/truth.py).

Which objects count ("considered"):
  - a true object is considered when its footprint is within radius_m (40 m) of the vessel's
    track up to the map time AND it was in view: at least min_returns lidar returns (after the
    range and self-return filters, before the height band) landed within view_margin_m of its
    footprint during the pass. Without return counts every object near the track is considered.
  - a detection is considered when its polygon is within radius_m of the same track.
Matching: detection d matches true object o when d intersects o's footprint grown by
match_margin_m (0.5 m). Many-to-one is allowed (a dock seen in parts).
  recall    = considered true objects with ≥ 1 matching detection / considered true objects
  precision = considered detections matching some true object / considered detections
              (a detection made of spray or hull returns matches nothing)
  centroid error = distance between the centroid of the union of an object's matching
              (simplified) polygons and its footprint's centroid
  contained = footprint ⊆ union of matching polygons grown by contain_margin_m (0.2 m);
              `excess_m` is how far the footprint pokes out of the ungrown union (0 if inside)
Oversize: how far an object's detection reaches beyond its footprint (max over its outline).
Concavity intrusion: how far detections reach into a footprint's pockets (convex hull minus
footprint: the dock bays), which must stay open for the docking plan; pocket widths: the
narrowest pocket's true width and the width the detections leave free (inscribed circles).
Simplification: vertex reduction 1 − Σ simplified / Σ raw over all detections, the largest
Hausdorff distance (densified to 0.05 m) between each raw outline and its simplification, and
the largest outward distance (how far a simplified polygon reaches beyond its raw outline:
perception.segment.outward_distance), which the simplification tolerance bounds.
Phantoms: the smallest distance of a false positive to the vessel's own track (a phantom within
d_min of the track blocks the vessel's start); vertices per true object (its matching polygons).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString, Point, Polygon

from perception.params import PerceptionParams
from perception.types import ObstacleMap, PerceptionRun

DEFAULT_THRESHOLDS = {
    "recall": 0.98,
    "precision": 0.98,
    "median_centroid_error_m": 0.15,
    "containment_rate": 1.0,
}


@dataclass(frozen=True)
class ObjectResult:
    truth_id: str
    kind: str
    distance_to_track_m: float
    n_returns: int | None
    considered: bool
    detected_ids: tuple[int, ...]
    centroid_error_m: float | None
    contained: bool | None
    excess_m: float | None
    concavity_intrusion_m: float | None = None
    pocket_width_true_m: float | None = None
    pocket_width_free_m: float | None = None
    oversize_m: float | None = None
    n_vertices: int | None = None


@dataclass(frozen=True)
class PerceptionMetrics:
    stamp_ns: int
    n_truth: int
    n_truth_considered: int
    n_detected: int
    n_detected_considered: int
    recall: float
    precision: float
    median_centroid_error_m: float | None
    max_centroid_error_m: float | None
    containment_rate: float
    max_excess_m: float | None
    max_concavity_intrusion_m: float | None
    min_pocket_width_free_m: float | None
    median_oversize_m: float | None
    vertex_reduction: float
    n_vertices_raw: int
    n_vertices_simplified: int
    max_simplify_hausdorff_m: float
    simplify_tolerance_m: float | None
    false_positive_ids: tuple[int, ...]
    missed_truth_ids: tuple[str, ...]
    objects: tuple[ObjectResult, ...] = field(default=())
    settings: dict[str, float] = field(default_factory=dict)
    max_simplify_outward_m: float = 0.0
    max_simplify_tolerance_used_m: float | None = None  # the largest an object's vertex budget needed
    simplify_excess_m: float = 0.0  # max over objects of (outward reach - its own tolerance)
    min_false_positive_track_distance_m: float | None = None
    all_valid: bool = True

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def violations(self, thresholds: dict[str, float] | None = None) -> list[str]:
        """Human-readable failures against the acceptance thresholds (default: the brief's)."""
        th = DEFAULT_THRESHOLDS if thresholds is None else thresholds
        out = []
        if self.recall < th["recall"]:
            out.append(f"recall {self.recall:.3f} < {th['recall']} (missed: {', '.join(self.missed_truth_ids)})")
        if self.precision < th["precision"]:
            out.append(
                f"precision {self.precision:.3f} < {th['precision']} (false positives: "
                f"{', '.join(map(str, self.false_positive_ids))})"
            )
        med = self.median_centroid_error_m
        if med is not None and med > th["median_centroid_error_m"]:
            out.append(f"median centroid error {med:.3f} m > {th['median_centroid_error_m']} m")
        if self.containment_rate < th["containment_rate"]:
            bad = [o.truth_id for o in self.objects if o.considered and o.contained is False]
            out.append(
                f"containment {self.containment_rate:.3f} < {th['containment_rate']} "
                f"(not inside their polygon + {self.settings.get('contain_margin_m')} m: {', '.join(bad)})"
            )
        tol = self.simplify_tolerance_m
        if tol is not None and self.simplify_excess_m > 1e-6:
            out.append(f"a simplified outline reaches {self.simplify_excess_m:.3f} m farther beyond the "
                       f"raw one than its tolerance (task {tol} m)")
        if not self.all_valid:
            out.append("a perceived polygon is invalid (shapely is_valid)")
        return out


def _track_geometry(track_xy: NDArray[np.float64]) -> Any:
    xy = np.asarray(track_xy, dtype=np.float64).reshape(-1, 2)
    if xy.shape[0] == 0:
        return None
    if xy.shape[0] == 1:
        return Point(xy[0])
    return LineString(xy)


class ReturnCounter:
    """Counts lidar returns within view_margin_m of each true footprint (STRtree, vectorised).
    Feed it world points (N, >=2) scan by scan with add()."""

    def __init__(self, footprints: Sequence[Polygon], *, view_margin_m: float = 0.3):
        self.view_margin_m = view_margin_m
        self._grown = np.array([shapely.buffer(f, view_margin_m) for f in footprints], dtype=object)
        self._tree = shapely.STRtree(self._grown) if len(self._grown) else None
        self.counts = np.zeros(len(footprints), np.int64)

    def add(self, world_xy: NDArray[np.float64]) -> None:
        if self._tree is None or world_xy.shape[0] == 0:
            return
        pts = shapely.points(np.asarray(world_xy)[:, :2])
        _, obj = self._tree.query(pts, predicate="intersects")
        if obj.size:
            self.counts += np.bincount(obj, minlength=self.counts.shape[0])


def evaluate_map(
    obstacle_map: ObstacleMap,
    truth_obstacles: Iterable[Any],
    *,
    track_xy: NDArray[np.float64],
    n_returns: Sequence[int] | NDArray[np.int64] | None = None,
    radius_m: float = 40.0,
    min_returns: int = 5,
    match_margin_m: float = 0.5,
    contain_margin_m: float = 0.2,
    simplify_tolerance_m: float | None = None,
) -> PerceptionMetrics:
    """Score one map (see module docstring). truth_obstacles: objects with .id, .kind, .polygon
    (eval.formats.truth.TruthObstacle); n_returns aligned with them (ReturnCounter.counts)."""
    truth = list(truth_obstacles)
    track = _track_geometry(track_xy)
    dets = list(obstacle_map.obstacles)
    det_polys = np.array([o.polygon for o in dets], dtype=object)
    tru_polys = np.array([t.polygon for t in truth], dtype=object)
    t_dist = _distance_to_track(tru_polys, track)
    d_dist = _distance_to_track(det_polys, track)
    d_cons = d_dist <= radius_m
    det_matched, by_truth = _matches(det_polys, tru_polys, match_margin_m)
    objects = [
        _score_object(t, sorted(by_truth.get(j, [])), dets, det_polys,
                      distance_m=t_dist[j],
                      n_returns=None if n_returns is None else int(n_returns[j]),
                      radius_m=radius_m, min_returns=min_returns,
                      contain_margin_m=contain_margin_m)
        for j, t in enumerate(truth)
    ]
    fp_idx = np.flatnonzero(d_cons & ~det_matched)
    fp = tuple(dets[i].id for i in fp_idx)
    return PerceptionMetrics(
        stamp_ns=obstacle_map.stamp_ns,
        n_truth=len(truth),
        n_detected=len(dets),
        min_false_positive_track_distance_m=(
            float(np.min(d_dist[fp_idx])) if fp_idx.size and track is not None else None),
        simplify_tolerance_m=simplify_tolerance_m,
        false_positive_ids=fp,
        objects=tuple(objects),
        settings={
            "radius_m": radius_m,
            "min_returns": min_returns,
            "match_margin_m": match_margin_m,
            "contain_margin_m": contain_margin_m,
        },
        **_detection_scores(objects, n_det_cons=int(d_cons.sum()), n_fp=len(fp)),
        **_simplification_scores(dets, simplify_tolerance_m),
    )


def _distance_to_track(polys: NDArray[Any], track: Any) -> NDArray[np.float64]:
    """Each polygon's distance to the track (inf for all without a track)."""
    if track is None or len(polys) == 0:
        return np.full(len(polys), np.inf if track is None else 0.0)
    return shapely.distance(polys, track)


def _matches(det_polys: NDArray[Any], tru_polys: NDArray[Any], match_margin_m: float
             ) -> tuple[NDArray[np.bool_], dict[int, list[int]]]:
    """Detection d matches truth t when d intersects t's footprint grown by match_margin_m:
    (which detections match anything, truth index -> its matching detection indices)."""
    match_pairs: list[tuple[int, int]] = []
    if len(det_polys) and len(tru_polys):
        grown = shapely.buffer(tru_polys, match_margin_m)
        tree = shapely.STRtree(grown)
        di, ti = tree.query(det_polys, predicate="intersects")
        match_pairs = list(zip(di.tolist(), ti.tolist(), strict=True))
    det_matched = np.zeros(len(det_polys), bool)
    by_truth: dict[int, list[int]] = {}
    for d, t in match_pairs:
        det_matched[d] = True
        by_truth.setdefault(t, []).append(d)
    return det_matched, by_truth


def _score_object(t: Any, ds: list[int], dets: list[Any], det_polys: NDArray[Any], *,
                  distance_m: float, n_returns: int | None, radius_m: float, min_returns: int,
                  contain_margin_m: float) -> ObjectResult:
    """One true object against the union of its matching detections `ds` (indices in dets)."""
    in_view = n_returns is None or n_returns >= min_returns
    considered = bool(distance_m <= radius_m and in_view)
    err = contained = excess = intrusion = pocket_true = pocket_free = oversize = None
    n_vert = None
    if ds:
        n_vert = sum(len(det_polys[d].exterior.coords) - 1 for d in ds)
        union = shapely.union_all(det_polys[ds])
        c_det = union.centroid
        c_tru = t.polygon.centroid
        err = float(np.hypot(c_det.x - c_tru.x, c_det.y - c_tru.y))
        contained = bool(union.buffer(contain_margin_m, quad_segs=8).covers(t.polygon))
        outside = t.polygon.difference(union)
        excess = 0.0 if outside.is_empty else _max_distance_outside(outside, union)
        intrusion = _concavity_intrusion(t.polygon, union)
        pocket_true, pocket_free = _pocket_widths(t.polygon, union)
        oversize = _max_distance_outside(union.difference(t.polygon), t.polygon)
    return ObjectResult(
        truth_id=str(t.id),
        kind=str(getattr(t, "kind", "")),
        distance_to_track_m=float(distance_m),
        n_returns=n_returns,
        considered=considered,
        detected_ids=tuple(dets[d].id for d in ds),
        centroid_error_m=err,
        contained=contained,
        excess_m=excess,
        concavity_intrusion_m=intrusion,
        pocket_width_true_m=pocket_true,
        pocket_width_free_m=pocket_free,
        oversize_m=oversize,
        n_vertices=n_vert,
    )


def _detection_scores(objects: list[ObjectResult], *, n_det_cons: int, n_fp: int
                      ) -> dict[str, Any]:
    """The PerceptionMetrics fields over the considered objects: recall, precision, centroid
    errors, containment, pockets, oversize, the missed objects."""
    cons = [o for o in objects if o.considered]
    hit = [o for o in cons if o.detected_ids]
    errs = [o.centroid_error_m for o in hit if o.centroid_error_m is not None]
    excesses = [o.excess_m for o in hit if o.excess_m is not None]
    n_contained = sum(int(bool(o.contained)) for o in hit)
    return {
        "n_truth_considered": len(cons),
        "n_detected_considered": n_det_cons,
        "recall": len(hit) / len(cons) if cons else 1.0,
        "precision": (n_det_cons - n_fp) / n_det_cons if n_det_cons else 1.0,
        "median_centroid_error_m": float(np.median(errs)) if errs else None,
        "max_centroid_error_m": float(np.max(errs)) if errs else None,
        "containment_rate": n_contained / len(hit) if hit else 1.0,
        "max_excess_m": float(np.max(excesses)) if excesses else None,
        "max_concavity_intrusion_m": max(
            (o.concavity_intrusion_m for o in cons if o.concavity_intrusion_m is not None),
            default=None),
        "min_pocket_width_free_m": min(
            (o.pocket_width_free_m for o in cons if o.pocket_width_free_m is not None),
            default=None),
        "median_oversize_m": _median([o.oversize_m for o in cons if o.oversize_m is not None]),
        "missed_truth_ids": tuple(o.truth_id for o in cons if not o.detected_ids),
    }


def _simplification_scores(dets: list[Any], simplify_tolerance_m: float | None
                           ) -> dict[str, Any]:
    """The PerceptionMetrics fields on the simplified outlines against the raw ones: vertex
    counts and reduction, Hausdorff and outward distances, the tolerances used, validity."""
    from perception.segment import outward_distance

    raw_v = sum(len(o.raw_polygon.exterior.coords) - 1 for o in dets)
    simp_v = sum(len(o.polygon.exterior.coords) - 1 for o in dets)
    haus = max(
        (float(shapely.hausdorff_distance(o.raw_polygon.exterior, o.polygon.exterior, densify=0.05))
         for o in dets),
        default=0.0,
    )
    outward = max((outward_distance(o.polygon, o.raw_polygon) for o in dets), default=0.0)
    # Beyond the tolerance each polygon was simplified with (the budget may have grown it).
    over = max((outward_distance(o.polygon, o.raw_polygon)
                - (o.simplify_tolerance_m if o.simplify_tolerance_m is not None else (simplify_tolerance_m or 0.0))
                for o in dets), default=0.0)
    used_tol = max((o.simplify_tolerance_m for o in dets if o.simplify_tolerance_m is not None), default=None)
    return {
        "vertex_reduction": 1.0 - simp_v / raw_v if raw_v else 0.0,
        "n_vertices_raw": raw_v,
        "n_vertices_simplified": simp_v,
        "max_simplify_hausdorff_m": haus,
        "max_simplify_outward_m": outward,
        "max_simplify_tolerance_used_m": used_tol,
        "simplify_excess_m": over,
        "all_valid": all(bool(o.polygon.is_valid) for o in dets),
    }


def _concavity_intrusion(footprint: Polygon, detected: Any) -> float | None:
    """How far (m) the detection reaches into the footprint's concavities (convex hull minus
    footprint, e.g. the dock bays); None for a convex footprint."""
    pockets = footprint.convex_hull.difference(footprint)
    if pockets.area < 0.05:
        return None
    inside = detected.intersection(pockets)
    if inside.is_empty:
        return 0.0
    pts = shapely.get_coordinates(shapely.segmentize(inside, 0.05))
    return float(np.max(shapely.distance(shapely.points(pts), footprint)))


def _pocket_widths(footprint: Polygon, detected: Any) -> tuple[float | None, float | None]:
    """The pocket (≥ 1 m², e.g. a dock bay) of the footprint that the detections leave least
    room in: its true width and the width left free (diameters of largest inscribed circles)."""
    pockets = footprint.convex_hull.difference(footprint)
    best: tuple[float | None, float | None] = (None, None)
    for p in getattr(pockets, "geoms", [pockets]):
        if p.is_empty or p.area < 1.0:
            continue
        true_w = 2.0 * float(shapely.maximum_inscribed_circle(p).length)
        free = p.difference(detected)
        free_w = 0.0 if free.is_empty else 2.0 * max(
            float(shapely.maximum_inscribed_circle(g).length) for g in getattr(free, "geoms", [free])
        )
        if best[1] is None or free_w < best[1]:
            best = (true_w, free_w)
    return best


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def _max_distance_outside(outside: Any, union: Any) -> float:
    """Largest distance from a point of `outside` (densified to 0.05 m) to `union`."""
    pts = shapely.get_coordinates(shapely.segmentize(outside, 0.05))
    if pts.shape[0] == 0:
        return 0.0
    return float(np.max(shapely.distance(shapely.points(pts), union)))


@dataclass(frozen=True)
class LogEvaluation:
    """A perception pass over a log scored against its truth file."""

    run: PerceptionRun
    metrics: PerceptionMetrics
    stamp_ns: int
    t_s: float


def evaluate_log(
    log_path: str | Path,
    *,
    tasks_path: str | Path | None = None,
    truth_path: str | Path | None = None,
    params: PerceptionParams | None = None,
    at_s: float | None = None,
    radius_m: float = 40.0,
    min_returns: int = 5,
) -> LogEvaluation:
    """Run perceive_scans over a log (through the job seam, eval.job) (map at at_s seconds after the first message, default: the
    end) and score it with evaluate_map; the vessel track is the truth trajectory up to that
    time, and "in view" counts returns with an auxiliary mapper (same filters minus height)."""
    from eval.errors import InputError
    from eval.formats.truth import load_truth, truth_file_for
    from eval.job import open_job, perception_params_for, resolve_tasks_path
    from eval.tasks import load_tasks
    from perception import ObstacleMapper, perceive_scans

    tp = resolve_tasks_path(Path(log_path), tasks_path, required=True)
    assert tp is not None  # required=True raises instead
    rp = truth_path or truth_file_for(log_path)
    if rp is None:
        raise InputError("no truth file beside the log; pass --truth", path=str(log_path))
    if params is None:  # the task file's declared sensors and d_min (eval.job.perception_params_for)
        params = perception_params_for(load_tasks(tp))
    truth = load_truth(rp)
    with open_job(log_path, tasks_path=tp, perception_params=params) as job:
        aux = ObstacleMapper(params, vessel_from_sensor={})
        counter = ReturnCounter(truth.polygons())
        track = job.track

        def on_scan(scan: Any, _pts: Any) -> None:
            if scan.frame_id not in aux.sensors:
                aux.add_sensor(scan.frame_id, job.vessel_from_scan(scan))
            counter.add(aux.world_points(scan, track.world_from_vessel(scan.stamp_ns),
                                         height_filter=False))

        start_ns = job.start_ns
        snaps = () if at_s is None else (start_ns + int(round(at_s * 1e9)),)
        run = perceive_scans(job.posed_scans(), vessel_from_sensor=job.vessel_from_scan,
                             params=params, snapshot_ns=snaps, on_scan=on_scan)
    omap = run.snapshots[0] if snaps else run.final
    t_s = (omap.stamp_ns - start_ns) * 1e-9
    traj = np.asarray(truth.trajectory, dtype=np.float64).reshape(-1, 4)
    traj = traj[traj[:, 0] <= t_s + 1e-6]
    metrics = evaluate_map(
        omap, truth.obstacles, track_xy=traj[:, 1:3], n_returns=counter.counts,
        radius_m=radius_m, min_returns=min_returns,
        simplify_tolerance_m=params.simplify_tolerance_m,
    )
    return LogEvaluation(run=run, metrics=metrics, stamp_ns=omap.stamp_ns, t_s=t_s)
