"""pointcloud2_to_array over awkward PointCloud2 layouts."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from replay import LogFormatError
from replay.pointcloud import pointcloud2_to_array

PF = {"i1": 1, "u1": 2, "i2": 3, "u2": 4, "i4": 5, "u4": 6, "f4": 7, "f8": 8}


def _cloud(
    arr: np.ndarray,
    *,
    height: int = 1,
    row_pad: int = 0,
    bigendian: bool = False,
    as_dict: bool = False,
) -> Any:
    """A PointCloud2-like object from a structured array (its dtype gives offsets)."""
    dt = arr.dtype
    fields = []
    for name in dt.names or ():
        sub, off = dt.fields[name][:2]  # type: ignore[index]
        base = sub.base if sub.shape else sub
        count = int(np.prod(sub.shape)) if sub.shape else 1
        fields.append({"name": name, "offset": off, "datatype": PF[base.str[1:]], "count": count})
    width = arr.size // height
    rows = arr.reshape(height, width)
    row_bytes = [r.tobytes() + b"\xab" * row_pad for r in rows]
    d = {
        "height": height,
        "width": width,
        "fields": fields if as_dict else [SimpleNamespace(**f) for f in fields],
        "is_bigendian": bigendian,
        "point_step": dt.itemsize,
        "row_step": dt.itemsize * width + row_pad,
        "data": b"".join(row_bytes),
        "is_dense": False,
    }
    return d if as_dict else SimpleNamespace(**d)


def _xyzi(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(0, 20, (n, 4)).astype(np.float32)


def test_plain_layout_and_extra_fields() -> None:
    v = _xyzi(100)
    arr = np.zeros(
        100,
        dtype=[
            ("x", "<f4"),
            ("y", "<f4"),
            ("z", "<f4"),
            ("intensity", "<f4"),
            ("ring", "<u2"),
            ("time", "<f4"),
        ],
    )
    arr["x"], arr["y"], arr["z"], arr["intensity"] = v.T
    out = pointcloud2_to_array(_cloud(arr))
    assert out.dtype == np.float32 and out.shape == (100, 4)
    np.testing.assert_array_equal(out, v)
    np.testing.assert_array_equal(pointcloud2_to_array(_cloud(arr, as_dict=True)), v)


def test_fields_in_any_order_with_gaps_and_other_datatypes() -> None:
    v = _xyzi(50)
    dt = np.dtype(
        {
            "names": ["intensity", "z", "x", "y"],
            "formats": ["<u2", "<f8", "<f4", "<f8"],
            "offsets": [0, 4, 16, 24],
            "itemsize": 40,
        }
    )
    arr = np.zeros(50, dtype=dt)
    arr["x"], arr["y"], arr["z"] = v[:, 0], v[:, 1], v[:, 2]
    arr["intensity"] = np.arange(50)
    out = pointcloud2_to_array(_cloud(arr))
    np.testing.assert_allclose(out[:, :3], v[:, :3], rtol=1e-6)
    np.testing.assert_array_equal(out[:, 3], np.arange(50, dtype=np.float32))


def test_big_endian_organised_cloud_with_row_padding_and_nans() -> None:
    h, w = 4, 5
    v = _xyzi(h * w)
    arr = np.zeros(
        h * w,
        dtype=[("x", ">f4"), ("y", ">f4"), ("z", ">f4"), ("pad", ">u4"), ("intensity", ">f4")],
    )
    arr["x"], arr["y"], arr["z"], arr["intensity"] = v.T
    arr["x"][[3, 7]] = np.nan
    arr["z"][11] = np.inf
    out = pointcloud2_to_array(_cloud(arr, height=h, row_pad=7, bigendian=True))
    keep = np.ones(h * w, bool)
    keep[[3, 7, 11]] = False
    np.testing.assert_array_equal(out, v[keep])


def test_missing_intensity_is_zero_and_custom_fields() -> None:
    v = _xyzi(10)
    arr = np.zeros(10, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    arr["x"], arr["y"], arr["z"] = v[:, :3].T
    out = pointcloud2_to_array(_cloud(arr))
    np.testing.assert_array_equal(out[:, :3], v[:, :3])
    assert (out[:, 3] == 0).all()
    xy = pointcloud2_to_array(_cloud(arr), fields=("x", "y"))
    assert xy.shape == (10, 2)


def test_non_finite_intensity_becomes_zero_and_count_gt_1_takes_first() -> None:
    arr = np.zeros(3, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4", (2,))])
    arr["x"] = [1, 2, 3]
    arr["intensity"][:, 0] = [5, np.nan, 7]
    out = pointcloud2_to_array(_cloud(arr))
    assert out[:, 0].tolist() == [1, 2, 3] and out[:, 3].tolist() == [5, 0, 7]


def test_empty_cloud() -> None:
    arr = np.zeros(0, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    assert pointcloud2_to_array(_cloud(arr)).shape == (0, 4)


def test_numpy_uint8_data_is_accepted() -> None:
    v = _xyzi(8)
    arr = np.zeros(8, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4")])
    arr["x"], arr["y"], arr["z"], arr["intensity"] = v.T
    c = _cloud(arr)
    c.data = np.frombuffer(c.data, np.uint8)
    np.testing.assert_array_equal(pointcloud2_to_array(c), v)


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda c: setattr(c, "fields", [f for f in c.fields if f.name != "y"]), "no field"),
        (lambda c: setattr(c.fields[0], "datatype", 42), "unknown datatype"),
        (lambda c: setattr(c.fields[2], "offset", 14), "does not fit"),
        (lambda c: setattr(c, "data", c.data[:-5]), "bytes"),
        (lambda c: setattr(c, "row_step", 4), "inconsistent"),
    ],
)
def test_bad_layouts_raise(mutate: Any, match: str) -> None:
    arr = np.zeros(4, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4")])
    c = _cloud(arr)
    mutate(c)
    with pytest.raises(LogFormatError, match=match):
        pointcloud2_to_array(c)
