"""Perception parameters (after Thompson, Coyle & Brown 2019; their exact values are not public).

Every default below was chosen for the shipped RobotX 2018 scenes (16-ft WAM-V, four 16-beam
lidars at 10 Hz, buoys Ø 0.43–0.99 m, cans r 0.13 m, an H-shaped dock with 3.2 m bays) and is
justified next to the field; the figures behind them are in scripts/bench_perception.py.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, Literal

Segmentation = Literal["components", "dbscan"]


@dataclass(frozen=True)
class PerceptionParams:
    """Lidar → obstacle-polygon parameters. Lengths in metres, times in seconds."""

    # --- grid -----------------------------------------------------------------------------
    cell_size_m: float = 0.2
    """Occupancy cell edge. 0.2 m: below the smallest object (a can, Ø 0.26 m), quantises
    centroids to ≤ 0.1 m, and leaves a 3.2 m dock bay 16 cells wide."""
    tile_cells: int = 64
    """Cells per tile edge (a 64 × 64 tile of 0.2 m cells covers 12.8 m × 12.8 m). Tiles are
    allocated only where returns land and freed when their evidence has decayed."""
    keep_radius_m: float = 150.0
    """Tiles whose nearest point is farther than this from the vessel are dropped (bounds
    memory on long logs; beyond max_range_m no new evidence can arrive anyway)."""

    # --- per-scan point filters ---------------------------------------------------------
    min_range_m: float = 1.0
    """Returns closer to the sensor than this are dropped (lens/housing returns)."""
    max_range_m: float = 80.0
    """Returns farther than this are dropped: beyond it a 16-beam lidar's rings are > 2.8 m
    apart, so small objects are hit only sporadically; the evaluation radius is 40 m."""
    vessel_length_m: float = 4.9
    """Hull footprint length (x, base_link at its centre). 16-ft WAM-V per VRX."""
    vessel_width_m: float = 2.4
    """Hull footprint width (y)."""
    self_margin_m: float = 0.6
    """Margin around the hull box inside which every return is a self-return (pontoons,
    thrusters, mast, antennas, crew)."""
    wake_length_m: float = 15.0
    """Low returns (below wake_max_height_m) in the vessel's own wake are dropped like self
    returns: the wedge from the stern (x = −vessel_length_m / 2) back this far, widening from
    the hull width at the Kelvin wedge's tan 19.47° = 0.354 per metre. The wake is re-hit scan
    after scan while the vessel drives on, so free space cannot clear it in time; an object
    passed earlier keeps its evidence (its returns there still block rays). 0: no wake mask."""
    wake_max_height_m: float = 0.5
    """Wake crests and foam stand below this above the waterline."""
    waterline_z_m: float = 0.0
    """z of the water surface in the vessel frame (base_link). Heights are measured from it,
    with roll and pitch removed, so the GPS altitude never enters the height band."""
    min_height_m: float = 0.15
    """Returns lower than this above the waterline are water surface / wave tops / spray
    lying on the water. Buoys and the 0.4 m dock stand higher than this."""
    max_height_m: float = 4.0
    """Returns higher than this are dropped (birds, overhanging structure)."""
    near_field_m: float = 8.0
    """Inside this horizontal distance from the vessel, spray is common ..."""
    near_field_min_height_m: float = 0.15
    """... so the lower height limit can be raised here (default: the same as min_height_m;
    persistence already removes spray in the shipped logs)."""

    # --- evidence accumulation --------------------------------------------------------------
    hit_evidence: float = 1.0
    """Evidence a cell gains from one scan with ≥ 1 return in it (per scan, not per point,
    so dense near-field clouds do not dominate)."""
    occupied_evidence: float = 3.0
    """A cell is occupied when the evidence in its support window (support_radius_m) reaches
    this: ≥ 3 scans hit it or its neighbours within about one half-life. This is the
    persistence test that removes spray, which lands on random cells once."""
    support_radius_m: float = 0.4
    """Half-width of the square window summed by the persistence test (0.4 m: 5 × 5 cells).
    A single 0.2 m cell is too small for flat surfaces: the dock top is sampled by sparse rings
    and most of its cells are hit once or twice in a pass (measured on the shipped dock log:
    per-cell tests broke the dock into 39 fragments)."""
    max_evidence: float = 40.0
    """Evidence saturates here, so an object seen for a long time outlives its last sighting
    by half_life_s · log2(max/occupied) ≈ 224 s and no longer."""
    half_life_s: float = 60.0
    """Evidence halves every half_life_s seconds (decay of old evidence)."""
    prune_interval_s: float = 5.0
    """How often decayed cells are cleared and empty or distant tiles freed."""

    # --- free space: ray-cast misses (perception.freespace) -----------------------------------
    free_space: bool = True
    """Rays that cross a cell's column (between the water and the highest return seen in the
    cell) without a return there are evidence against it: evidence becomes a clamped log-odds,
    +hit_evidence per scan with a return, −miss_evidence per scan whose rays crossed it, in
    [0, max_evidence]. Transient clutter (spray, wake, birds) returns once and is then seen
    through; a buoy or dock returns scan after scan. False: hits and decay only (the old grid)."""
    miss_evidence: float = 1.0
    """Evidence one scan's miss takes from a cell: one scan seeing through a cell cancels a
    hit. Chosen on the noise matrix's tuning seeds 1-10 only (scripts/bench_noise_matrix.py,
    harshest row, dock + field, 20 maps): 0.5 (l_hit ≈ 2 l_miss, the usual ratio) left spray
    phantoms in 2 maps, 1.0 in none with confirm_s 3 s; recall unchanged (1.0)."""
    miss_range_m: float = 40.0
    """Misses are cast only to cells within this horizontal distance of the sensor (clutter
    lies within 30 m; the evaluation radius is 40 m; beyond it a 16-beam lidar's rings cross
    a 0.5 m buoy's column rarely)."""
    miss_azimuth_bin_deg: float = 1.0
    """The scan's range image bins azimuth this coarsely (a bin's range is its nearest return):
    coarser than the lidars' 0.2-0.4° steps so that an empty bin means no ray of it returned."""
    miss_margin_m: float = 0.3
    """A ray is a miss for a cell only if it passes the cell by this much plus 2·pose_sigma_m,
    radially (its return lies that far beyond the cell) and sideways (the neighbouring bins
    within that distance returned nothing nearer): an object whose returns wander with the
    pose error is never seen through by the rays that just pass it."""
    lidar_beams: int = 16
    """Beams (rings) of each lidar, spread evenly over [lidar_vfov_min_deg, lidar_vfov_max_deg]
    (a 16-beam VLP-16 / VRX lidar: ±15°). A return's ring is the beam nearest its elevation, so
    clouds without a ring field work as well. Declared in the task file's "sensors"."""
    lidar_vfov_min_deg: float = -15.0
    """Lowest beam's elevation in the sensor frame (degrees)."""
    lidar_vfov_max_deg: float = 15.0
    """Highest beam's elevation in the sensor frame (degrees)."""
    lidar_hfov_deg: float = 200.0
    """Horizontal field of view centred on the sensor's x axis (degrees): our four lidars 200°,
    a spinning lidar 360°. Outside it no ray was cast, so nothing there is seen through."""
    lidar_azimuth_step_deg: float = 0.4
    """Azimuth step between a ring's samples (degrees; our lidars and VRX's: 0.4°). Sets how
    many returns one ring crossing of a solid surface leaves in a cell at range r,
    cell_size_m / (r · step): 5.7 at 5 m, 1 at 29 m (the unrepeated-returns test below).
    Declared as sensors.lidar.azimuth_step_deg."""

    # --- segmentation and polygons ----------------------------------------------------------
    segmentation: Segmentation = "components"
    """'components': morphological closing + 8-connected components on the grid (default,
    measured faster and as accurate); 'dbscan': open3d DBSCAN on occupied cell centres."""
    merge_gap_m: float = 0.4
    """Occupied cells separated by gaps up to this are one object (closing of the grid); far
    below the 3.2 m dock bays, so they stay open."""
    min_object_cells: int = 1
    """Components with fewer occupied cells are dropped."""
    min_object_hits: int = 5
    """Components with fewer lidar returns in total are dropped (stray persistent noise)."""
    unrepeated_returns_test: bool = True
    """Drop an object whose occupied cells hold on average fewer returns than ONE ring crossing
    of a solid surface leaves in a cell at the object's mean range r̄ (cell_size_m / (r̄ ·
    lidar_azimuth_step_deg)): no surface, only single returns that never repeated in place
    (perception.segment.unrepeated_returns). Why it is needed: airborne spray ahead of or
    beside the vessel is hit by the lowest beams at the edge of their blind zone (a column of
    height z at horizontal range d is crossed by no beam when d < (sensor height − z) /
    tan(−lowest elevation): 3-6 m for the VRX lidar at 1.8 m), and as the vessel closes in it
    is neither hit again nor seen through, so neither free space nor confirm_s removes it.
    Measured on the noise matrix's tuning seeds 1-10 only (harshest row, dock + field, maps
    every second; none at the request time): 136 phantom detections, all within 5 m of the
    track, 4-12 returns from 4-13 scans at 3-16 m range and 0.2-1.0 m height, 1.0-1.7 returns
    per cell, every cell's evidence ≤ 2.9; the real objects with as few returns per cell are
    the dock top's and far buoys' fragments 17-80 m away, where one crossing leaves ≤ 1.7. With
    the test, maps every 2 s: no phantom left (67 before); in 3 of 830 maps a young (t ≤ 7 s)
    true fragment was dropped; recall at the request time unchanged (1.0)."""
    occlusion_completion: bool = True
    """Sweep small objects' outlines away from the sensor to cover their unseen far side
    (perception.segment.complete_occlusion): without it a Ø 0.99 m ball seen from one side is
    outlined as a half-disc, its centroid 0.21 m too near and its far half outside the polygon."""
    small_object_max_m: float = 3.0
    """Objects whose outline's bounding box is at most this long are completed for occlusion
    (buoys, cans, the Ø 1.5 m light buoy, whose ring of returns spans 2.0 m; never the dock)."""
    edge_fit: bool = True
    """Sub-cell edge placement (perception.segment.fitted_cells_polygon): on an object's
    boundary the outline is cut back from the cell edge to the returns inside the cell
    (axis-aligned box of the returns, diagonal corner cuts from per-cell support points, the
    hull of the neighbours' returns for cells the closing filled). Without it the cell union
    overshoots the returns by up to one cell (0.2 m), more than the dock's 0.1 m budget
    (measured, dock seeds 0-2 at t = 60 s: goal clearance 1.35-1.38 m without, 1.48-1.51 m
    with; scripts/bench_perception.py --dock-accuracy)."""
    edge_margin_m: float = 0.02
    """Margin kept around the returns on cut sides: about the lidar's range σ (0.015 m). The
    outermost return already lies 0.03-0.09 m outside the true surface at the dock's 60-80 m
    range (INS heading error × range), so a larger margin only costs clearance (0.05 m: -0.03 m)."""
    edge_hidden_margin_m: float = 0.2
    """Margin on cell sides facing away from the sensor (the mean view direction of the cell's
    returns within 60° of the side's outward normal: the edge itself was not seen). 0.2 m = one
    cell = not cut. Measured: 0.1 m let a far dock corner poke 0.22 m out (containment fails)."""
    edge_hidden_extension_m: float = 0.0
    """Boundary sides facing away from the sensor are extended this far past the cell edge."""
    edge_guard_m: float = 0.15
    """Edge fitting never moves the outline more than this inside the cell union (the union
    with the cell outline eroded by it): the corner of a face seen at 60-80 m may lie between
    sample rays, outside the returns' box (measured: without it a dock corner poked 0.2 m out
    of the fitted outline on a fresh seed)."""
    face_fit: bool = True
    """Objects whose cells span more than small_object_max_m (the dock) are face fitted
    (perception.faces): the fitted-cell outline is cut back on the faces the lidar saw by the
    expected pose-noise spread of their outermost returns (pose_sigma_m, heading_sigma_deg) and
    grown on the faces it never saw. Measured on the shipped dock log and fresh dock seeds 1-12
    at t = 60 s (scripts/bench_perception.py --dock-accuracy): goal clearance 1.48-1.53 m (true
    1.6 m, d_min 1.5 m), 6 of 13 dock footprints poking out of polygon + 0.2 m (up to 0.44 m)
    without it; 1.55-1.60 m, all contained (max excess 0.18 m) with it. False: every object
    gets the small-object outline."""
    face_normal_sigma_m: float = 0.4
    """Gaussian smoothing of the object mask whose gradient gives a rim cell's outward normal:
    two cells, so that a face slanted across the grid gets one normal instead of the
    staircase's axis-aligned sides (measured: one cell or three give the same containment and
    clearance to 0.01 m; one cell removes fewer vertices in the DP)."""
    face_pool_radius_m: float = 0.5
    """The returns of the boundary cells within this distance (normals within 30°) are pooled
    for one face line: at 60-80 m a face is hit by few returns per cell (measured 0.4 m: 3 of
    13 dock footprints out of polygon + 0.2 m, up to 0.20 m; 0.5-0.7 m: all contained)."""
    face_hidden_gaps: float = 1.75
    """A face never seen from the front (the mean view of the returns next to it within 60° of
    its outward normal: only the top was hit, by sparse ring crossings) is placed this many
    return spacings 1/√ρ (ρ: returns per m² of the object within face_pool_radius_m) beyond the
    outermost return next to it. Measured on the final maps of the shipped dock log and dock
    seeds 1-12 (614 hidden boundary cells, ρ mostly 15-80 per m²): the true edge lay within 0.44
    spacings of the outermost return in 90 % of them, 1.44 in 99 %, at most 3.05 (0.6 m; the
    0.2 m containment margin and the uncut cell covered it). Dense returns (a top seen from
    10-20 m) are extended little, sparse ones (40-80 m) up to face_hidden_extension_m."""
    face_hidden_extension_m: float = 0.3
    """... but never more than this beyond the outermost return (measured on the dock seeds:
    0.3 or 0.4 m give the same containment; a cap keeps a pocket whose walls were never seen,
    e.g. a bay opening away from the vessel, from closing)."""
    pose_sigma_m: float = 0.02
    """Standard deviation of the GNSS position per fix, horizontal (RTK: 2 cm; the shipped logs'
    GPS). With heading_sigma_deg it sets σ(r), the pose error normal to a face at range r; the
    outermost of N returns on a seen face lies about z(N)·σ(r) outside it (perception.faces).
    Measured on the dock logs (same seed with INS noise on and off): the bay walls' returns
    moved by σ 0.016-0.034 m, position and heading error in about equal parts, at most 0.05-0.13
    m into the bay; without pose noise they lay within 0.024 m of the walls."""
    pose_margin_sigmas: float = 3.0
    """Planning polygons are grown by this many standard deviations of the map offset an
    object inherits from the pose error (perception.segment.pose_margin_m): an object seen for
    T seconds is placed at the mean of the pose error over T, which for a Gauss-Markov GNSS
    (σ = pose_sigma_m, correlation τ = pose_correlation_s) has per-axis standard deviation
    σ_δ = σ · sqrt(g(T/τ)), g(x) = 2/x − 2(1 − e^(−x))/x² (≈ 2τ/T for T ≫ τ; a white GNSS
    is taken as τ = 0.05 s, half the 10 Hz fix period). 3 σ_δ covers 99 % of a 2-D Gaussian
    offset (Rayleigh radius 3.03 σ_δ). Harshest noise row (σ 0.3 m, τ 10 s): 0.47 m for the
    dock seen 60 s, 0.38 m for a buoy seen 100 s; the shipped RTK logs (σ 0.02 m, white):
    ≤ 0.003 m for anything seen over 1 s. Chosen on the noise matrix's tuning seeds 1-10 (dock
    containment, polygon + 0.2 m: the dock outline missed its footprint by 0.35-0.67 m, of which
    the offset explains part and the face trim's spread the rest). 0: no margin."""
    pose_correlation_s: float = 0.0
    """Correlation time of the GNSS position error (s; 0: white per fix, our RTK logs). A
    standalone GNSS wanders over ~10 s: the returns of a face seen for T seconds then hold only
    ~1 + T / (2 τ) independent pose errors, and face fitting trims by the expected maximum of
    that many (perception.faces). From the task file's sensors.gnss_correlation_s."""
    heading_sigma_deg: float = 0.03
    """Standard deviation of the INS heading (a dual-antenna GNSS/INS, 0.03°; the shipped
    logs'): a return at range r moves by r × heading error, 0.035 m at 65 m. Set both to 0 for
    exact poses: faces are then not trimmed."""
    simplify_tolerance_m: float = 0.1
    """Simplification tolerance: the planning polygon covers the raw outline and lies within
    this Hausdorff distance of it (outward-only Visvalingam–Whyatt, perception.outline; half
    of it is always spent, the rest only down to the vertex budget). A task file's d_min sets
    it: d_min / 15 clipped to 0.1-0.2 m (PerceptionParams.from_task), unless "perception"
    names it. Growth by t costs the planner t of every gap, which at d_min 1.5 m is 0.1 m:
    the dock bay (3.2 m wide) leaves 0.1 m per side, and at t = 0.15 m the shipped dock
    request ends no_path (measured; README "Polygons for planning" has the trade-off)."""
    max_vertices_large: int = 64
    """Vertex budget of an object longer than small_object_max_m (the dock): over it, the
    tolerance grows 1.25× at a time (perception.segment.planning_polygon)."""
    max_vertices_small: int = 12
    """Vertex budget of a small object (a buoy): its convex hull, simplified the same way."""
    simplify_outward: bool = True
    """Conservative simplification (perception.outline.outward_simplify): the planner never
    cuts into the raw outline. False: plain Douglas–Peucker at the tolerance (the outline may
    shrink by up to it)."""

    confirm_s: float = 3.0
    """An object is reported once its cells were first hit at least this long before the map
    (track confirmation): clutter that bunched up in the last scans (spray near the bow, a wave
    crest) is not yet seen through; a real object appears at long range long before it matters.
    Tuning seeds 1-10 of the harshest row: 1.5 s left 4 spray phantoms in 20 maps (2 within
    1.7 m of the track), 3 s with miss_evidence 1.0 none."""

    # --- ids over time ------------------------------------------------------------------------
    match_distance_m: float = 1.0
    """A new object that overlaps no previous one inherits the id of the nearest unmatched
    previous object whose centroid is within this distance."""
    track_memory_s: float = 30.0
    """A vanished object's id is kept this long so that it can be re-acquired."""

    def __post_init__(self) -> None:
        positive = (
            "cell_size_m",
            "keep_radius_m",
            "max_range_m",
            "vessel_length_m",
            "vessel_width_m",
            "hit_evidence",
            "face_normal_sigma_m",
            "occupied_evidence",
            "max_evidence",
            "half_life_s",
            "prune_interval_s",
            "miss_range_m",
            "miss_azimuth_bin_deg",
            "lidar_hfov_deg",
            "lidar_azimuth_step_deg",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"PerceptionParams.{name} must be > 0, got {getattr(self, name)!r}")
        nonneg = (
            "min_range_m",
            "self_margin_m",
            "near_field_m",
            "merge_gap_m",
            "support_radius_m",
            "small_object_max_m",
            "edge_margin_m",
            "edge_guard_m",
            "edge_hidden_margin_m",
            "edge_hidden_extension_m",
            "simplify_tolerance_m",
            "face_pool_radius_m",
            "face_hidden_gaps",
            "face_hidden_extension_m",
            "pose_sigma_m",
            "pose_correlation_s",
            "heading_sigma_deg",
            "match_distance_m",
            "track_memory_s",
            "confirm_s",
            "wake_length_m",
            "wake_max_height_m",
            "miss_evidence",
            "miss_margin_m",
            "pose_margin_sigmas",
        )
        for name in nonneg:
            if not getattr(self, name) >= 0:
                raise ValueError(f"PerceptionParams.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.lidar_beams < 2:
            raise ValueError(f"PerceptionParams.lidar_beams must be >= 2, got {self.lidar_beams}")
        if not -90 <= self.lidar_vfov_min_deg < self.lidar_vfov_max_deg <= 90:
            raise ValueError("PerceptionParams.lidar_vfov_min_deg must be below lidar_vfov_max_deg, within ±90")
        if self.lidar_hfov_deg > 360:
            raise ValueError(f"PerceptionParams.lidar_hfov_deg must be <= 360, got {self.lidar_hfov_deg}")
        if self.max_vertices_large < 4 or self.max_vertices_small < 4:
            raise ValueError("PerceptionParams.max_vertices_large / max_vertices_small must be >= 4")
        if self.tile_cells < 4:
            raise ValueError(f"PerceptionParams.tile_cells must be >= 4, got {self.tile_cells}")
        if self.min_range_m >= self.max_range_m:
            raise ValueError("PerceptionParams.min_range_m must be below max_range_m")
        if self.min_height_m >= self.max_height_m:
            raise ValueError("PerceptionParams.min_height_m must be below max_height_m")
        if self.occupied_evidence > self.max_evidence:
            raise ValueError("PerceptionParams.occupied_evidence must not exceed max_evidence")
        if self.segmentation not in ("components", "dbscan"):
            raise ValueError(
                f"PerceptionParams.segmentation must be 'components' or 'dbscan', got {self.segmentation!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> PerceptionParams:
        """Build from a mapping (e.g. a task file's "perception" key); unknown keys are refused."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown perception parameter(s) {unknown}; known: {sorted(known)}")
        return cls(**values)

    @classmethod
    def for_sensors(cls, sensors: dict[str, Any], **overrides: Any) -> PerceptionParams:
        """Parameters for the sensors a task file declares (its "sensors" key; documented in
        README "Declared sensors"): gnss_sigma_m → pose_sigma_m, heading_sigma_deg, and the
        lidar model {"beams", "vfov_deg": [lo, hi], "hfov_deg"}. Keys left out keep their
        defaults (our shipped logs' RTK GNSS/INS and 16-beam 200° lidars); `overrides` (a task
        file's "perception" key) win. Unknown keys are refused."""
        known = {"gnss_sigma_m", "gnss_correlation_s", "heading_sigma_deg", "lidar"}
        unknown = sorted(set(sensors) - known)
        if unknown:
            raise ValueError(f"unknown sensors key(s) {unknown}; known: {sorted(known)}")
        values: dict[str, Any] = {}
        if "gnss_sigma_m" in sensors:
            values["pose_sigma_m"] = float(sensors["gnss_sigma_m"])
        if "gnss_correlation_s" in sensors:
            values["pose_correlation_s"] = float(sensors["gnss_correlation_s"])
        if "heading_sigma_deg" in sensors:
            values["heading_sigma_deg"] = float(sensors["heading_sigma_deg"])
        lidar = sensors.get("lidar") or {}
        if not isinstance(lidar, dict):
            raise ValueError("sensors.lidar must be an object {beams, vfov_deg, hfov_deg}")
        bad = sorted(set(lidar) - {"beams", "vfov_deg", "hfov_deg", "range_sigma_m", "azimuth_step_deg"})
        if bad:
            raise ValueError(f"unknown sensors.lidar key(s) {bad}; known: beams, vfov_deg, hfov_deg, "
                             "range_sigma_m, azimuth_step_deg")
        if "beams" in lidar:
            values["lidar_beams"] = int(lidar["beams"])
        if "vfov_deg" in lidar:
            lo, hi = (float(v) for v in lidar["vfov_deg"])
            values["lidar_vfov_min_deg"], values["lidar_vfov_max_deg"] = lo, hi
        if "hfov_deg" in lidar:
            values["lidar_hfov_deg"] = float(lidar["hfov_deg"])
        if "azimuth_step_deg" in lidar:
            values["lidar_azimuth_step_deg"] = float(lidar["azimuth_step_deg"])
        values.update(overrides)
        return cls.from_dict(values)

    @classmethod
    def from_task(cls, extra: dict[str, Any] | None, *, d_min_m: float | None = None) -> PerceptionParams:
        """From a task file's extra keys: "sensors" (declared accuracy and lidar model) and
        "perception" (explicit parameter values, which win); d_min_m (the task's d_min) sets
        simplify_tolerance_m = d_min / 15 clipped to 0.1-0.2 m unless "perception" names it."""
        extra = extra or {}
        if d_min_m is not None and "simplify_tolerance_m" not in (extra.get("perception") or {}):
            tol = min(max(float(d_min_m) / 15.0, 0.1), 0.2)
            extra = {**extra, "perception": {**(extra.get("perception") or {}), "simplify_tolerance_m": tol}}
        sensors = extra.get("sensors") or {}
        perception = extra.get("perception") or {}
        if not isinstance(sensors, dict) or not isinstance(perception, dict):
            raise ValueError("task file: 'sensors' and 'perception' must be objects")
        return cls.for_sensors(sensors, **perception)
