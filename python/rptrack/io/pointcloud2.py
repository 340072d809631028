"""sensor_msgs/PointCloud2 to an (N,3) float32 array (and per-point times), without per-point Python.

The message layout is read into a structured NumPy dtype with the fields' explicit offsets and
``itemsize=point_step``, laid over the data buffer with strides ``(row_step, point_step)``: any field order,
padding between fields or rows, float32/float64 (or integer) coordinates, organised or unorganised clouds,
and big-endian data (``is_bigendian``: the dtype is byte-swapped) are all the same single gather. Rows with a
NaN or infinite coordinate (the holes of organised clouds) and rows at exactly (0, 0, 0) (the "no return" of
Ouster and ToF drivers) are dropped; for an organised cloud (height and width above 1) :func:`decode_cloud`
also says which pixel each kept point came from (:class:`~rptrack.io.frames.PixelGrid`), which the
flying-pixel filter needs.

Works on the messages of every reader: rosbags' deserialised objects (ROS 1 and ROS 2), mcap-ros1's, or
anything with the same attributes (``fields`` of name/offset/datatype/count, ``point_step``, ``row_step``,
``width``, ``height``, ``is_bigendian``, ``data``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

import numpy as np

from rptrack.io.frames import TIME_FIELDS, PixelGrid, RecordingError, SkipFrame, organised, point_times

# sensor_msgs/PointField datatypes.
DATATYPES: dict[int, np.dtype] = {
    1: np.dtype(np.int8),
    2: np.dtype(np.uint8),
    3: np.dtype(np.int16),
    4: np.dtype(np.uint16),
    5: np.dtype(np.int32),
    6: np.dtype(np.uint32),
    7: np.dtype(np.float32),
    8: np.dtype(np.float64),
}
# Not in sensor_msgs but written by some drivers (pcl's uint64 extension, e.g. Livox absolute ns).
DATATYPES_EXTRA: dict[int, np.dtype] = {9: np.dtype(np.int64), 10: np.dtype(np.uint64)}


def _field_tuple(f: Any) -> tuple[str, int, int, int]:
    if isinstance(f, tuple | list):
        name, offset, datatype, count = f
    else:
        name, offset, datatype, count = f.name, f.offset, f.datatype, f.count
    return str(name), int(offset), int(datatype), int(count)


def stamp_of(msg: Any) -> float:
    """Seconds of a message's ``header.stamp`` (ROS 2 ``sec``/``nanosec`` or ROS 1 ``secs``/``nsecs``)."""
    stamp = msg.header.stamp
    if hasattr(stamp, "sec"):
        return int(stamp.sec) + int(stamp.nanosec) / 1e9
    if hasattr(stamp, "secs"):
        return int(stamp.secs) + int(stamp.nsecs) / 1e9
    if hasattr(stamp, "to_sec"):
        return float(stamp.to_sec())
    raise RecordingError(f"header stamp of type {type(stamp).__name__} has no sec/nanosec")


def cloud_dtype(fields: Iterable[Any], point_step: int, big_endian: bool = False,
                names: Sequence[str] | None = None) -> np.dtype:
    """Structured dtype of the named fields (all fields when ``names`` is None) at their offsets.

    Checks that every field (used or not) fits in ``point_step``. Fields of an unknown datatype are skipped
    unless they are asked for by name. A field with ``count > 1`` becomes a sub-array.
    """
    order = ">" if big_endian else "<"
    want = None if names is None else set(names)
    seen: dict[str, tuple[np.dtype, int]] = {}
    for f in fields:
        name, offset, datatype, count = _field_tuple(f)
        base = DATATYPES.get(datatype) or DATATYPES_EXTRA.get(datatype)
        if base is None:
            if want is not None and name in want:
                raise RecordingError(f"field {name!r} has unknown PointField datatype {datatype}")
            continue
        count = max(count, 1)
        if offset < 0 or offset + base.itemsize * count > point_step:
            raise RecordingError(
                f"point_step {point_step} is smaller than its fields: {name!r} ({base.name} x{count}) "
                f"at offset {offset} ends at byte {offset + base.itemsize * count}"
            )
        if name in seen or (want is not None and name not in want):
            continue
        dt = base.newbyteorder(order)
        seen[name] = (dt if count == 1 else np.dtype((dt, (count,))), offset)
    if names is not None:
        seen = {n: seen[n] for n in names if n in seen}
    return np.dtype({"names": list(seen), "formats": [v[0] for v in seen.values()],
                     "offsets": [v[1] for v in seen.values()], "itemsize": point_step})


class DecodedCloud(NamedTuple):
    """A decoded PointCloud2: the valid points, their absolute times (or None) and, for an organised cloud,
    the pixel each came from (or None)."""

    points: np.ndarray
    times: np.ndarray | None
    grid: PixelGrid | None


def decode_pointcloud2(msg: Any, *, stamp: float | None = None, with_times: bool = True):
    """(points (N,3) float32, times (N,) float64 or None) of a PointCloud2 message object.

    ``stamp`` (seconds) anchors relative per-point times; by default the message's header stamp.
    """
    return decode_cloud(msg, stamp=stamp, with_times=with_times)[:2]


def decode_cloud(msg: Any, *, stamp: float | None = None, with_times: bool = True) -> DecodedCloud:
    """:func:`decode_pointcloud2` with the image grid of an organised cloud (a :class:`DecodedCloud`)."""
    if stamp is None:
        try:
            stamp = stamp_of(msg)
        except AttributeError:
            stamp = 0.0
    return decode_fields_cloud(msg.fields, point_step=msg.point_step, row_step=msg.row_step, width=msg.width,
                               height=msg.height, data=msg.data, is_bigendian=bool(msg.is_bigendian),
                               stamp=stamp, with_times=with_times)


