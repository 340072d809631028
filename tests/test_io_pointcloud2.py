"""PointCloud2 decoding: layouts against a per-point struct.unpack reference, bad layouts, per-point times."""

from __future__ import annotations

import struct
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rptrack.io import RecordingError, SkipFrame, decode_fields, decode_pointcloud2, point_times

# PointField datatype -> (struct code, numpy dtype)
TYPES = {1: ("b", "i1"), 2: ("B", "u1"), 3: ("h", "i2"), 4: ("H", "u2"), 5: ("i", "i4"), 6: ("I", "u4"),
         7: ("f", "f4"), 8: ("d", "f8")}


def reference_decode(fields, point_step, row_step, width, height, data, big):
    """The slow, obvious decoder: struct.unpack per point."""
    order = ">" if big else "<"
    f = {name: (off, dt) for name, off, dt, _ in fields}
    out = []
    for r in range(height):
        for c in range(width):
            base = r * row_step + c * point_step
            xyz = []
            for name in "xyz":
                off, dt = f[name]
                code = TYPES[dt][0]
                xyz.append(struct.unpack_from(order + code, data, base + off)[0])
            out.append(xyz)
    with np.errstate(over="ignore", invalid="ignore"):
        pts = np.array(out, np.float64).reshape(-1, 3).astype(np.float32)
    keep = np.isfinite(pts).all(axis=1) & (pts != 0).any(axis=1)
    return pts[keep]


@st.composite
def layouts(draw):
    """Random field order, offsets, padding, xyz dtypes, extra fields, organised or not, endianness."""
    xyz_type = draw(st.sampled_from([7, 8, 3, 5]))
    names = ["x", "y", "z"] + draw(st.lists(st.sampled_from(["intensity", "ring", "t", "rgb"]), unique=True,
                                            max_size=3))
    order = draw(st.permutations(names))
    fields, offset = [], 0
    for name in order:
        dt = xyz_type if name in "xyz" else draw(st.sampled_from(list(TYPES)))
        size = struct.calcsize(TYPES[dt][0])
        offset += draw(st.integers(0, 5))  # padding before the field (unaligned offsets too)
        fields.append((name, offset, dt, 1))
        offset += size
    point_step = offset + draw(st.integers(0, 9))
    height = draw(st.integers(1, 4))
    width = draw(st.integers(1, 12))
    row_pad = draw(st.sampled_from([0, 0, 3, 16])) if height > 1 else 0
    big = draw(st.booleans())
    return fields, point_step, width * point_step + row_pad, width, height, big


@settings(max_examples=150, deadline=None)
@given(layouts(), st.data())
def test_decode_matches_struct_reference(layout, data):
    fields, point_step, row_step, width, height, big = layout
    nbytes = row_step * height
    raw = bytearray(data.draw(st.binary(min_size=nbytes, max_size=nbytes)))
    # Make some x values NaN (float types) to exercise the holes of organised clouds.
    fx = next(f for f in fields if f[0] == "x")
    if fx[2] in (7, 8) and data.draw(st.booleans()):
        code = (">" if big else "<") + TYPES[fx[2]][0]
        struct.pack_into(code, raw, fx[1], float("nan"))
    expected = reference_decode(fields, point_step, row_step, width, height, bytes(raw), big)
    try:
        points, _ = decode_fields(fields, point_step=point_step, row_step=row_step, width=width, height=height,
                                  data=bytes(raw), is_bigendian=big)
    except SkipFrame:
        assert len(expected) == 0
        return
    assert points.dtype == np.float32 and points.flags.c_contiguous and points.shape[1] == 3
    np.testing.assert_array_equal(points, expected)


def cloud_bytes(arr: np.ndarray, height: int = 1, row_pad: int = 0) -> bytes:
    rows = np.frombuffer(arr.tobytes(), np.uint8).reshape(height, -1)
    return np.concatenate([rows, np.full((height, row_pad), 0xAB, np.uint8)], axis=1).tobytes()


def fields_of(dt: np.dtype):
    code = {np.dtype(v[1]).newbyteorder("<"): k for k, v in TYPES.items()}
    return [(name, off, code[np.dtype(sub).newbyteorder("<")], 1) for name, (sub, off) in dt.fields.items()]


def test_big_endian_float64_padded_organised():
    dt = np.dtype({"names": ["intensity", "z", "x", "y"], "formats": [">f4", ">f8", ">f8", ">f8"],
                   "offsets": [0, 8, 16, 32], "itemsize": 48})
    h, w = 3, 5
    rng = np.random.default_rng(0)
    arr = np.zeros(h * w, dt)
    for c in "xyz":
        arr[c] = rng.normal(size=h * w)
    arr["x"][[2, 7]] = np.nan
    msg = SimpleNamespace(fields=[SimpleNamespace(name=n, offset=o, datatype=d, count=c) for n, o, d, c in
                                  fields_of(dt)], point_step=48, row_step=w * 48 + 8, width=w, height=h,
                          is_bigendian=True, data=cloud_bytes(arr, h, 8),
                          header=SimpleNamespace(stamp=SimpleNamespace(sec=5, nanosec=0)))
    points, times = decode_pointcloud2(msg)
    keep = np.isfinite(arr["x"])
    expected = np.stack([arr["x"][keep], arr["y"][keep], arr["z"][keep]], axis=1).astype(np.float32)
    np.testing.assert_array_equal(points, expected)
    assert times is None


