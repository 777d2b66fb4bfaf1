"""Static transform tree from /tf_static (or a task file's `extrinsics`).

Edges are parent_from_child rigid transforms; `lookup(target, source)` walks the tree through
the common ancestor and returns the 4x4 homogeneous `target_from_source` (so that
`p_target = T @ p_source`). A child that appears twice keeps the last transform in log order.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from replay.errors import LogError
from replay.types import StaticTransform

if TYPE_CHECKING:
    from replay.reader import LogReader
    from replay.tasks import TaskSpec


def quat_from_rpy(
    roll_rad: float, pitch_rad: float, yaw_rad: float
) -> tuple[float, float, float, float]:
    """(x, y, z, w) for R = Rz(yaw) Ry(pitch) Rx(roll) (ROS fixed-axis RPY)."""
    cr, sr = np.cos(roll_rad / 2), np.sin(roll_rad / 2)
    cp, sp = np.cos(pitch_rad / 2), np.sin(pitch_rad / 2)
    cy, sy = np.cos(yaw_rad / 2), np.sin(yaw_rad / 2)
    return (
        float(sr * cp * cy - cr * sp * sy),
        float(cr * sp * cy + sr * cp * sy),
        float(cr * cp * sy - sr * sp * cy),
        float(cr * cp * cy + sr * sp * sy),
    )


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
    def for_task(cls, reader: LogReader, spec: TaskSpec) -> StaticTf:
        """The log's static tree (spec.topics.tf_static, if the log has it) with the task file's
        `extrinsics` on top; LogError if neither gives any transform."""
        topic = spec.topics.tf_static
        tree = cls.from_log(reader, topic=topic) if topic in reader.topics() else cls({})
        if spec.extrinsics:
            tree = tree.merged(cls.from_extrinsics(spec.extrinsics))
        if not tree.frames:
            raise LogError(
                f"{reader.path}: no static transforms: the log has no {topic} and the task file "
                'gives no extrinsics; add an "extrinsics" block to the task file'
            )
        return tree

    @classmethod
    def from_extrinsics(cls, extrinsics: Mapping[str, Any]) -> StaticTf:
        """A task file's `extrinsics`: {child: {"parent": "base_link", "translation": [x, y, z],
        "rotation_xyzw": [x, y, z, w] | "rpy_rad": [r, p, y]}} (validated by load_tasks)."""
        trs = []
        for child, e in extrinsics.items():
            if "rotation_xyzw" in e:
                q = tuple(float(c) for c in e["rotation_xyzw"])
            else:
                q = quat_from_rpy(*(float(c) for c in e.get("rpy_rad", (0.0, 0.0, 0.0))))
            t = tuple(float(c) for c in e["translation"])
            trs.append(StaticTransform(0, str(e.get("parent", "base_link")), str(child), t, q))  # type: ignore[arg-type]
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

    def __contains__(self, frame: object) -> bool:
        return frame in self.frames

    def __repr__(self) -> str:
        return f"StaticTf({', '.join(f'{p}->{c}' for c, (p, _) in sorted(self._edges.items()))})"
