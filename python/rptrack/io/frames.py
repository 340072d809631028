"""What every reader yields (:class:`Frame`), the errors readers raise, and the per-point time rule.

Errors are for people: a :class:`RecordingError` is one line that names the file (and the topic) and what is
wrong with it, ``f"{path}: {what}"`` or ``f"{path} [{topic}]: {what}"``. A :class:`SkipFrame` is a
RecordingError about one frame only (a zero-length message, a cloud of NaNs): readers turn it into a
:class:`RecordingWarning` and go on with the next frame.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

# Names of per-point time fields, in the order they are looked for (the first present one is used):
# Livox / Hesai ROS driver / Robosense `timestamp`, nebula (Hesai, Velodyne) `time_stamp`, Velodyne `time`,
# Ouster `t`, Livox custom `offset_time`.
TIME_FIELDS = ("timestamp", "time_stamp", "time", "t", "offset_time")

# A sweep lasts at most this long, and its point times lie at most this far from its header stamp.
MAX_SWEEP_S = 10.0
# A span of point times below this (but above zero) is not a real sweep: the unit guess is wrong.
MIN_SWEEP_S = 1e-6


class RecordingError(Exception):
    """A recording (or one of its frames) cannot be read; the message is one line for the user."""


class SkipFrame(RecordingError):  # noqa: N818 - it is an instruction to the reader, not a failure
    """This frame is unusable (empty, all NaN) but the rest of the recording may be fine."""


class RecordingWarning(UserWarning):
    """Something in a recording was skipped or guessed; reading goes on."""


def where(path: str | Path, topic: str | None = None) -> str:
    """The ``path`` or ``path [topic]`` prefix of errors and warnings."""
    return f"{path} [{topic}]" if topic else f"{path}"


def warn(message: str):
    warnings.warn(message, RecordingWarning, stacklevel=3)


@dataclass(eq=False)
class Frame:
    """One point cloud of a recording.

    ``points``: (N,3) float32, C-contiguous, finite rows only, in the sensor's frame ``frame_id``.
    ``stamp``: seconds (the message's header stamp; for files, from a times file or the file name).
    ``times``: per-point absolute times in seconds (float64, one per point) where the cloud carries them,
    else None (see :func:`point_times`).
    ``source``: the file the frame was read from, where it has one of its own (a folder's frames), so that a
    message about one frame can name it; "" for messages of a bag.
    ``grid``: where each point sat in the sensor's image for an organised cloud (:class:`PixelGrid`), else
    None.
    """

    points: np.ndarray
    stamp: float
    frame_id: str = ""
    topic: str = ""
    times: np.ndarray | None = field(default=None, repr=False)
    source: str = field(default="", repr=False)
    grid: PixelGrid | None = field(default=None, repr=False)

    def __post_init__(self):
        if self.times is not None and len(self.times) != len(self.points):
            raise ValueError(f"times has {len(self.times)} entries for {len(self.points)} points")
        if self.grid is not None and len(self.grid.pixels) != len(self.points):
            raise ValueError(f"grid has {len(self.grid.pixels)} pixels for {len(self.points)} points")

    def __len__(self) -> int:
        return len(self.points)

    def __repr__(self) -> str:
        t = "" if self.times is None else ", with times"
        return f"Frame({self.topic or self.frame_id!r}, stamp={self.stamp!r}, {len(self.points)} points{t})"


class PixelGrid(NamedTuple):
    """Where the points of an organised cloud (a ToF camera's image, a LiDAR's rings x columns) sat.

    ``pixels`` (N,) int64 holds each point's row-major index ``row * width + column`` in the
    ``height`` x ``width`` image, ascending. Readers drop the image's holes (NaN, no return), so the grid is
    what keeps the neighbourhood of every pixel: the flying-pixel filter (:mod:`rptrack.pipeline.flying_pixels`)
    compares each pixel with its eight image neighbours.
    """

    height: int
    width: int
    pixels: np.ndarray

    def subset(self, keep: np.ndarray | None) -> PixelGrid:
        """The grid of the points ``keep`` (a boolean mask or indices) selects; itself for None."""
        return self if keep is None else PixelGrid(self.height, self.width, self.pixels[keep])


def organised(height: int, width: int, keep: np.ndarray | None) -> PixelGrid | None:
    """The :class:`PixelGrid` of a ``height`` x ``width`` cloud whose rows ``keep`` (a mask over all
    pixels, None: all) were kept; None for an unorganised cloud (height 1, or width 1)."""
    if height <= 1 or width <= 1:
        return None
    n = height * width
    pixels = np.arange(n, dtype=np.int64) if keep is None else np.flatnonzero(keep).astype(np.int64)
    return PixelGrid(int(height), int(width), pixels)


class StaticTransform(NamedTuple):
    """A /tf_static transform: the pose of ``child`` in ``parent`` (x_parent = R(rotation) x_child + translation).

    ``translation`` (3,) float64 metres; ``rotation`` (4,) float64 quaternion x, y, z, w.
    """

    parent: str
    child: str
    translation: np.ndarray
    rotation: np.ndarray


def ns_to_seconds(ns: int, per_second: int = 10**9) -> float:
    """Seconds of an integer count of ``1/per_second`` (nanoseconds by default), correctly rounded: whole
    seconds and fraction are converted apart, as ``sec + nanosec * 1e-9`` of a ROS stamp is."""
    ns = int(ns)
    return ns // per_second + (ns % per_second) / per_second


def normalize_frame_id(frame_id: str) -> str:
    """TF frame ids without the leading slash that ROS 1 tolerated (``/velodyne`` -> ``velodyne``)."""
    return frame_id.lstrip("/") if frame_id else ""


def point_times(values: np.ndarray, stamp: float) -> np.ndarray | None:
    """Absolute per-point times (float64 seconds) from the raw values of a time field.

    Drivers disagree on units and origins: seconds or nanoseconds, absolute or relative to the header stamp
    (Livox ``timestamp`` absolute ns, Ouster ``t`` and nebula ``time_stamp`` relative ns, Velodyne ``time``
    relative s, Hesai/Robosense ``timestamp`` absolute s). The rule, applied on the values' min and max:
    of the four readings {relative, absolute} x {seconds, nanoseconds}, keep those whose times span at most
    10 s (a sweep), span either 0 or at least 1 microsecond (a real sweep), and lie within 10 s of the
    header stamp; of these, take the one whose middle is nearest the stamp (relative before absolute, seconds
    before nanoseconds, on a tie). Microsecond fields are not recognised (they read as nanoseconds). When no
    reading fits (say, point times on another clock than the stamp), None.
    """
    v = np.asarray(values).reshape(-1)
    if v.size == 0:
        return np.empty(0, np.float64)
    if v.dtype.kind not in "iuf":
        return None
    lo, hi = v.min(), v.max()
    if v.dtype.kind == "f" and not (np.isfinite(lo) and np.isfinite(hi)):
        finite = v[np.isfinite(v)]
        if finite.size == 0:
            return None
        lo, hi = finite.min(), finite.max()
    lo, hi = float(lo), float(hi)
    stamp = float(stamp)
    best = None
    for relative in (True, False):
        for scale in (1.0, 1e-9):
            span = (hi - lo) * scale
            if span > MAX_SWEEP_S or 0.0 < span < MIN_SWEEP_S:
                continue
            mid = 0.5 * (lo + hi) * scale + (stamp if relative else 0.0)
            off = abs(mid - stamp)
            if off > MAX_SWEEP_S:
                continue
            if best is None or off < best[0]:
                best = (off, relative, scale)
    if best is None:
        return None
    _, relative, scale = best
    if v.dtype.kind in "iu" and scale != 1.0:
        # Integer nanoseconds: subtract the smallest first so that float64 keeps them exact.
        base = v.min()
        t = (v - base).astype(np.float64) * scale + float(base) * scale
    else:
        t = v.astype(np.float64) * scale
    if relative:
        t += stamp
    return t
