"""Topic presets: the topic names of common setups, so a task file can say `"topics": "vrx"`."""

from __future__ import annotations

from collections.abc import Iterable

from replay.topics import TopicMap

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
