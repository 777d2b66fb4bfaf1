"""Static transform tree from /tf_static (or a task file's `extrinsics`).

Edges are parent_from_child rigid transforms; `lookup(target, source)` walks the tree through
the common ancestor and returns the 4x4 homogeneous `target_from_source` (so that
`p_target = T @ p_source`). A child that appears twice keeps the last transform in log order.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, TypedDict

import numpy as np
from numpy.typing import NDArray

from replay.errors import FrameError, LogError
from replay.rotation import rpy_to_quat
from replay.types import StaticTransform

if TYPE_CHECKING:
    from replay.base import LogReader

class Mount(TypedDict, total=False):
    """Where a sensor frame sits on its parent: `translation` [x, y, z] m (required) and either
    `rotation_xyzw` [x, y, z, w] or `rpy_rad` [roll, pitch, yaw] (neither: no rotation);
    `parent` defaults to base_link. A task file's `extrinsics` is a mapping child -> Mount."""

    parent: str
    translation: Sequence[float]
    rotation_xyzw: Sequence[float]
    rpy_rad: Sequence[float]


VESSEL_FRAME_NAMES = ("base_link", "base_footprint")
"""Leaf names (after any namespace, e.g. `wamv/base_link`) that mark a vessel frame (REP 105)."""


def quat_from_rpy(
    roll_rad: float, pitch_rad: float, yaw_rad: float
) -> tuple[float, float, float, float]:
    """(x, y, z, w) for R = Rz(yaw) Ry(pitch) Rx(roll) (ROS fixed-axis RPY)."""
    x, y, z, w = (float(v) for v in rpy_to_quat(roll_rad, pitch_rad, yaw_rad))
    return x, y, z, w


def _inverse(m: NDArray[np.float64]) -> NDArray[np.float64]:
    inv = np.eye(4)
    rot = m[:3, :3]
    inv[:3, :3] = rot.T
    inv[:3, 3] = -rot.T @ m[:3, 3]
    return inv


class StaticTf:
    """A tree of static frames. Build with `from_log`, `from_transforms` or `from_extrinsics`."""

    def __init__(self, edges: Mapping[str, tuple[str, NDArray[np.float64]]]) -> None:
        self._edges = dict(edges)  # child -> (parent, parent_from_child)
        self.frames: set[str] = set(self._edges) | {p for p, _ in self._edges.values()}

    @classmethod
    def from_transforms(cls, transforms: Iterable[StaticTransform]) -> StaticTf:
        edges: dict[str, tuple[str, NDArray[np.float64]]] = {}
        for tr in transforms:
            parent, child = tr.parent_frame.lstrip("/"), tr.child_frame.lstrip("/")
            if parent == child:
                continue
            edges[child] = (parent, tr.matrix())
        return cls(edges)

    @classmethod
    def from_log(cls, reader: LogReader, *, topic: str = "/tf_static") -> StaticTf:
        """All transforms on `topic` (MissingTopicError if the log lacks it)."""
        return cls.from_transforms(
            rec
            for _t, _ns, rec in reader.messages(topics=[topic])
            if isinstance(rec, StaticTransform)
        )

    @classmethod
    def for_log(
        cls, reader: LogReader, *, topic: str = "/tf_static",
        extrinsics: Mapping[str, Mount] | None = None,
    ) -> StaticTf:
        """The log's static tree (`topic`, if the log has it) with a task file's `extrinsics` on
        top (they win); an empty tree when neither gives a transform."""
        tree = cls.from_log(reader, topic=topic) if topic in reader.topics() else cls({})
        if extrinsics:
            tree = tree.merged(cls.from_extrinsics(extrinsics))
        return tree

    @classmethod
    def from_extrinsics(cls, extrinsics: Mapping[str, Mount]) -> StaticTf:
        """Sensor mounts by child frame (`Mount`; a task file's `extrinsics`, which the task
        loader validates: three translation and four or three rotation numbers)."""
        trs = []
        for child, e in extrinsics.items():
            if "rotation_xyzw" in e:
                qx, qy, qz, qw = (float(c) for c in e["rotation_xyzw"])
                q = (qx, qy, qz, qw)
            else:
                q = quat_from_rpy(*(float(c) for c in e.get("rpy_rad", (0.0, 0.0, 0.0))))
            x, y, z = (float(c) for c in e["translation"])
            trs.append(StaticTransform(0, str(e.get("parent", "base_link")), str(child), (x, y, z), q))
        return cls.from_transforms(trs)

    def merged(self, other: StaticTf) -> StaticTf:
        """This tree with `other`'s edges added (other wins on the same child)."""
        return StaticTf({**self._edges, **other._edges})

    def _chain(self, frame: str) -> list[str]:
        chain = [frame]
        seen = {frame}
        while chain[-1] in self._edges:
            parent = self._edges[chain[-1]][0]
            if parent in seen:
                raise LogError(f"static transforms form a cycle through frame {parent!r}")
            chain.append(parent)
            seen.add(parent)
        return chain

    def _root_from(self, chain: list[str], upto: str) -> NDArray[np.float64]:
        """ancestor `upto` _from_ chain[0]."""
        m = np.eye(4)
        for child in chain:
            if child == upto:
                break
            m = self._edges[child][1] @ m
        return m

    def lookup(self, target: str, source: str) -> NDArray[np.float64]:
        """4x4 target_from_source through the tree; LogError naming both frames if not connected."""
        target, source = target.lstrip("/"), source.lstrip("/")
        if target == source:
            return np.eye(4)
        if target not in self.frames or source not in self.frames:
            unknown = [f for f in (target, source) if f not in self.frames]
            raise LogError(
                f"no static transform from {source!r} to {target!r}: unknown frame(s) "
                f"{', '.join(map(repr, unknown))}; known frames: {', '.join(sorted(self.frames)) or 'none'} "
                "(add them to /tf_static or the task file's extrinsics)"
            )
        up_s, up_t = self._chain(source), self._chain(target)
        common = next((f for f in up_s if f in set(up_t)), None)
        if common is None:
            raise LogError(
                f"no static transform from {source!r} to {target!r}: the frames are in separate trees "
                f"(roots {up_s[-1]!r} and {up_t[-1]!r})"
            )
        common_from_source = self._root_from(up_s, common)
        common_from_target = self._root_from(up_t, common)
        return _inverse(common_from_target) @ common_from_source

    def parent(self, frame: str) -> str | None:
        """The parent of `frame` in the tree (None for a root or an unknown frame)."""
        edge = self._edges.get(frame.lstrip("/"))
        return edge[0] if edge else None

    def ancestors(self, frame: str) -> list[str]:
        """Parents of `frame` from the nearest to the root."""
        return self._chain(frame.lstrip("/"))[1:]

    def __contains__(self, frame: object) -> bool:
        return frame in self.frames

    def __repr__(self) -> str:
        return f"StaticTf({', '.join(f'{p}->{c}' for c, (p, _) in sorted(self._edges.items()))})"


