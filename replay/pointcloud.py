"""sensor_msgs/PointCloud2 -> numpy, without per-point Python.

The cloud's byte layout is described by its `fields` (name, offset, datatype, count), `point_step`
(bytes per point), `row_step` (bytes per row, may include padding), `height` (rows; > 1 for an
organised cloud) and `is_bigendian`. We build a numpy structured dtype over exactly the fields we
want (so extra fields such as `ring` or `time`, in any order, are simply skipped), view the buffer
through it row by row, and copy the columns once into a float32 (N, k) array.
"""

from __future__ import annotations

import functools
import operator
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from replay.errors import LogFormatError

# sensor_msgs/PointField datatype constants -> numpy scalar kinds (REP / PointField.msg).
POINTFIELD_DTYPES: dict[int, str] = {
    1: "i1",
    2: "u1",
    3: "i2",
    4: "u2",
    5: "i4",
    6: "u4",
    7: "f4",
    8: "f8",
}
XYZ = ("x", "y", "z")


def _getter(obj: Any) -> Callable[[Any, str], Any]:
    """Field access for rosbags/mcap message objects (attributes) or plain dicts (items)."""
    return operator.getitem if isinstance(obj, Mapping) else getattr


def _as_bytes_view(data: Any) -> NDArray[np.uint8]:
    if isinstance(data, np.ndarray):
        return data.reshape(-1).view(np.uint8) if data.dtype != np.uint8 else data.reshape(-1)
    return np.frombuffer(data, dtype=np.uint8)


@functools.lru_cache(maxsize=256)
def _dtype_for(
    layout: tuple[tuple[str, int, int], ...], endian: str, point_step: int
) -> np.dtype[Any]:
    """Structured dtype over the wanted fields ((name, datatype, offset), ...); cached because a
    log repeats a handful of layouts thousands of times."""
    names: list[str] = []
    formats: list[str] = []
    offsets: list[int] = []
    for name, datatype, offset in layout:
        kind = POINTFIELD_DTYPES.get(datatype)
        if kind is None:
            raise LogFormatError(f"PointCloud2 field {name!r} has unknown datatype {datatype}")
        if offset < 0 or offset + np.dtype(kind).itemsize > point_step:
            raise LogFormatError(
                f"PointCloud2 field {name!r} at offset {offset} does not fit in point_step {point_step}"
            )
        names.append(name)
        formats.append(endian + kind)  # count > 1: the first element is used
        offsets.append(offset)
    return np.dtype(
        {"names": names, "formats": formats, "offsets": offsets, "itemsize": point_step}
    )


def pointcloud2_to_array(
    msg_like: Any, *, fields: Sequence[str] = ("x", "y", "z", "intensity")
) -> NDArray[np.float32]:
    """Return the cloud as a float32 (N, len(fields)) array, one row per finite point.

    - Honours field offsets and datatypes in any order, `point_step`, `row_step` padding,
      `is_bigendian`, organised clouds (height > 1) and extra fields (ignored).
    - Rows whose x, y or z is NaN/inf are dropped (organised clouds mark "no return" that way);
      a non-finite value in another requested column becomes 0.
    - A requested field other than x/y/z that the cloud lacks (typically `intensity`) is 0.
    - Raises `LogFormatError` if x/y/z are missing, a datatype is unknown, a field lies outside
      `point_step`, or `data` is shorter than height * row_step.
    """
    get = _getter(msg_like)
    height = int(get(msg_like, "height"))
    width = int(get(msg_like, "width"))
    point_step = int(get(msg_like, "point_step"))
    row_step = int(get(msg_like, "row_step"))
    endian = ">" if bool(get(msg_like, "is_bigendian")) else "<"
    by_name: dict[str, Any] = {}
    msg_fields = get(msg_like, "fields")
    fget = _getter(msg_fields[0]) if len(msg_fields) else getattr
    for f in msg_fields:
        by_name.setdefault(str(fget(f, "name")), f)
    missing_xyz = [n for n in XYZ if n in fields and n not in by_name]
    if missing_xyz:
        raise LogFormatError(
            f"PointCloud2 has no field(s) {', '.join(missing_xyz)} (it has {', '.join(by_name) or 'none'})"
        )
    n_points = height * width
    out = np.zeros((n_points, len(fields)), dtype=np.float32)
    if n_points == 0:
        return out
    if point_step <= 0 or row_step < width * point_step:
        raise LogFormatError(
            f"PointCloud2 layout is inconsistent: width {width} x point_step {point_step} > row_step {row_step}"
        )
    layout = tuple(
        (name, int(fget(by_name[name], "datatype")), int(fget(by_name[name], "offset")))
        for name in fields
        if name in by_name
    )
    dtype = _dtype_for(layout, endian, point_step)
    names = [name for name, _, _ in layout]
    buf = _as_bytes_view(get(msg_like, "data"))
    need = (height - 1) * row_step + width * point_step
    if buf.size < need:
        raise LogFormatError(
            f"PointCloud2 data is {buf.size} bytes, layout needs {need} (height {height}, row_step {row_step})"
        )
    if row_step == width * point_step:
        points = buf[: n_points * point_step].view(dtype)
    else:
        padded = (
            np.zeros(height * row_step, dtype=np.uint8) if buf.size < height * row_step else None
        )
        if padded is not None:  # last row may omit its padding
            padded[: buf.size] = buf[: height * row_step]
            buf = padded
        points = buf[: height * row_step].reshape(height, row_step)[:, : width * point_step]
        points = np.ascontiguousarray(points).reshape(-1).view(dtype)
    for j, name in enumerate(fields):
        if name in names:
            out[:, j] = points[name]
    xyz_cols = [j for j, n in enumerate(fields) if n in XYZ]
    if xyz_cols:
        keep = np.isfinite(out[:, xyz_cols]).all(axis=1)
        if not keep.all():
            out = out[keep]
    other = [j for j, n in enumerate(fields) if n not in XYZ]
    if other:
        sub = out[:, other]
        bad = ~np.isfinite(sub)
        if bad.any():
            sub[bad] = 0.0
            out[:, other] = sub
    return out
