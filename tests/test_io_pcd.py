"""Point-cloud files: PCD (ascii, binary, binary_compressed/LZF), PLY, NPY; the real PCL and nebula files."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rptrack.io import RecordingError, SkipFrame, read_cloud
from rptrack.io.pcd import lzf_decompress

REALDATA = Path(__file__).parents[1].parent / "shared" / "realdata"


def lzf_compress(data: bytes) -> bytes:
    """A small greedy LZF compressor (the format PCL writes), to make binary_compressed files."""
    out, lit = bytearray(), bytearray()
    table: dict[bytes, int] = {}
    i, n = 0, len(data)

    def flush():
        while lit:
            chunk = lit[:32]
            out.append(len(chunk) - 1)
            out.extend(chunk)
            del lit[:32]

    while i < n:
        if i + 3 <= n:
            key = data[i:i + 3]
            cand = table.get(key)
            table[key] = i
            if cand is not None and i - cand - 1 < 8192:
                length, most = 3, min(264, n - i)
                while length < most and data[cand + length] == data[i + length]:
                    length += 1
                flush()
                off, code = i - cand - 1, length - 2
                if code < 7:
                    out.append((code << 5) | (off >> 8))
                else:
                    out.append((7 << 5) | (off >> 8))
                    out.append(code - 7)
                out.append(off & 0xFF)
                i += length
                continue
        lit.append(data[i])
        i += 1
    flush()
    return bytes(out)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.sampled_from([b"a", b"b", b"abc", b"\x00" * 7, b"xyz" * 30, bytes(range(40))]), max_size=60)
       .map(b"".join))
def test_lzf_round_trip(data):
    assert lzf_decompress(lzf_compress(data), len(data)) == data


def test_lzf_overlapping_reference_repeats_its_period():
    # literal "ab", then a back-reference of length 9 at distance 2: "ababababab" + "a"
    comp = bytes([1]) + b"ab" + bytes([(7 << 5) | 0, 0, 1])
    assert lzf_decompress(comp, 11) == b"abababababa"


@pytest.mark.parametrize("comp", [bytes([5]) + b"abc", bytes([0]) + b"a" + bytes([0x20, 5]), bytes([0x20])])
def test_lzf_corrupt_input_raises(comp):
    with pytest.raises(ValueError):
        lzf_decompress(comp, 16)


# ------------------------------------------------------------------------------------------ writing PCDs


def make_columns(n, seed=0):
    """Mixed fields: f4 x y, f8 z, u1 intensity, u2 ring, padding, 3-count normal, u4 time_stamp."""
    rng = np.random.default_rng(seed)
    cols = [
        ("x", "F", 4, 1, rng.normal(size=n).astype(np.float32)),
        ("intensity", "U", 1, 1, rng.integers(0, 255, n).astype(np.uint8)),
        ("y", "F", 4, 1, rng.normal(size=n).astype(np.float32)),
        ("_", "U", 1, 3, np.zeros((n, 3), np.uint8)),
        ("z", "F", 8, 1, rng.normal(size=n)),
        ("ring", "U", 2, 1, rng.integers(0, 64, n).astype(np.uint16)),
        ("normal", "F", 4, 3, rng.normal(size=(n, 3)).astype(np.float32)),
        ("time_stamp", "U", 4, 1, np.arange(n, dtype=np.uint32) * 1000),
    ]
    cols[0][4][[1, 5]] = np.nan  # holes, as organised clouds have
    return cols


def write_pcd(path: Path, cols, kind: str, width: int, height: int = 1):
    n = width * height
    head = ["# .PCD v0.7 - Point Cloud Data file format", "VERSION 0.7",
            "FIELDS " + " ".join(c[0] for c in cols), "SIZE " + " ".join(str(c[2]) for c in cols),
            "TYPE " + " ".join(c[1] for c in cols), "COUNT " + " ".join(str(c[3]) for c in cols),
            f"WIDTH {width}", f"HEIGHT {height}", "VIEWPOINT 0 0 0 1 0 0 0", f"POINTS {n}", f"DATA {kind}"]
    body = b""
    if kind == "ascii":
        lines = []
        for i in range(n):
            vals = []
            for c in cols:
                v = np.atleast_1d(c[4][i])
                vals.extend(repr(float(x)) if c[1] == "F" else str(int(x)) for x in v)
            lines.append(" ".join(vals))
        body = ("\n".join(lines) + "\n").encode()
    else:
        dt = np.dtype([(f"f{i}", c[4].dtype, (c[3],)) for i, c in enumerate(cols)])
        arr = np.zeros(n, dt)
        for i, c in enumerate(cols):
            arr[f"f{i}"] = c[4].reshape(n, c[3])
        if kind == "binary":
            body = arr.tobytes()
        else:
            raw = b"".join(np.ascontiguousarray(c[4]).tobytes() for c in cols)
            comp = lzf_compress(raw)
            body = struct.pack("<II", len(comp), len(raw)) + comp
    path.write_bytes(("\n".join(head) + "\n").encode() + body)
    return path


@pytest.mark.parametrize("kind", ["ascii", "binary", "binary_compressed"])
def test_pcd_kinds_mixed_fields(tmp_path, kind):
    cols = make_columns(40)
    f = write_pcd(tmp_path / f"c_{kind}.pcd", cols, kind, width=8, height=5)
    cloud = read_cloud(f)
    x, y, z = cols[0][4], cols[2][4], cols[4][4]
    keep = np.isfinite(x)
    expected = np.stack([x, y, z.astype(np.float32)], axis=1)[keep]
    np.testing.assert_array_equal(cloud.points, expected)
    assert cloud.points.dtype == np.float32 and cloud.points.flags.c_contiguous
    assert cloud.time_field == "time_stamp"
    np.testing.assert_array_equal(cloud.time_values, cols[7][4][keep])


def test_pcd_errors_name_the_file(tmp_path):
    cols = make_columns(10)
    good = write_pcd(tmp_path / "g.pcd", cols, "binary", width=10).read_bytes()
    cases = {
        "truncated.pcd": (good[:-7], "truncated binary PCD"),
        "text.pcd": (b"hello world\n", "not a PCD file"),
        "noz.pcd": (b"FIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nWIDTH 1\nHEIGHT 1\nDATA ascii\n1 2\n", "no z field"),
        "badtype.pcd": (b"FIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n", "unsupported TYPE"),
        "badascii.pcd": (b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nDATA ascii\n1 2 3\n", "ascii PCD has 1 rows"),
        "kind.pcd": (b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA lzma\n", "unknown PCD DATA kind"),
        "comp.pcd": (b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA binary_compressed\n"
                     + struct.pack("<II", 4, 12) + b"\x05abc", "corrupt binary_compressed"),
        "ctrunc.pcd": (b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA binary_compressed\n"
                       + struct.pack("<II", 40, 12) + b"\x05abc", "truncated binary_compressed"),
    }
    for name, (content, text) in cases.items():
        p = tmp_path / name
        p.write_bytes(content)
        with pytest.raises(RecordingError, match=text) as info:
            read_cloud(p)
        assert str(info.value).startswith(str(p)) and "\n" not in str(info.value)
        assert not isinstance(info.value, SkipFrame)
    with pytest.raises(RecordingError, match="no such file"):
        read_cloud(tmp_path / "missing.pcd")


def test_pcd_all_nan_and_empty_are_skips(tmp_path):
    nan = tmp_path / "nan.pcd"
    nan.write_bytes(b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nDATA ascii\nnan nan nan\nnan 1 2\n")
    with pytest.raises(SkipFrame, match="all 2 points"):
        read_cloud(nan)
    empty = tmp_path / "empty.pcd"
    empty.write_bytes(b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 0\nPOINTS 0\nDATA binary\n")
    with pytest.raises(SkipFrame, match="no points"):
        read_cloud(empty)


# ------------------------------------------------------------------------------------------ PLY and NPY


def test_ply_ascii_and_binary(tmp_path):
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(20, 3)).astype(np.float32)
    head = ("ply\nformat {fmt} 1.0\ncomment made by a test\nelement camera 1\nproperty float f\nproperty uchar k\n"
            "element vertex 20\nproperty float x\nproperty uchar red\nproperty float y\nproperty double z\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n")
    # ascii
    lines = ["1.5 3"] + [f"{p[0]!r} 7 {p[1]!r} {float(p[2])!r}" for p in pts.tolist()] + ["3 0 1 2"]
    a = tmp_path / "a.ply"
    a.write_text(head.format(fmt="ascii") + "\n".join(lines) + "\n")
    np.testing.assert_array_equal(read_cloud(a).points, pts)
    for fmt, order in (("binary_little_endian", "<"), ("binary_big_endian", ">")):
        vdt = np.dtype([("x", order + "f4"), ("red", "u1"), ("y", order + "f4"), ("z", order + "f8")])
        v = np.zeros(20, vdt)
        v["x"], v["y"], v["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
        cam = struct.pack(order + "fB", 1.5, 3)
        b = tmp_path / f"{fmt}.ply"
        b.write_bytes(head.format(fmt=fmt).encode() + cam + v.tobytes() + b"\x03" + bytes(12))
        np.testing.assert_array_equal(read_cloud(b).points, pts)


def test_ply_errors(tmp_path):
    cases = {
        "nomagic.ply": (b"hello\n", "no 'ply' magic"),
        "novertex.ply": (b"ply\nformat ascii 1.0\nelement face 0\nend_header\n", "no vertex element"),
        "noxyz.ply": (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n", "no y/z field"),
        "short.ply": (b"ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
                      b"property float z\nend_header\n" + bytes(20), "truncated PLY"),
        "fmt.ply": (b"ply\nformat utf16 1.0\nelement vertex 0\nend_header\n", "unsupported PLY format"),
    }
    for name, (content, text) in cases.items():
        p = tmp_path / name
        p.write_bytes(content)
        with pytest.raises(RecordingError, match=text) as info:
            read_cloud(p)
        assert str(info.value).startswith(str(p))


def test_npy_plain_and_structured(tmp_path):
    arr = np.arange(40, dtype=np.float64).reshape(10, 4) + 1
    arr[3, 1] = np.inf
    np.save(tmp_path / "a.npy", arr)
    c = read_cloud(tmp_path / "a.npy")
    np.testing.assert_array_equal(c.points, np.delete(arr, 3, axis=0)[:, :3].astype(np.float32))
    s = np.zeros(5, [("x", "f4"), ("y", "f4"), ("z", "f4"), ("t", "u4")])
    s["x"], s["t"] = [1, 2, 3, 4, 5], [0, 1, 2, 3, 4]
    np.save(tmp_path / "s.npy", s)
    c = read_cloud(tmp_path / "s.npy")
    assert c.points.shape == (5, 3) and c.time_field == "t"
    np.save(tmp_path / "bad.npy", np.zeros((4, 2)))
    with pytest.raises(RecordingError, match=r"expected an \(N,3\+\) array"):
        read_cloud(tmp_path / "bad.npy")
    (tmp_path / "text.npy").write_text("not numpy")
    with pytest.raises(RecordingError, match="not a NumPy"):
        read_cloud(tmp_path / "text.npy")
    np.save(tmp_path / "cut.npy", arr)
    raw = (tmp_path / "cut.npy").read_bytes()
    for n in (20, 60, len(raw) - 5):  # inside the header (numpy raises tokenize errors there), inside the data
        (tmp_path / "cut.npy").write_bytes(raw[:n])
        with pytest.raises(RecordingError, match="cut.npy: not a NumPy"):
            read_cloud(tmp_path / "cut.npy")


# ------------------------------------------------------------------------------------------ real files

PCL_COUNTS = {  # finite points of PCL's organised 640x480 Kinect clouds
    "five_people.pcd": 239075,
    "office1.pcd": 254456,
    "milk_cartoon_all_small_clorox.pcd": 241407,
    "table_scene_mug_stereo_textured.pcd": 209280,
}


def _real(*parts) -> Path:
    p = REALDATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"{p} is not here")
    return p


@pytest.mark.parametrize("name", sorted(PCL_COUNTS))
def test_pcl_binary_compressed_kinect(name):
    cloud = read_cloud(_real("pcl_testdata", name))
    pts = cloud.points
    assert pts.shape == (PCL_COUNTS[name], 3) and pts.dtype == np.float32
    assert np.isfinite(pts).all()
    assert 0.2 < pts[:, 2].min() and pts[:, 2].max() < 12.0  # a Kinect sees 0.5-10 m along its optical axis
    assert np.abs(pts[:, :2]).max() < 6.0
    assert cloud.time_values is None


NEBULA = ["40p", "64", "qt128", "qt64", "vlp16", "vlp32", "vls128", "xt16", "xt32", "xt32m"]


@pytest.mark.parametrize("model", NEBULA)
def test_nebula_lidar_scans(model):
    folder = _real("nebula_pcd")
    (path,) = [p for p in folder.glob("*.pcd") if p.name.rsplit("_", 1)[0] == model]
    cloud = read_cloud(path)
    pts = cloud.points
    assert pts.shape[0] > 10_000 and pts.shape[1] == 3
    r = np.linalg.norm(pts, axis=1)
    assert r.max() < 300.0 and np.quantile(r, 0.99) < 200.0 and np.median(r) > 0.3
    assert not (pts == 0).all(axis=1).any()
    assert np.ptp(pts[:, 0]) > 1.0 and np.ptp(pts[:, 1]) > 1.0
    if model == "vlp16":  # the one file with all nebula fields: time_stamp is u4 ns after the packet stamp
        assert cloud.time_field == "time_stamp" and cloud.time_values.dtype == np.uint32
        assert len(cloud.time_values) == len(pts)
