"""Fuzzing the decoders: random and mutated PointCloud2 layouts (fields, offsets, datatypes, counts,
endianness, point_step/row_step, organised or not), PCD files (ascii, binary, binary_compressed) and PLY
files. Each decodes to finite float32 points (with times and an image grid that fit them) or raises the
project's own RecordingError, never anything else."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rptrack.io import RecordingError, decode_fields, read_pcd, read_ply
from rptrack.io.pointcloud2 import decode_fields_cloud

NAMES = ["x", "y", "z", "intensity", "t", "timestamp", "ring", ""]
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def check_decoded(cloud, width: int, height: int):
    points, times, grid = cloud
    assert points.dtype == np.float32 and points.ndim == 2 and points.shape[1] == 3
    assert np.isfinite(points).all() and len(points) <= width * height
    assert times is None or len(times) == len(points)
    if grid is not None:
        assert len(grid.pixels) == len(points) and (grid.height, grid.width) == (height, width)
        assert (np.diff(grid.pixels) > 0).all() and grid.pixels.min() >= 0 and grid.pixels.max() < width * height


@st.composite
def layouts(draw):
    fields = draw(st.lists(st.tuples(st.sampled_from(NAMES), st.integers(-4, 40), st.integers(0, 12),
                                     st.integers(0, 3)), max_size=7))
    if draw(st.booleans()):  # usually a cloud with x, y, z somewhere
        fields += [(c, draw(st.integers(0, 40)), draw(st.sampled_from([7, 8, 2, 5])), 1) for c in "xyz"]
    width, height = draw(st.integers(-1, 6)), draw(st.integers(-1, 4))
    point_step = draw(st.integers(-1, 56))
    row_step = draw(st.one_of(st.just(max(width, 0) * max(point_step, 0)), st.integers(-8, 400)))
    size = draw(st.one_of(st.just(max(row_step, 0) * max(height, 0)), st.integers(0, 600)))
    data = draw(st.binary(min_size=size, max_size=size))
    return fields, width, height, point_step, row_step, data, draw(st.booleans())


def decoded_or_refused(case):
    """The cloud a PointCloud2 ``case`` decodes to, checked, or None where the decoder refused it with the
    project's own error (anything else fails the test)."""
    fields, width, height, point_step, row_step, data, big = case
    try:
        cloud = decode_fields_cloud(fields, point_step=point_step, row_step=row_step, width=width, height=height,
                                    data=data, is_bigendian=big, stamp=100.0)
    except RecordingError:
        return None
    check_decoded(cloud, width, height)
    return cloud


@FUZZ
@given(layouts())
def test_random_pointcloud2_layouts(case):
    decoded_or_refused(case)


@st.composite
def mutated_messages(draw):
    """A valid organised float32/float64 cloud with a time field, then some of its layout numbers and bytes
    changed."""
    width, height = draw(st.integers(1, 5)), draw(st.integers(1, 4))
    f8 = draw(st.booleans())
    size = 8 if f8 else 4
    fields = [("x", 0, 8 if f8 else 7, 1), ("y", size, 8 if f8 else 7, 1), ("z", 2 * size, 8 if f8 else 7, 1),
              ("t", 3 * size, 6, 1)]
    point_step = 3 * size + 4 + draw(st.integers(0, 8))
    pad = draw(st.integers(0, 6))
    row_step = width * point_step + pad
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    data = bytearray(rng.integers(0, 256, row_step * height, dtype=np.uint8).tobytes())
    for k in range(width * height):  # plausible values, some NaN holes
        y, x = divmod(k, width)
        at = y * row_step + x * point_step
        xyz = rng.uniform(-5, 5, 3) if rng.random() > 0.2 else np.full(3, np.nan)
        data[at:at + 3 * size] = xyz.astype(np.float64 if f8 else np.float32).tobytes()
        data[at + 3 * size:at + 3 * size + 4] = np.uint32(rng.integers(0, 10**8)).tobytes()
    changes = draw(st.lists(st.sampled_from(["offset", "datatype", "count", "point_step", "row_step", "width",
                                             "height", "bytes", "cut"]), max_size=3))
    for change in changes:
        if change in ("offset", "datatype", "count"):
            i = draw(st.integers(0, len(fields) - 1))
            name, off, dt, cnt = fields[i]
            value = draw(st.integers(-2, 30))
            fields[i] = (name, value if change == "offset" else off, value if change == "datatype" else dt,
                         value if change == "count" else cnt)
        elif change == "point_step":
            point_step = draw(st.integers(-1, 40))
        elif change == "row_step":
            row_step = draw(st.integers(-1, 300))
        elif change == "width":
            width = draw(st.integers(-1, 7))
        elif change == "height":
            height = draw(st.integers(-1, 5))
        elif change == "bytes" and data:
            for _ in range(draw(st.integers(1, 8))):
                data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
        elif change == "cut":
            data = data[: draw(st.integers(0, len(data)))]
    return fields, width, height, point_step, row_step, bytes(data), draw(st.booleans())


