"""Which topic carries what: `TopicMap` (topics by role) and `choose_topics`, which picks the
roles from message types when a task file names no topics.

Roles and types: lidar = every sensor_msgs/PointCloud2 topic; fix = the NavSatFix topic;
imu = the Imu topic; odom = the nav_msgs/Odometry topic; tf_static = /tf_static (TFMessage).
Several candidates for fix, imu or odom is an error listing them (name them in the task file).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from replay.errors import MissingTopicError, TopicChoiceError
from replay.reader import TopicInfo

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


def _by_type(topics: Mapping[str, TopicInfo]) -> dict[str, list[str]]:
    from replay.decode import normalize_msgtype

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