def _is_vessel_name(frame: str) -> bool:
    return frame.rsplit("/", 1)[-1] in VESSEL_FRAME_NAMES


def find_vessel_frame(tree: StaticTf, sensor_frames: Iterable[str], *, where: str = "log") -> str:
    """The frame the sensors hang from: the nearest common ancestor of the sensor frames in the
    tree that is named like a vessel frame (`base_link`, `wamv/base_link`, `base_footprint`;
    base_link preferred), else the only common ancestor, else the common parent of them all.
    FrameError when no sensor frame is in the tree, when the sensors hang from separate trees,
    or when several unnamed frames could be the vessel (each lists the candidates)."""
    frames = sorted({f.lstrip("/") for f in sensor_frames if f and f.strip("/")})
    known = [f for f in frames if f in tree.frames]
    if not known:
        raise FrameError(
            f"{where}: cannot find the vessel frame: no sensor frame ({', '.join(frames) or 'none'}) "
            f"is in the static tree (frames: {', '.join(sorted(tree.frames)) or 'none'}); add "
            '/tf_static to the log, or "extrinsics" (and "vessel_frame") to the task file'
        )
    # each sensor frame with its ancestors; a sensor frame counts as a candidate only if the
    # others hang from it (an odometry child frame `base_link`, say)
    chains = {f: [f, *tree.ancestors(f)] for f in known}
    above = {a for c in chains.values() for a in c[1:]}
    first = chains[known[0]]
    common = [a for a in first if all(a in c for c in chains.values())
              and (a not in known or a in above)]
    if not common:
        roots = sorted({c[-1] for c in chains.values()})
        hang = ", ".join(f"{f} from {c[1] if len(c) > 1 else '(nothing)'}" for f, c in chains.items())
        raise FrameError(
            f"{where}: ambiguous vessel frame: the sensor frames hang from separate trees "
            f"(roots {', '.join(roots)}: {hang}); set \"vessel_frame\" in the task file"
        )
    named = [a for a in common if _is_vessel_name(a)]
    if named:
        base_link = [a for a in named if a.rsplit("/", 1)[-1] == "base_link"]
        return (base_link or named)[0]
    if len(common) == 1 or all(len(c) > 1 and c[1] == common[0] for c in chains.values()):
        return common[0]
    raise FrameError(
        f"{where}: ambiguous vessel frame: the sensor frames ({', '.join(known)}) hang from "
        f"{', '.join(common)}; set \"vessel_frame\" in the task file to one of them"
    )
