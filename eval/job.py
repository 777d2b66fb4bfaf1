"""The one seam between a log and the pipeline: log + task file → `Job`.

`open_job(log, tasks_path=...)` builds, in one place, everything `replay`, `perceive`,
`perceive --eval`, the demo and the benchmark scripts need from a log:
- the reader (`replay.open_log`) and the task file (`eval.tasks`; optional for `perceive`);
- the topic map: the task's topics or preset, checked against the log (missing topics list what
  the log has; wrong types are named), or — with no `topics` / `"topics": "auto"` — chosen by
  message type (`replay.topics.choose_topics`);
- the time base (`replay.clock`): header stamps, shifted header stamps, or log times when the
  topics' clocks disagree;
- the static tree: the log's /tf_static plus the task's `extrinsics` (which win);
- the vessel frame: the task's (`vessel_frame`, or `topics.vessel_frame` / the preset's), else
  the frame the sensors hang from in the tree (`replay.tf.find_vessel_frame`);
- each lidar's mount (vessel_from_sensor, FrameError naming the frame and topic when missing);
- the pose track (fix + imu, odometry alone, or fix alone with course-over-ground heading),
  with lever arms and mounting rotations from the tree, on the time base;
- typed planner parameters (`PlannerParams`, budget) and perception parameters.

Perception then sees only `PosedScan`s (`Job.posed_scans`), the planner only polygons and poses.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from eval.errors import InputError
from eval.tasks import TaskSpec, load_tasks, task_file_for
from replay.base import LogReader
from replay.clock import TimeBase, TopicClock, time_base_from, topic_clocks, utc
from replay.errors import ClockError, FrameError, LogError, LogFormatError, MissingTopicError
from replay.factory import open_log
from replay.posetrack import PoseTrack
from replay.tf import StaticTf, find_vessel_frame
from replay.topics import TopicMap, choose_topics
from replay.types import LidarScan, PosedScan

if TYPE_CHECKING:  # imported where used: a replay-only caller (scripts/bench_replay.py)
    from perception import PerceptionParams  # does not load perception or the planner
    from planner import PlannerParams


def check_topics(topics: TopicMap, reader: LogReader, *, tasks_path: Path | None) -> None:
    """MissingTopicError if the log lacks a topic the task names (listing what it has, and the
    preset it matches), LogFormatError if a named topic has the wrong message type. /tf_static
    is optional (the task's extrinsics, or the sensor frames being the vessel frame, may do)."""
    from replay.decode import normalize_msgtype
    from replay.topics import PRESETS, guess_preset

    have = reader.topics()
    need = [t for t in topics.required() if t != topics.tf_static]
    missing = [t for t in need if t not in have]
    if missing:
        hint = ""
        guess = guess_preset(have)
        if guess is not None and PRESETS[guess] != topics:
            hint = f'; the log matches topic preset "{guess}": set "topics": "{guess}" in the task file'
        else:
            hint = '; or leave "topics" out of the task file to choose them by message type'
        src = f" (task file {tasks_path})" if tasks_path else ""
        raise MissingTopicError(
            f"{reader.path}: missing topic(s) {', '.join(missing)} needed by the task{src}; "
            f"the log has: {', '.join(sorted(have)) or 'no topics'}{hint}"
        )
    for topic, msgtype in topics.expected_types():
        if topic in have and normalize_msgtype(have[topic].msgtype) != msgtype:
            raise LogFormatError(
                f"{reader.path}: topic {topic} has type {have[topic].msgtype}, the task needs "
                f"{msgtype}; fix the topic names in the task file"
            )


@dataclass
class Job:
    """A log joined to its task file (module docstring). Use as a context manager (it owns
    the reader)."""

    log_path: Path
    tasks_path: Path | None
    spec: TaskSpec
    reader: LogReader
    topics: TopicMap
    topics_source: str
    time_base: TimeBase
    tf: StaticTf
    vessel_frame: str
    vessel_frame_source: str
    track: PoseTrack
    budget_ms: float | None = None  # a command-line override of the task's budget_ms
    perception_override: PerceptionParams | None = None
    warnings: list[str] = field(default_factory=list)
    first_posed_log_ns: int | None = None  # log time of the first scan that had a pose
    _mounts: dict[str, NDArray[np.float64]] = field(default_factory=dict)

    # --- context manager ------------------------------------------------------------------
    def __enter__(self) -> Job:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        self.reader.close()

    # --- typed parameters (built on first use: a replay-only caller loads no planner) --------
    @cached_property
    def planner_params(self) -> PlannerParams:
        """PlannerParams from the task's params (d_min, d_safe, turn_radius)."""
        from eval.planning import planner_params

        return planner_params(self.spec.params, source=str(self.tasks_path))

    @cached_property
    def budget_s(self) -> float | None:
        """Planning budget in seconds (None = to completion): the override wins."""
        from eval.planning import budget_seconds

        return budget_seconds(self.budget_ms, self.spec.params)

    @cached_property
    def perception_params(self) -> PerceptionParams:
        return perception_params_for(self.spec, self.perception_override)

    # --- what perception sees ---------------------------------------------------------------
    def vessel_from_sensor(self, frame: str, *, topic: str = "") -> NDArray[np.float64]:
        """4x4 vessel_from_<frame> (identity for the vessel frame itself); FrameError naming the
        frame (and topic) when the tree does not connect it to the vessel frame."""
        key = frame.lstrip("/")
        if key not in self._mounts:
            if key == self.vessel_frame:
                self._mounts[key] = np.eye(4)
            else:
                try:
                    self._mounts[key] = self.tf.lookup(self.vessel_frame, key)
                except LogError as exc:
                    what = f"lidar frame {key!r}" + (f" (topic {topic})" if topic else "")
                    raise FrameError(
                        f"{self.log_path}: {what} has no static transform to the vessel frame "
                        f"{self.vessel_frame!r} ({exc}); add it to /tf_static or give the task "
                        f'file an "extrinsics" entry for {key!r}'
                    ) from exc
        return self._mounts[key]

    def vessel_from_scan(self, scan: LidarScan) -> NDArray[np.float64]:
        return self.vessel_from_sensor(scan.frame_id, topic=scan.topic)

    def posed_scans(self) -> Iterator[PosedScan]:
        """Every scan of the lidar topics in log-time order, on the time base, with the vessel
        pose at its stamp (None in a dropout or outside the track)."""
        tb, track = self.time_base, self.track
        for _topic, log_ns, rec in self.reader.messages(topics=list(self.topics.lidar)):
            if not isinstance(rec, LidarScan):
                continue
            stamp = tb.stamp(rec.stamp_ns, log_ns)
            if stamp != rec.stamp_ns:
                rec = replace(rec, stamp_ns=stamp)
            wfv = track.world_from_vessel(stamp)
            if wfv is not None and self.first_posed_log_ns is None:
                self.first_posed_log_ns = int(log_ns)
            yield PosedScan(rec, wfv, int(log_ns))

    # --- times ----------------------------------------------------------------------------
    @property
    def start_ns(self) -> int:
        return int(self.reader.start_ns)

    @property
    def end_ns(self) -> int:
        return int(self.reader.end_ns)

    def check_scans_before(self, t_ns: int, *, what: str) -> None:
        """ClockError (with the cause) unless a scan with a pose was logged at or before t_ns.
        Call after the perception pass."""
        if self.first_posed_log_ns is not None and self.first_posed_log_ns <= t_ns:
            return
        raise ClockError(f"{self.log_path}: {what}: {self.no_pose_cause(t_ns)}")

    def no_pose_cause(self, t_ns: int) -> str:
        """Why no scan logged up to t_ns has a pose, in words (clocks, spans)."""
        rel = (t_ns - self.start_ns) / 1e9
        clocks = {c.topic: c for c in self.time_base.clocks}
        lid = [clocks[t] for t in self.topics.lidar if t in clocks]
        pose = [clocks[t] for t in self.topics.pose_topics() if t in clocks]
        parts = [f"lidar {c.topic} stamped {utc(c.first_stamp_ns)}" for c in lid[:2]]
        parts += [f"poses {c.topic} stamped {utc(c.first_stamp_ns)}" for c in pose[:2]]
        stamped = ", ".join(parts)
        have = self.reader.topics()
        lid_span = [(have[t].first_ns, have[t].last_ns) for t in self.topics.lidar if t in have]
        firsts = [a for a, _ in lid_span if a is not None]
        scans = (f"lidar logged from {utc(min(firsts))}" if firsts else "no lidar scan")
        track = f"the pose track covers {utc(self.track.start_ns)} .. {utc(self.track.end_ns)}"
        if self.first_posed_log_ns is None:
            head = "no lidar scan has a vessel pose"
        else:
            head = (f"no lidar scan logged up to t_s = {rel:.3f} s has a vessel pose (the first "
                    f"one is at {(self.first_posed_log_ns - self.start_ns) / 1e9:.3f} s)")
        if self.time_base.kind == "log":
            cause = f"two clocks ({stamped}); on log time, {scans}, {track}"
        else:
            cause = f"{stamped}; {scans}, {track} ({self.time_base.note})"
        return f"{head}: {cause}; refusing to plan on an empty map"

    # --- reporting ------------------------------------------------------------------------
    def describe(self) -> dict[str, object]:
        """What the seam chose, for metrics.json and `vvplan info`-like output."""
        t = self.topics
        return {
            "topics": {"lidar": list(t.lidar), "fix": t.fix, "imu": t.imu, "odom": t.odom,
                       "tf_static": t.tf_static},
            "topics_source": self.topics_source,
            "vessel_frame": self.vessel_frame,
            "vessel_frame_source": self.vessel_frame_source,
            "time_base": self.time_base.to_json(),
            "pose_source": pose_source(t),
        }


def pose_source(t: TopicMap) -> str:
    if t.fix and t.imu:
        return "fix + imu"
    if t.fix and t.odom:
        return "fix + odometry orientation"
    if t.odom:
        return "odometry"
    return "fix alone (heading from course over ground)"


def perception_params_for(spec: TaskSpec | None, override: PerceptionParams | None = None) -> PerceptionParams:
    """The override, else the task file's declared sensors ("sensors": GNSS σ and correlation,
    heading σ, lidar model) and explicit "perception" values, with the simplification
    tolerance tied to the task's d_min (PerceptionParams.from_task); no task file: defaults."""
    from perception import PerceptionParams

    if override is not None:
        return override
    if spec is None:
        return PerceptionParams()
    for key in ("sensors", "perception"):
        if key in (spec.extra or {}) and not isinstance(spec.extra[key], Mapping):
            raise InputError("must be an object", path=str(spec.path), field=key)
    try:
        return PerceptionParams.from_task(
            {k: dict(v) for k, v in (spec.extra or {}).items() if k in ("sensors", "perception")},
            d_min_m=(spec.params or {}).get("d_min"),
        )
    except (TypeError, ValueError) as exc:
        raise InputError(f"{exc}; fix its 'sensors' / 'perception' keys", path=str(spec.path)) from exc


def _empty_spec() -> TaskSpec:
    return TaskSpec(source=None, datum=None, topics=None, params={}, requests=(),
                    extrinsics=None, extra={}, path=None)


def resolve_tasks_path(log_path: Path, tasks_path: str | Path | None, *, required: bool) -> Path | None:
    tp = Path(tasks_path) if tasks_path is not None else task_file_for(log_path)
    if tp is None and required:
        raise InputError(
            "no task file; put <log>.tasks.json beside the log or pass --tasks TASKS.json",
            path=str(log_path),
        )
    if tp is not None and not tp.exists():
        raise InputError("task file not found; check the --tasks path", path=str(tp))
    return tp


def open_job(
    log_path: str | Path,
    *,
    tasks_path: str | Path | None = None,
    tasks_required: bool = True,
    spec: TaskSpec | None = None,
    budget_ms: float | None = None,
    perception_params: PerceptionParams | None = None,
    max_gap_s: float = 1.0,
) -> Job:
    """Open `log_path` with its task file (given, or `<log>.tasks.json` beside it; with
    tasks_required=False a missing task file means: topics by type, no requests; `spec` is the
    task file already loaded) and build the Job (module docstring). Raises InputError /
    LogError subclasses with one-line messages."""
    log = Path(log_path)
    if not log.exists():
        raise InputError("no such file or directory; check the log path", path=str(log))
    tp = resolve_tasks_path(log, tasks_path, required=tasks_required)
    if spec is None:
        spec = load_tasks(tp) if tp is not None else _empty_spec()
    reader = open_log(log)
    try:
        job = _build(log, tp, spec, reader, max_gap_s)
        job.budget_ms, job.perception_override = budget_ms, perception_params
        return job
    except BaseException:
        reader.close()
        raise


def _build(log: Path, tp: Path | None, spec: TaskSpec, reader: LogReader, max_gap_s: float) -> Job:
    warnings: list[str] = []
    # -- topics
    if spec.topics is not None:
        topics = spec.topics
        check_topics(topics, reader, tasks_path=tp)
        source = "task file"
    else:
        topics = choose_topics(reader.topics(), where=str(log))
        source = "auto (by message type)"
    # -- clocks and sensor frames (the first few messages of each role topic)
    clocks = topic_clocks(reader, [*topics.lidar, *topics.pose_topics()])
    time_base = time_base_from(clocks)
    if not time_base.identity:
        warnings.append(f"{log}: time base: {time_base.note}")
    # -- static tree and vessel frame
    tf = StaticTf.for_log(reader, topic=topics.tf_static, extrinsics=spec.extrinsics)
    frames = _sensor_frames(clocks, topics)
    if spec.vessel_frame:
        vessel, vsource = spec.vessel_frame.lstrip("/"), "task file"
    elif topics.vessel_frame:
        vessel, vsource = topics.vessel_frame.lstrip("/"), "topic preset / task topics"
    else:
        vessel = find_vessel_frame(tf, frames.values(), where=str(log))
        vsource = "static tree (the frame the sensors hang from)"
    for topic, frame in frames.items():
        if frame == vessel or frame in tf.frames and _connected(tf, vessel, frame):
            continue
        if topic in topics.lidar:
            raise FrameError(
                f"{log}: lidar frame {frame!r} (topic {topic}) has no static transform to the "
                f"vessel frame {vessel!r}; known frames: {', '.join(sorted(tf.frames)) or 'none'}; "
                f'add it to /tf_static or give the task file an "extrinsics" entry for {frame!r}'
            )
        warnings.append(
            f"{log}: {topic} frame {frame!r} has no static transform to {vessel!r}: its "
            "mounting (lever arm / rotation) is taken as zero"
        )
    # -- pose track
    track = PoseTrack.from_log(
        reader, fix_topic=topics.fix, imu_topic=topics.imu, odom_topic=topics.odom,
        datum=spec.datum, max_gap_s=max_gap_s, tf=tf, vessel_frame=vessel, time_base=time_base,
    )
    warnings += [f"{log}: pose track: {w}" for w in track.warnings]
    job = Job(
        log_path=log, tasks_path=tp, spec=spec, reader=reader, topics=topics,
        topics_source=source, time_base=time_base, tf=tf, vessel_frame=vessel,
        vessel_frame_source=vsource, track=track, warnings=warnings,
    )
    for topic, frame in frames.items():
        if topic in topics.lidar:
            job.vessel_from_sensor(frame, topic=topic)
    return job


def _sensor_frames(clocks: list[TopicClock], topics: TopicMap) -> dict[str, str]:
    """topic -> frame of its messages, for the lidar, fix and imu topics (and the odometry's
    child frame), where the messages name one."""
    roles = [*topics.lidar, topics.fix, topics.imu, topics.odom]
    return {c.topic: c.frame_id for c in clocks if c.topic in roles and c.frame_id}


def _connected(tf: StaticTf, a: str, b: str) -> bool:
    try:
        tf.lookup(a, b)
    except LogError:
        return False
    return True
