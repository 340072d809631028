"""Folders of .pcd/.ply/.npy frames as recordings: stamps from times files and names, windows, bad folders."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from rptrack.io import RecordingError, RecordingWarning, open_recording
from rptrack.io.folder import stamp_from_name

REALDATA = Path(__file__).parents[1].parent / "shared" / "realdata"


def cloud(i: int, n: int = 5) -> np.ndarray:
    return np.full((n, 3), float(i + 1), np.float32) + np.arange(n, dtype=np.float32)[:, None]


def make_folder(folder: Path, names, ext=".npy") -> Path:
    folder.mkdir(exist_ok=True)
    for i, name in enumerate(names):
        np.save(folder / f"{name}{ext}" if ext == ".npy" else folder / name, cloud(i))
    return folder


def frames_of(path, **kw):
    with open_recording(path, **kw) as rec:
        return rec, list(rec)


def test_grabber_sequences_real_folder():
    folder = REALDATA / "pcl_testdata" / "grabber_sequences"
    if not folder.is_dir():
        pytest.skip(f"{folder} is not here")
    rec, frames = frames_of(folder)
    assert rec.message_count == 3 and rec.topics == ["grabber_sequences"]
    assert rec.frame_ids == {"grabber_sequences": "grabber_sequences"}
    assert rec.static_transforms() == []
    stamps = [f.stamp for f in frames]
    # frame_20121214T142255.814212.pcd etc., read as UTC
    np.testing.assert_allclose(stamps, [1355494975.814212, 1355494976.068683, 1355494976.332395], atol=1e-6)
    assert np.all(np.diff(stamps) > 0)
    assert [len(f) for f in frames] == [271575, 271395, 271328]
    assert all(f.points.dtype == np.float32 and f.topic == "grabber_sequences" for f in frames)


@pytest.mark.parametrize(
    ("stem", "kind", "seconds"),
    [
        ("frame_20121214T142255.814212", "iso", 1355494975.814212),
        ("vlp16_1673400472138016708", "integer", 1673400472.138016708),
        ("1673400472.138016708", "seconds", 1673400472.138016708),
        ("scan_1673400472138016", "integer", 1673400472.138016),
        ("scan_1673400472138", "integer", 1673400472.138),
        ("cloud_1673400472", "integer", 1673400472.0),
        ("000123", "index", 12.3),
    ],
)
def test_stamp_from_name(stem, kind, seconds):
    got_kind, got = stamp_from_name(stem)
    assert got_kind == kind
    assert got == pytest.approx(seconds, abs=1e-6)
    assert stamp_from_name("nodigits") is None


def test_nanosecond_names_sorted_by_stamp(tmp_path):
    names = ["b_1700000000200000000", "a_1700000000100000000", "c_1700000000000000000"]
    rec, frames = frames_of(make_folder(tmp_path / "ns", names))
    np.testing.assert_allclose([f.stamp for f in frames], [1.7e9, 1.7e9 + 0.1, 1.7e9 + 0.2])
    np.testing.assert_array_equal(frames[0].points, cloud(2))  # c_... is the earliest


def test_times_file_one_per_line_in_natural_order(tmp_path):
    folder = make_folder(tmp_path / "f", ["frame_2", "frame_10", "frame_1"])
    (folder / "times.txt").write_text("# stamps\n1.0\n2.0\n3.0\n")
    _, frames = frames_of(folder)
    # natural order: frame_1 (written 3rd), frame_2 (1st), frame_10 (2nd)
    for frame, i, stamp in zip(frames, [2, 0, 1], [1.0, 2.0, 3.0], strict=True):
        np.testing.assert_array_equal(frame.points, cloud(i))
        assert frame.stamp == stamp


def test_stamps_file_name_pairs(tmp_path):
    folder = make_folder(tmp_path / "f", ["x", "y", "z"])
    (folder / "stamps.txt").write_text("x.npy 5.5\ny 4.5\nz 1700000000000000000\n")
    _, frames = frames_of(folder)
    assert [f.stamp for f in frames] == [4.5, 5.5, 1.7e9]


def test_times_file_errors(tmp_path):
    folder = make_folder(tmp_path / "f", ["a", "b"])
    (folder / "times.txt").write_text("1.0\n")
    with pytest.raises(RecordingError, match="1 stamps for 2 frame files") as info:
        open_recording(folder)
    assert str(info.value).startswith(str(folder / "times.txt"))
    (folder / "times.txt").write_text("a 1.0\n")
    with pytest.raises(RecordingError, match="no stamp for b.npy"):
        open_recording(folder)
    (folder / "times.txt").write_text("a one\nb 2\n")
    with pytest.raises(RecordingError, match="not a number"):
        open_recording(folder)
    (folder / "times.txt").write_text("1.0\nnan\n")
    with pytest.raises(RecordingError, match="stamp nan is not a finite number"):
        open_recording(folder)


def test_index_names_warn_and_run_at_10_hz(tmp_path):
    folder = make_folder(tmp_path / "idx", ["000003", "000001", "000002"])
    with pytest.warns(RecordingWarning, match="10 Hz"):
        _, frames = frames_of(folder)
    assert [f.stamp for f in frames] == pytest.approx([0.1, 0.2, 0.3])
    folder = make_folder(tmp_path / "names", ["alpha", "beta"])
    with pytest.warns(RecordingWarning, match="name order"):
        _, frames = frames_of(folder)
    assert [f.stamp for f in frames] == [0.0, 0.1]


def test_start_and_duration(tmp_path):
    folder = make_folder(tmp_path / "w", [f"s_{1_700_000_000_000_000_000 + i * 100_000_000}" for i in range(10)])
    _, frames = frames_of(folder, start=0.25, duration=0.3)
    assert [round(f.stamp - 1.7e9, 3) for f in frames] == [0.3, 0.4, 0.5]
    with pytest.raises(RecordingError, match="duration must be a positive"):
        open_recording(folder, duration=0)
    with pytest.raises(RecordingError, match="start must be a non-negative"):
        open_recording(folder, start=-1)


def test_mixed_files_and_single_file(tmp_path):
    folder = tmp_path / "mix"
    folder.mkdir()
    np.save(folder / "c_1700000000.npy", cloud(0))
    (folder / "c_1700000001.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
        "end_header\n1 2 3\n4 5 6\n")
    (folder / "c_1700000002.pcd").write_text("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n7 8 9\n")
    (folder / "notes.txt").write_text("ignored")
    rec, frames = frames_of(folder)
    assert [len(f) for f in frames] == [5, 2, 1] and rec.message_count == 3
    rec, frames = frames_of(folder / "c_1700000002.pcd")
    assert len(frames) == 1 and frames[0].stamp == 1700000002.0
    np.testing.assert_array_equal(frames[0].points, [[7, 8, 9]])


def test_all_nan_frame_is_skipped_with_a_warning(tmp_path):
    folder = make_folder(tmp_path / "nan", ["t_1700000000", "t_1700000001"])
    np.save(folder / "t_1700000001.npy", np.full((4, 3), np.nan))
    with pytest.warns(RecordingWarning, match=r"t_1700000001.npy: all 4 points .* frame skipped"):
        rec, frames = frames_of(folder)
    assert len(frames) == 1 and rec.skipped == 1


def test_per_point_times_from_a_structured_npy(tmp_path):
    folder = tmp_path / "times"
    folder.mkdir()
    arr = np.zeros(4, [("x", "f4"), ("y", "f4"), ("z", "f4"), ("t", "u4")])
    arr["x"] = [1, 2, 3, 4]
    arr["t"] = [0, 10_000_000, 20_000_000, 30_000_000]
    np.save(folder / "scan_1700000000500000000.npy", arr)
    _, (frame,) = frames_of(folder)
    np.testing.assert_allclose(frame.times, 1.7e9 + 0.5 + np.array([0, 0.01, 0.02, 0.03]), atol=1e-6)


def test_bad_folders(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(RecordingError, match="empty folder") as info:
        open_recording(empty)
    assert str(info.value).startswith(str(empty))
    other = tmp_path / "other"
    other.mkdir()
    (other / "readme.md").write_text("x")
    with pytest.raises(RecordingError, match="no point-cloud frames"):
        open_recording(other)
    with pytest.raises(RecordingError, match="no such file or folder"):
        open_recording(tmp_path / "missing")
    bad = make_folder(tmp_path / "bad", ["a_1700000000"])
    (bad / "b_1700000001.pcd").write_text("garbage\n")
    with pytest.raises(RecordingError, match=r"b_1700000001.pcd: not a PCD file"):
        frames_of(bad)
    with pytest.raises(RecordingError, match="one topic, 'bad'"):
        open_recording(bad, topics="/points")
    txt = tmp_path / "notes.txt"
    txt.write_text("x")
    with pytest.raises(RecordingError, match="not a recording"):
        open_recording(txt)


def test_no_warnings_on_a_clean_folder(tmp_path):
    folder = make_folder(tmp_path / "clean", [f"s_{1_700_000_000 + i}" for i in range(3)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, frames = frames_of(folder)
    assert len(frames) == 3


def test_nebula_folder_stamps_and_times():
    folder = REALDATA / "nebula_pcd"
    if not folder.is_dir():
        pytest.skip(f"{folder} is not here")
    _, frames = frames_of(folder)
    assert len(frames) == 10
    stamps = [f.stamp for f in frames]
    assert stamps == sorted(stamps) and 1.5e9 < stamps[0] and stamps[-1] < 1.8e9  # nanosecond names, 2020-2024
    with_times = [f for f in frames if f.times is not None]
    assert len(with_times) == 1  # only the VLP-16 scan has nebula's time_stamp field
    (vlp16,) = with_times
    assert vlp16.stamp == pytest.approx(1673400472.138016708, abs=1e-6)
    assert len(vlp16.times) == len(vlp16.points)
    assert vlp16.stamp <= vlp16.times.min() and vlp16.times.max() < vlp16.stamp + 0.1


def test_frames_name_their_files(tmp_path):
    folder = make_folder(tmp_path / "named", ["a_1700000000000000000", "b_1700000000100000000"])
    _, frames = frames_of(folder)
    assert [Path(f.source).name for f in frames] == ["a_1700000000000000000.npy", "b_1700000000100000000.npy"]
    assert all(Path(f.source).parent == folder for f in frames)


def test_readers_do_not_import_the_module_that_chooses_them():
    """bag and folder derive from io.base; only io.recording imports them (no import circle)."""
    import ast

    import rptrack.io as io

    root = Path(io.__file__).parent
    for name in ("base", "bag", "folder", "frames", "pcd", "pointcloud2"):
        tree = ast.parse((root / f"{name}.py").read_text(encoding="utf-8"))
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        assert "rptrack.io.recording" not in imported, name
