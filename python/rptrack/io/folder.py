"""A folder of point-cloud files (.pcd, .ply, .npy) as a recording, one file per frame.

Stamps, in this order of preference:

1. a ``times.txt``, ``stamps.txt`` or ``timestamps.txt`` in the folder: either one stamp per line, in the
   files' natural name order (``frame_2`` before ``frame_10``), or ``name stamp`` pairs (the name with or
   without its extension). Stamps are seconds; a whole number of 16 or more digits is nanoseconds.
2. the file names, when every name carries a stamp of the same kind:
   ISO-like ``20121214T142255.814212`` (read as UTC), ``1673400472.138016708`` (seconds and fraction), or a
   whole number read by its size as nanoseconds (>= 1e17), microseconds (>= 1e14), milliseconds (>= 1e11)
   or seconds (>= 1e8, after 1973);
3. otherwise the number in the name (``000123.pcd``), or the position in name order, as a frame index at
   10 Hz, with a warning.

Frames are yielded sorted by stamp. The topic and frame_id of every frame are the folder's name.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Iterator
from datetime import datetime, timezone
from pathlib import Path

from rptrack.io.base import Recording
from rptrack.io.frames import Frame, RecordingError, SkipFrame, ns_to_seconds, point_times, warn
from rptrack.io.pcd import CLOUD_SUFFIXES, read_cloud

STAMP_FILES = ("times.txt", "stamps.txt", "timestamps.txt")
INDEX_RATE_HZ = 10.0

_ISO = re.compile(r"(\d{8})T(\d{6})(?:[.,](\d{1,9}))?")
_SEC_FRAC = re.compile(r"(?<!\d)(\d{9,10})[._](\d{1,9})(?!\d)")
_DIGITS = re.compile(r"\d+")


def natural_key(name: str):
    return [int(tok) if tok.isdigit() else tok.lower() for tok in re.split(r"(\d+)", name)]


def frame_files(folder: Path) -> list[Path]:
    """The .pcd/.ply/.npy files of a folder in natural name order."""
    try:
        files = [p for p in folder.iterdir() if p.suffix.lower() in CLOUD_SUFFIXES and p.is_file()]
    except OSError as err:
        raise RecordingError(f"{folder}: cannot list the folder ({err.strerror or err})") from None
    return sorted(files, key=lambda p: natural_key(p.name))


def stamp_from_name(stem: str) -> tuple[str, float] | None:
    """(kind, seconds) of the stamp in a file name, kind 'iso', 'seconds', 'integer' or 'index'; None without
    digits."""
    m = _ISO.search(stem)
    if m:
        try:
            dt = datetime.strptime(m.group(1) + m.group(2), "%Y%m%d%H%M%S").replace(tzinfo=timezone.utc)
        except ValueError:
            dt = None
        if dt is not None:
            frac = m.group(3) or "0"
            return "iso", dt.timestamp() + int(frac) / 10 ** len(frac)
    m = _SEC_FRAC.search(stem)
    if m and int(m.group(1)) >= 1e8:
        return "seconds", int(m.group(1)) + int(m.group(2)) / 10 ** len(m.group(2))
    runs = _DIGITS.findall(stem)
    if not runs:
        return None
    value = int(runs[-1])
    for limit, per_second in ((10**17, 10**9), (10**14, 10**6), (10**11, 10**3), (10**8, 1)):
        if value >= limit:
            return "integer", ns_to_seconds(value, per_second)
    return "index", value / INDEX_RATE_HZ


def _stamp_token(token: str) -> float:
    if token.isdigit() and len(token) >= 16:
        return ns_to_seconds(int(token))
    return float(token)


def _read_stamp_file(stamp_file: Path, files: list[Path]) -> list[float]:
    try:
        lines = stamp_file.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as err:
        raise RecordingError(f"{stamp_file}: cannot be read ({err.strerror or err})") from None
    rows = []
    for n, line in enumerate(lines, 1):
        line = line.split("#", 1)[0].strip()
        if line:
            rows.append((n, line.replace(",", " ").split()))
    try:
        if all(len(parts) == 1 for _, parts in rows):
            if len(rows) != len(files):
                raise RecordingError(f"{stamp_file}: {len(rows)} stamps for {len(files)} frame files")
            return _finite(stamp_file, [_stamp_token(parts[0]) for _, parts in rows])
        by_name: dict[str, float] = {}
        for n, parts in rows:
            if len(parts) != 2:
                raise RecordingError(f"{stamp_file}:{n}: expected 'name stamp' or one stamp per line")
            by_name[parts[0]] = _stamp_token(parts[1])
    except ValueError as err:
        raise RecordingError(f"{stamp_file}: not a number ({err})") from None
    stamps = []
    for f in files:
        stamp = by_name.get(f.name, by_name.get(f.stem))
        if stamp is None:
            raise RecordingError(f"{stamp_file}: no stamp for {f.name}")
        stamps.append(stamp)
    return _finite(stamp_file, stamps)


def _finite(stamp_file: Path, stamps: list[float]) -> list[float]:
    bad = next((s for s in stamps if not math.isfinite(s)), None)
    if bad is not None:
        raise RecordingError(f"{stamp_file}: stamp {bad!r} is not a finite number")
    return stamps


def folder_stamps(folder: Path, files: list[Path]) -> list[float]:
    """Stamps of the files (see the module doc)."""
    for name in STAMP_FILES:
        if (folder / name).is_file():
            return _read_stamp_file(folder / name, files)
    parsed = [stamp_from_name(f.stem) for f in files]
    kinds = {p[0] if p else None for p in parsed}
    if len(kinds) == 1 and kinds <= {"iso", "seconds", "integer"}:
        return [p[1] for p in parsed]
    if kinds == {"index"}:
        warn(f"{folder}: no stamps file ({', '.join(STAMP_FILES)}) and no time in the file names: "
             f"frame numbers read as a {INDEX_RATE_HZ:g} Hz sequence")
        return [p[1] for p in parsed]
    warn(f"{folder}: no stamps file ({', '.join(STAMP_FILES)}) and no consistent stamps in the file names: "
         f"frames in name order at {INDEX_RATE_HZ:g} Hz")
    return [i / INDEX_RATE_HZ for i in range(len(files))]


class FolderRecording(Recording):
    """Frames from a folder of point-cloud files (or a single file: one frame)."""

    def __init__(self, path: Path, topics: str | Iterable[str] | None = None, start: float | None = None,
                 duration: float | None = None, *, all_topics: bool = False):
        path = Path(path)
        super().__init__(path, start, duration)
        if path.is_dir():
            folder, files = path, frame_files(path)
            if not files:
                raise RecordingError(f"{path}: no .pcd, .ply or .npy frames in this folder")
            stamps = folder_stamps(folder, files)
        elif path.is_file():
            folder, files = path.parent, [path]
            parsed = stamp_from_name(path.stem)
            stamps = [parsed[1] if parsed and parsed[0] != "index" else 0.0]
        else:
            raise RecordingError(f"{path}: no such file or folder")
        name = folder.resolve().name or "frames"
        if topics is not None:
            wanted = [topics] if isinstance(topics, str) else list(topics)
            if wanted and wanted != [name]:
                raise RecordingError(f"{path}: a folder of frames has one topic, {name!r}, not "
                                     f"{', '.join(map(repr, wanted))}")
        self.name = name
        self.topics = [name]
        order = sorted(range(len(files)), key=lambda i: (stamps[i], natural_key(files[i].name)))
        self.files = [files[i] for i in order]
        self.stamps = [stamps[i] for i in order]
        self.available_topics = {name: len(self.files)}
        self.topic_types = {name: "point-cloud files"}

    def _peek_frame_id(self, topic: str) -> str:
        return self.name

    def _frames(self) -> Iterator[Frame]:
        begin, end = self._window(self.stamps[0])
        for f, stamp in zip(self.files, self.stamps, strict=True):
            if begin is not None and stamp < begin:
                continue
            if end is not None and stamp >= end:
                break
            try:
                cloud = read_cloud(f)
            except SkipFrame as err:
                self.skipped += 1
                warn(f"{err}; frame skipped")
                continue
            times = None
            if cloud.time_values is not None:
                times = point_times(cloud.time_values, stamp)
                if times is None:
                    warn(f"{f}: per-point {cloud.time_field!r} values do not fit the stamp {stamp!r}; ignored")
            yield Frame(cloud.points, float(stamp), self.name, self.name, times, source=str(f), grid=cloud.grid)