def decode_fields(fields: Iterable[Any], *, point_step: int, row_step: int, width: int, height: int, data,
                  is_bigendian: bool = False, stamp: float = 0.0, with_times: bool = True):
    """:func:`decode_pointcloud2` on the message's parts.

    ``fields``: objects with ``name``, ``offset``, ``datatype``, ``count``, or (name, offset, datatype, count)
    tuples. Raises :class:`RecordingError` for a layout that cannot be read, :class:`SkipFrame` for an empty
    or all-NaN cloud.
    """
    return decode_fields_cloud(fields, point_step=point_step, row_step=row_step, width=width, height=height,
                               data=data, is_bigendian=is_bigendian, stamp=stamp, with_times=with_times)[:2]


def decode_fields_cloud(fields: Iterable[Any], *, point_step: int, row_step: int, width: int, height: int, data,
                        is_bigendian: bool = False, stamp: float = 0.0, with_times: bool = True) -> DecodedCloud:
    """:func:`decode_fields` with the image grid of an organised cloud (see :func:`decode_cloud`)."""
    fields = [_field_tuple(f) for f in fields]
    point_step, row_step, width, height = int(point_step), int(row_step), int(width), int(height)
    names = {f[0] for f in fields}
    missing = [c for c in "xyz" if c not in names]
    if missing:
        have = ", ".join(f[0] for f in fields) or "none"
        raise RecordingError(f"the cloud has no {'/'.join(missing)} field (fields: {have})")
    buf = memoryview(data).cast("B") if not isinstance(data, np.ndarray) else data.reshape(-1).view(np.uint8)
    nbytes = len(buf)
    if width < 0 or height < 0:
        raise RecordingError(f"the cloud is {width} x {height} points (negative size)")
    n = width * height
    if n == 0 or nbytes == 0:
        raise SkipFrame(f"zero-length message ({width}x{height} points, {nbytes} bytes)")
    if point_step <= 0:
        raise RecordingError(f"point_step is {point_step}")
    time_name = next((t for t in TIME_FIELDS if t in names), None) if with_times else None
    want = ["x", "y", "z"] + ([time_name] if time_name else [])
    dt = cloud_dtype(fields, point_step, is_bigendian, want)
    for c in "xyz":
        if dt[c].shape:
            raise RecordingError(f"field {c!r} has count {dt[c].shape[0]}, expected 1")
    if row_step < width * point_step and nbytes == n * point_step:
        row_step = width * point_step  # a wrong row_step on a dense cloud: the data length tells
    if row_step < width * point_step:
        raise RecordingError(f"row_step {row_step} is smaller than width {width} x point_step {point_step}")
    if nbytes != row_step * height:
        raise RecordingError(
            f"data is {nbytes} bytes, expected row_step {row_step} x height {height} = {row_step * height}"
        )
    if row_step == width * point_step:
        arr = np.frombuffer(buf, dtype=dt, count=n)
    else:  # padded rows: a strided (height, width) view, rows `row_step` bytes apart
        arr = np.ndarray((height, width), dtype=dt, buffer=buf, strides=(row_step, point_step))
    with np.errstate(over="ignore", invalid="ignore"):  # float64 beyond float32 becomes inf, then dropped
        points, keep = valid_points(_gather_xyz(arr, dt, point_step))
    times = None
    if time_name is not None and not dt[time_name].shape:
        raw = arr[time_name].reshape(-1)
        times = point_times(raw if keep is None else raw[keep], stamp)
    return DecodedCloud(points, times, organised(height, width, keep))


def valid_points(points: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(the rows of ``points`` that are measurements, their mask or None when all are).

    Dropped: rows with a NaN or infinite coordinate (the holes of organised clouds) and rows exactly at
    (0, 0, 0), the sensor origin, which drivers (Ouster, several ToF cameras) write for "no return".
    Raises :class:`SkipFrame` when nothing is left.
    """
    n = len(points)
    # Flat checks first (~50x faster than per-row reductions); column-wise masks only when needed.
    finite = bool(np.isfinite(points).all())
    if finite and not (points == 0).any():
        return points, None
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    keep = (x != 0) | (y != 0) | (z != 0)
    if not finite:
        keep &= np.isfinite(x) & np.isfinite(y) & np.isfinite(z)
    if not keep.any():
        raise SkipFrame(f"all {n} points are NaN, infinite or at the origin (no returns)")
    if keep.all():  # a coordinate that is exactly 0 (a ToF camera's centre column): no row to drop, no copy
        return points, None
    return np.ascontiguousarray(points[keep]), keep


def _gather_xyz(arr: np.ndarray, dt: np.dtype, point_step: int) -> np.ndarray:
    """(N,3) float32 of the x, y, z fields of a 1-D or 2-D structured array."""
    fx, fy, fz = dt.fields["x"], dt.fields["y"], dt.fields["z"]
    size = fx[0].itemsize
    if fx[0] == fy[0] == fz[0] and fy[1] == fx[1] + size and fz[1] == fx[1] + 2 * size:
        # x, y, z adjacent and of one type (the usual layout): one (..., 3) strided view, one copy.
        packed = np.dtype({"names": ["xyz"], "formats": [np.dtype((fx[0], (3,)))], "offsets": [fx[1]],
                           "itemsize": point_step})
        xyz = arr.view(packed)["xyz"]
        return np.ascontiguousarray(xyz, dtype=np.float32).reshape(-1, 3)
    out = np.empty(arr.shape + (3,), np.float32)
    out[..., 0] = arr["x"]
    out[..., 1] = arr["y"]
    out[..., 2] = arr["z"]
    return out.reshape(-1, 3)
