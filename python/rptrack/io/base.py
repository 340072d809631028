"""The :class:`Recording` base every reader derives from, and the policies all readers share.

Readers (:mod:`.bag`, :mod:`.folder`) import this module only, and :mod:`.recording` imports the readers to
choose one: there is no import circle between them.

A recording yields :class:`~rptrack.io.frames.Frame` objects in stamp order. Policies common to all
readers live here:

- **Stamps going backwards** (within what is yielded, after merging topics): the frame is skipped with a
  :class:`~rptrack.io.frames.RecordingWarning`. The tracker would otherwise reset its background model and
  tracks on it (it treats an earlier stamp as a replayed recording).
- **Several topics** are merged by header stamp through a small reorder buffer (a few frames per topic),
  which absorbs the usual difference between the order messages were recorded in and their header stamps.
- **start / duration** are seconds from the first message of the recording (the bag's start time, as
  ``rosbag play -s`` and ``ros2 bag play --start-offset`` count; for folders the first frame's stamp), on the
  recording's clock (receive time for bags, stamps for folders).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable, Iterator
from pathlib import Path

from rptrack.io.frames import Frame, RecordingError, StaticTransform, warn, where

# Frames per topic held back to merge several topics by stamp.
REORDER_FRAMES_PER_TOPIC = 4


class Recording:
    """Base of the readers. Subclasses set ``path``, ``topics``, ``available_topics`` and implement
    :meth:`_frames` (frames in recording order) and :meth:`_peek_frame_id`.

    Attributes: ``path``; ``topics`` (the chosen PointCloud2 topics, or the folder's one name);
    ``available_topics`` (every PointCloud2 topic with its message count); ``topic_types`` (every topic of
    the recording with its message type); ``message_count`` (messages on the chosen topics in the whole
    recording, before ``start``/``duration``); ``skipped`` (frames skipped so far, with a warning each).
    """

    path: Path
    topics: list[str]
    available_topics: dict[str, int]
    topic_types: dict[str, str]

    def __init__(self, path: Path, start: float | None = None, duration: float | None = None):
        self.path = path
        self.start, self.duration = _check_window(path, start, duration)
        self._frame_ids: dict[str, str] = {}
        self.skipped = 0

    # -- to implement
    def _frames(self) -> Iterator[Frame]:
        raise NotImplementedError

    def _peek_frame_id(self, topic: str) -> str:
        raise NotImplementedError

    # -- the interface
    @property
    def message_count(self) -> int:
        return sum(self.available_topics.get(t, 0) for t in self.topics)

    @property
    def frame_ids(self) -> dict[str, str]:
        """{topic: frame_id} of the chosen topics (read from each topic's first message)."""
        for t in self.topics:
            if t not in self._frame_ids:
                self._frame_ids[t] = self._peek_frame_id(t)
        return {t: self._frame_ids[t] for t in self.topics}

    def static_transforms(self) -> list[StaticTransform]:
        """The /tf_static transforms of the recording (none for folders)."""
        return []

    def __iter__(self) -> Iterator[Frame]:
        return self._ordered(self._frames())

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r}, topics={self.topics})"

    # -- shared policies
    def _window(self, first: float) -> tuple[float | None, float | None]:
        """(begin, end) in the recording's clock for a recording whose first message is at ``first``."""
        if self.start is None and self.duration is None:
            return None, None
        begin = first + (self.start or 0.0)
        end = begin + self.duration if self.duration is not None else None
        return begin, end

    def _window_ns(self, first_ns: int) -> tuple[int | None, int | None]:
        """:meth:`_window` in integer nanoseconds (bag clocks), exact at any epoch."""
        if self.start is None and self.duration is None:
            return None, None
        begin = int(first_ns) + round((self.start or 0.0) * 1e9)
        end = begin + round(self.duration * 1e9) if self.duration is not None else None
        return begin, end

    def _ordered(self, frames: Iterable[Frame]) -> Iterator[Frame]:
        hold = 0 if len(self.topics) <= 1 else REORDER_FRAMES_PER_TOPIC * len(self.topics)
        heap: list[tuple[float, int, Frame]] = []
        last = -math.inf
        seq = 0

        def emit(frame: Frame):
            nonlocal last
            if frame.stamp < last:
                self.skipped += 1
                warn(f"{where(self.path, frame.topic)}: stamp {frame.stamp!r} is before the previous frame's "
                     f"{last!r} (stamps going backwards); frame skipped")
                return None
            last = frame.stamp
            self._frame_ids.setdefault(frame.topic, frame.frame_id)
            return frame

        for frame in frames:
            heapq.heappush(heap, (frame.stamp, seq, frame))
            seq += 1
            while len(heap) > hold:
                out = emit(heapq.heappop(heap)[2])
                if out is not None:
                    yield out
        while heap:
            out = emit(heapq.heappop(heap)[2])
            if out is not None:
                yield out


def _check_window(path, start, duration):
    for name, value in (("start", start), ("duration", duration)):
        if value is None:
            continue
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise RecordingError(f"{path}: {name} must be a number of seconds, got {value!r}") from None
        if not math.isfinite(value) or value < 0 or (name == "duration" and value == 0):
            raise RecordingError(f"{path}: {name} must be a {'positive' if name == 'duration' else 'non-negative'}"
                                 f" number of seconds, got {value!r}")
    return (None if start is None else float(start)), (None if duration is None else float(duration))


def choose_topics(path: Path, requested, available: dict[str, int], types: dict[str, str],
                  every: bool = False) -> list[str]:
    """The PointCloud2 topics to read.

    ``available``: PointCloud2 topic -> message count; ``types``: every topic -> its message type.
    With no request: the only PointCloud2 topic, or a RecordingError listing the candidates; with ``every``:
    all PointCloud2 topics.
    """
    def listing(topics: dict[str, int]) -> str:
        return ", ".join(f"{t} ({n} messages)" for t, n in sorted(topics.items()))

    if not available and (every or requested is None or (not isinstance(requested, str) and not requested)):
        others = ", ".join(f"{t} ({m})" for t, m in sorted(types.items())) or "none"
        raise RecordingError(f"{path}: no sensor_msgs/PointCloud2 topic (topics: {others})")
    if every:
        return sorted(available)
    if requested is None or (not isinstance(requested, str) and len(requested) == 0):
        if len(available) > 1:
            raise RecordingError(f"{path}: {len(available)} PointCloud2 topics, choose with --topic (or "
                                 f"--all-topics): {listing(available)}")
        return list(available)
    topics = [requested] if isinstance(requested, str) else [str(t) for t in requested]
    chosen = []
    for t in topics:
        if t not in available:
            if t in types:
                raise RecordingError(f"{path} [{t}]: topic is {types[t]}, not sensor_msgs/PointCloud2 "
                                     f"(PointCloud2 topics: {listing(available) or 'none'})")
            raise RecordingError(f"{path} [{t}]: no such topic (PointCloud2 topics: {listing(available) or 'none'})")
        if t not in chosen:
            chosen.append(t)
    return chosen