def test_uint8_ndarray_data_and_adjacent_fast_path():
    pts = np.arange(30, dtype=np.float32).reshape(10, 3) + 1
    data = np.frombuffer(pts.tobytes(), np.uint8)  # rosbags gives data as a uint8 array
    points, _ = decode_fields([("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1)], point_step=12, row_step=120,
                              width=10, height=1, data=data)
    np.testing.assert_array_equal(points, pts)


def test_origin_points_are_dropped():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 0, -0.0], [0, 0, 2]], np.float32)
    points, _ = decode_fields([("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1)], point_step=12, row_step=48,
                              width=4, height=1, data=pts.tobytes())
    np.testing.assert_array_equal(points, pts[[1, 3]])


XYZ = [("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1)]


@pytest.mark.parametrize(
    ("kwargs", "error", "text"),
    [
        (dict(fields=[("x", 0, 7, 1), ("y", 4, 7, 1)], point_step=12, row_step=12, width=1, height=1,
              data=bytes(12)), RecordingError, "no z field"),
        (dict(fields=[("a", 0, 7, 1)], point_step=12, row_step=12, width=1, height=1, data=bytes(12)),
         RecordingError, "no x/y/z field"),
        (dict(fields=XYZ + [("t", 12, 6, 1)], point_step=12, row_step=12, width=1, height=1, data=bytes(12)),
         RecordingError, "point_step 12 is smaller than its fields"),
        (dict(fields=XYZ, point_step=12, row_step=24, width=2, height=1, data=bytes(20)), RecordingError,
         "data is 20 bytes"),
        (dict(fields=XYZ, point_step=12, row_step=0, width=0, height=0, data=b""), SkipFrame, "zero-length"),
        (dict(fields=XYZ, point_step=12, row_step=24, width=2, height=1,
              data=np.full(6, np.nan, np.float32).tobytes()), SkipFrame, "all 2 points are NaN"),
        (dict(fields=[("x", 0, 42, 1), ("y", 4, 7, 1), ("z", 8, 7, 1)], point_step=12, row_step=12, width=1,
              height=1, data=bytes(12)), RecordingError, "unknown PointField datatype"),
    ],
)
def test_bad_layouts(kwargs, error, text):
    with pytest.raises(error, match=text) as info:
        decode_fields(**kwargs)
    assert "\n" not in str(info.value)
    if error is RecordingError:
        assert not isinstance(info.value, SkipFrame)


def test_wrong_row_step_on_dense_cloud_is_tolerated():
    pts = np.ones((4, 3), np.float32)
    points, _ = decode_fields(XYZ, point_step=12, row_step=0, width=4, height=1, data=pts.tobytes())
    assert points.shape == (4, 3)


@pytest.mark.parametrize(
    ("values", "stamp", "expected"),
    [
        (np.array([0, 50_000_000, 100_000_000], np.uint32), 1.6e9, 1.6e9 + np.array([0, 0.05, 0.1])),  # Ouster t
        (np.array([-0.1, -0.05, 0.0], np.float32), 1.6e9, 1.6e9 + np.array([-0.1, -0.05, 0.0])),  # Velodyne
        (np.array([1_600_000_000_000_000_000, 1_600_000_000_100_000_000], np.uint64), 1.6e9,
         np.array([1.6e9, 1.6e9 + 0.1])),  # Livox absolute ns
        (np.array([1.6e18, 1.6e18 + 1e8], np.float64), 1.6e9, np.array([1.6e9, 1.6e9 + 0.1])),  # Livox float ns
        (np.array([0.0, 5e7, 1e8], np.float64), 1.6e9, 1.6e9 + np.array([0, 0.05, 0.1])),  # Livox relative ns
        (np.array([1.6e9 + 0.01, 1.6e9 + 0.09]), 1.6e9, np.array([1.6e9 + 0.01, 1.6e9 + 0.09])),  # absolute s
        (np.array([5.0, 5.1]), 5.0, np.array([5.0, 5.1])),  # simulated time, absolute s
        (np.array([0.0, 0.1]), 5.0, np.array([5.0, 5.1])),  # simulated time, relative s
        (np.zeros(3, np.float32), 7.0, np.full(3, 7.0)),
    ],
)
def test_point_times_rule(values, stamp, expected):
    t = point_times(values, stamp)
    assert t.dtype == np.float64
    np.testing.assert_allclose(t, expected, rtol=0, atol=1e-6)


def test_point_times_on_another_clock_is_none():
    assert point_times(np.array([1.0e9, 1.0e9 + 0.1]), 1.7e9) is None


def test_time_field_follows_dropped_points():
    dt = np.dtype({"names": ["x", "y", "z", "t"], "formats": ["<f4", "<f4", "<f4", "<u4"],
                   "offsets": [0, 4, 8, 12], "itemsize": 16})
    arr = np.zeros(4, dt)
    arr["x"] = [1, np.nan, 3, 4]
    arr["t"] = [0, 10_000_000, 20_000_000, 30_000_000]
    points, times = decode_fields(fields_of(dt), point_step=16, row_step=64, width=4, height=1,
                                  data=arr.tobytes(), stamp=100.0)
    np.testing.assert_allclose(times, [100.0, 100.02, 100.03])
    assert len(points) == 3


def test_five_million_points_decode():
    # Its speed is benches/bench_io's: tests do not time.
    n = 5_000_000
    dt = np.dtype({"names": ["x", "y", "z", "intensity", "t"], "formats": ["<f4"] * 4 + ["<u4"],
                   "offsets": [0, 4, 8, 16, 20], "itemsize": 32})
    arr = np.zeros(n, dt)
    arr["x"] = np.linspace(1, 2, n, dtype=np.float32)
    arr["t"] = np.arange(n, dtype=np.uint32) * 20
    data = arr.tobytes()
    points, times = decode_fields(fields_of(dt), point_step=32, row_step=32 * n, width=n, height=1, data=data,
                                  stamp=1.7e9)
    assert points.shape == (n, 3) and times.shape == (n,)
    np.testing.assert_array_equal(points[[0, n // 2, n - 1], 0], arr["x"][[0, n // 2, n - 1]])
