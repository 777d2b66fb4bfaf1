"""Which topic carries what: `TopicMap` (topics by role); `PRESETS`, the topic maps of common
setups (so a task file can say `"topics": "vrx"`) and `guess_preset`/`preset_for`, which find the
one a log fits; and `choose_topics`, which picks the roles from message types when neither a
task file nor a preset names them.

Roles and types: lidar = every sensor_msgs/PointCloud2 topic; fix = the NavSatFix topic;
imu = the Imu topic; odom = the nav_msgs/Odometry topic; tf_static = /tf_static (TFMessage).
Several candidates for fix, imu or odom is an error listing them (name them in the task file).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from replay.base import TopicInfo
from replay.decode import normalize_msgtype
from replay.errors import MissingTopicError, TopicChoiceError

POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
NAVSATFIX = "sensor_msgs/msg/NavSatFix"
IMU = "sensor_msgs/msg/Imu"
ODOMETRY = "nav_msgs/msg/Odometry"
TFMESSAGE = "tf2_msgs/msg/TFMessage"


@dataclass(frozen=True)
class TopicMap:
    """Topic names by role. `lidar` may list several sensors; fix/imu/odom may be None.
    `vessel_frame` is the tf frame of the hull (ours: base_link; VRX: wamv/base_link); None
    means: find it in the static tree (`replay.tf.find_vessel_frame`)."""

    lidar: tuple[str, ...]
    fix: str | None
    imu: str | None
    odom: str | None
    tf_static: str = "/tf_static"
    vessel_frame: str | None = None

    def required(self) -> tuple[str, ...]:
        """Every topic named here (tf_static included), in a stable order."""
        return tuple(t for t in (*self.lidar, self.fix, self.imu, self.odom, self.tf_static) if t)

    def pose_topics(self) -> tuple[str, ...]:
        return tuple(t for t in (self.fix, self.imu, self.odom) if t)

    def expected_types(self) -> list[tuple[str, str]]:
        """(topic, message type it must have) for every role topic."""
        out = [(t, POINTCLOUD2) for t in self.lidar]
        for topic, msgtype in ((self.fix, NAVSATFIX), (self.imu, IMU), (self.odom, ODOMETRY),
                               (self.tf_static, TFMESSAGE)):
            if topic:
                out.append((topic, msgtype))
        return out


# --- presets --------------------------------------------------------------------------------
PRESETS: dict[str, TopicMap] = {
    # The logs vvplan ships (data/logs/, written by `vvplan synth`).
    "vvplan": TopicMap(
        lidar=(
            "/lidar/front/points",
            "/lidar/rear/points",
            "/lidar/port/points",
            "/lidar/starboard/points",
        ),
        fix="/gps/fix",
        imu="/imu/data",
        odom=None,
        tf_static="/tf_static",
        vessel_frame="base_link",
    ),
    # Virtual RobotX (VRX) WAM-V default sensor names.
    "vrx": TopicMap(
        lidar=("/wamv/sensors/lidars/lidar_wamv_sensor/points",),
        fix="/wamv/sensors/gps/gps/fix",
        imu="/wamv/sensors/imu/imu/data",
        odom=None,
        tf_static="/tf_static",
        vessel_frame="wamv/base_link",
    ),
}


def _score(preset: TopicMap, have: set[str]) -> int:
    """Number of the preset's topics present; -1 unless a lidar and a pose source are present."""
    lidar = [t for t in preset.lidar if t in have]
    pose = [t for t in (preset.fix, preset.odom) if t is not None and t in have]
    if not lidar or not pose:
        return -1
    optional = [t for t in (preset.imu, preset.tf_static) if t is not None and t in have]
    return len(lidar) + len(pose) + len(optional)


def guess_preset(topics: Iterable[str]) -> str | None:
    """The preset whose topics a log has (at least one lidar and the fix/odom topic), preferring
    the best match; None if no preset fits."""
    have = set(topics)
    best: tuple[int, str] | None = None
    for name, preset in PRESETS.items():
        s = _score(preset, have)
        if s >= 0 and (best is None or s > best[0]):
            best = (s, name)
    return best[1] if best else None


def preset_for(topics: Iterable[str]) -> TopicMap | None:
    """The guessed preset restricted to the lidar topics the log actually has."""
    have = set(topics)
    name = guess_preset(have)
    if name is None:
        return None
    p = PRESETS[name]
    return TopicMap(
        lidar=tuple(t for t in p.lidar if t in have),
        fix=p.fix if p.fix in have else None,
        imu=p.imu if p.imu in have else None,
        odom=p.odom if p.odom in have else None,
        tf_static=p.tf_static,
        vessel_frame=p.vessel_frame,
    )


# --- by message type ------------------------------------------------------------------------
def _by_type(topics: Mapping[str, TopicInfo]) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for name, info in sorted(topics.items()):
        out.setdefault(normalize_msgtype(info.msgtype), []).append(name)
    return out


def choose_topics(topics: Mapping[str, TopicInfo], *, where: str = "log") -> TopicMap:
    """Roles by message type (module docstring). Topics without messages are not candidates
    (a recorder lists topics it subscribed to even when nothing came). Raises
    MissingTopicError when there is no lidar or no pose source, TopicChoiceError when a role
    has several candidates."""
    live = {n: t for n, t in topics.items() if t.count > 0}
    by = _by_type(live)

    def one(msgtype: str, role: str) -> str | None:
        cands = by.get(msgtype, [])
        if len(cands) > 1:
            raise TopicChoiceError(
                f"{where}: several {msgtype} topics could be the {role}: {', '.join(cands)}; "
                f'name one in the task file ("topics": {{"{role}": "..."}})'
            )
        return cands[0] if cands else None

    lidar = tuple(by.get(POINTCLOUD2, []))
    fix, imu, odom = one(NAVSATFIX, "fix"), one(IMU, "imu"), one(ODOMETRY, "odom")
    have = ", ".join(f"{n} ({t.msgtype})" for n, t in sorted(topics.items())) or "no topics"
    if not lidar:
        raise MissingTopicError(
            f"{where}: no {POINTCLOUD2} topic with messages, so no lidar to map obstacles from; "
            f"the log has: {have}"
        )
    if fix is None and odom is None:
        raise MissingTopicError(
            f"{where}: no pose source: no {NAVSATFIX} and no {ODOMETRY} topic with messages; "
            f"the log has: {have}"
        )
    return TopicMap(lidar=lidar, fix=fix, imu=imu, odom=odom, tf_static="/tf_static")