@FUZZ
@given(mutated_messages())
def test_mutated_pointcloud2_messages(case):
    cloud = decoded_or_refused(case)
    if cloud is None:
        return
    fields, width, height, point_step, row_step, data, big = case
    points, _ = decode_fields(fields, point_step=point_step, row_step=row_step, width=width, height=height,
                              data=data, is_bigendian=big, stamp=100.0)
    np.testing.assert_array_equal(points, cloud.points)


def pcd_file(kind: str, rng) -> bytes:
    from rptrack.io.pcd import lzf_decompress  # noqa: F401 - the compressed body is built uncompressed (LZF literals)

    n = int(rng.integers(1, 12))
    width, height = (n, 1) if rng.random() < 0.5 else (1, n)
    pts = rng.uniform(-3, 3, (n, 3)).astype(np.float32)
    inten = rng.uniform(0, 1, n).astype(np.float32)
    head = (f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
            f"WIDTH {width}\nHEIGHT {height}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {kind}\n").encode()
    if kind == "ascii":
        body = "".join(f"{p[0]} {p[1]} {p[2]} {i}\n" for p, i in zip(pts, inten, strict=True)).encode()
    elif kind == "binary":
        body = np.concatenate([pts, inten[:, None]], axis=1).astype(np.float32).tobytes()
    else:  # fields one after the other, stored as LZF literal runs of at most 32 bytes
        raw = b"".join(np.ascontiguousarray(c).tobytes() for c in (pts[:, 0], pts[:, 1], pts[:, 2], inten))
        comp = b"".join(bytes([len(raw[k:k + 32]) - 1]) + raw[k:k + 32] for k in range(0, len(raw), 32))
        body = len(comp).to_bytes(4, "little") + len(raw).to_bytes(4, "little") + comp
    return head + body


@FUZZ
@given(st.sampled_from(["ascii", "binary", "binary_compressed"]), st.integers(0, 2**32 - 1),
       st.lists(st.tuples(st.floats(0, 1), st.integers(0, 255)), max_size=6), st.floats(0.0, 1.0))
def test_mutated_pcd_files(tmp_path, kind, seed, flips, keep):
    raw = bytearray(pcd_file(kind, np.random.default_rng(seed)))
    intact = bytes(raw)
    for where, value in flips:
        raw[int(where * (len(raw) - 1))] = value
    raw = raw[: max(1, int(len(raw) * keep))] if keep < 1 else raw
    path = tmp_path / "f.pcd"
    path.write_bytes(bytes(raw))
    try:
        cloud = read_pcd(path)
    except RecordingError as err:
        assert str(err).startswith(str(path)) and "\n" not in str(err)
        return
    assert cloud.points.dtype == np.float32 and np.isfinite(cloud.points).all()
    if cloud.grid is not None:
        assert len(cloud.grid.pixels) == len(cloud.points)
    if bytes(raw) == intact:
        assert len(cloud.points) > 0


@FUZZ
@given(st.sampled_from(["ascii", "binary_little_endian", "binary_big_endian"]), st.integers(0, 2**32 - 1),
       st.lists(st.tuples(st.floats(0, 1), st.integers(0, 255)), max_size=6), st.floats(0.0, 1.0))
def test_mutated_ply_files(tmp_path, fmt, seed, flips, keep):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 10))
    pts = rng.uniform(-3, 3, (n, 3))
    head = (f"ply\nformat {fmt} 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
            "property uchar red\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n").encode()
    if fmt == "ascii":
        body = "".join(f"{p[0]} {p[1]} {p[2]} 7\n" for p in pts).encode()
    else:
        order = "<" if fmt.endswith("little_endian") else ">"
        dt = np.dtype([("x", order + "f4"), ("y", order + "f4"), ("z", order + "f4"), ("red", "u1")])
        rec = np.zeros(n, dt)
        rec["x"], rec["y"], rec["z"] = pts.T
        body = rec.tobytes()
    raw = bytearray(head + body)
    for where, value in flips:
        raw[int(where * (len(raw) - 1))] = value
    raw = raw[: max(1, int(len(raw) * keep))] if keep < 1 else raw
    path = tmp_path / "f.ply"
    path.write_bytes(bytes(raw))
    try:
        cloud = read_ply(path)
    except RecordingError as err:
        assert str(err).startswith(str(path)) and "\n" not in str(err)
        return
    assert cloud.points.dtype == np.float32 and np.isfinite(cloud.points).all() and cloud.grid is None
