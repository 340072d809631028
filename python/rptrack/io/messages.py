"""What the readers of ROS messages share: the frames and static transforms of deserialised messages, and
:class:`MessageRecording`, the recording built on a reader's ``(channel, log time ns, message)`` stream.

Three readers build on it: :class:`rptrack.io.bag.BagRecording` (rosbags: ROS 1 bags, ROS 2 bag folders and
.db3 files), :class:`rptrack.io.mcap_file.McapRecording` (the mcap library: standalone .mcap files of either
profile) and :class:`rptrack.io.salvage.SalvagedRecording` (what is left of a damaged file). It imports none of
them, so that they import it and not each other.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from rptrack.io.base import Recording
from rptrack.io.frames import (
    Frame,
    RecordingError,
    SkipFrame,
    StaticTransform,
    normalize_frame_id,
    ns_to_seconds,
    warn,
    where,
)
from rptrack.io.pointcloud2 import decode_cloud, stamp_of

__all__ = ["POINTCLOUD2", "TFMESSAGE", "TF_STATIC", "MessageRecording", "Unreadable", "broken_line", "first_line"]

POINTCLOUD2 = ("sensor_msgs/msg/PointCloud2", "sensor_msgs/PointCloud2")
TFMESSAGE = ("tf2_msgs/msg/TFMessage", "tf2_msgs/TFMessage")
TF_STATIC = "/tf_static"


def first_line(err: BaseException) -> str:
    """The first line of an error's text (the user gets one line), without its closing full stop."""
    text = str(err).strip() or type(err).__name__
    return text.splitlines()[0].rstrip(".")


class Unreadable(RecordingError):
    """The regular reader cannot open the file at all (the salvage reader may still read part of it)."""

    def __init__(self, message: str, reason: str):
        super().__init__(message)
        self.reason = reason


def broken_line(path: Path, where: str, why: str, n: int) -> str:
    """Where a recording broke off, in the words of the warning and the run's summary."""
    return f"{path} breaks off at {where} ({why}): {n} messages read before it, tracked up to there"


def frame_of(path: Path, topic: str, msg: Any, log_time_ns: int, warned: set) -> Frame:
    """The frame of one deserialised PointCloud2 message (any reader's: rosbags', mcap-ros1's, mcap-ros2's),
    stamped with its header stamp, or its receive time where the header's is unset."""
    try:
        stamp = stamp_of(msg)
    except (RecordingError, AttributeError):
        stamp = 0.0
    if stamp == 0.0 and log_time_ns != 0:  # an unset header (a zero stamp at receive time 0 is simulated time 0)
        stamp = ns_to_seconds(log_time_ns)
        if topic not in warned:
            warned.add(topic)
            warn(f"{where(path, topic)}: header stamps are zero; using the recording's receive times")
    try:
        cloud = decode_cloud(msg, stamp=stamp)
    except SkipFrame as err:
        raise SkipFrame(f"{where(path, topic)}: message at {stamp!r} s: {err}") from None
    except RecordingError as err:
        raise RecordingError(f"{where(path, topic)}: {err}") from None
    return Frame(cloud.points, stamp, normalize_frame_id(str(msg.header.frame_id)), topic, cloud.times,
                 grid=cloud.grid)


def transforms_of(msgs: Iterable[Any]) -> list[StaticTransform]:
    """Static transforms, the last one published for each child frame, in order of first appearance."""
    out: dict[str, StaticTransform] = {}
    for msg in msgs:
        for tf in msg.transforms:
            t, r = tf.transform.translation, tf.transform.rotation
            child = normalize_frame_id(str(tf.child_frame_id))
            out[child] = StaticTransform(normalize_frame_id(str(tf.header.frame_id)), child,
                                         np.array([t.x, t.y, t.z], np.float64),
                                         np.array([r.x, r.y, r.z, r.w], np.float64))
    return list(out.values())


class MessageRecording(Recording):
    """What every message reader does once it yields ``(channel, log time ns, message)`` from ``_messages``:
    frames in the --start/--duration window, the first frame_id of a topic, and /tf_static."""

    topic_types: dict[str, str]
    _warned: set[str]
    broken: str = ""  # where the recording broke off ("" while it did not)

    def _break(self, where: str, why: str, n: int):
        """A pass that read ``n`` messages met damage: warn once, and remember where for the summary."""
        if not self.broken:
            self.broken = broken_line(self.path, where, why, n)
            warn(self.broken)

    def _undecodable(self, topic: str, log_time_ns: int, err: BaseException):
        """A message that cannot be decoded is skipped, with a warning naming it."""
        self.skipped += 1
        warn(f"{where(self.path, topic)}: message at {ns_to_seconds(log_time_ns)!r} s cannot be decoded "
             f"({first_line(err)}); skipped")

    def _messages(self, topics, start_ns=None, stop_ns=None) -> Iterator[tuple[Any, int, Any]]:
        raise NotImplementedError

    def _first_ns(self) -> int:
        """The log time (ns) the --start window counts from."""
        raise NotImplementedError

    def _frames(self) -> Iterator[Frame]:
        start_ns, stop_ns = self._window_ns(self._first_ns())
        for channel, t, msg in self._messages(self.topics, start_ns, stop_ns):
            try:
                frame = frame_of(self.path, channel.topic, msg, t, self._warned)
            except SkipFrame as err:
                self.skipped += 1
                warn(f"{err}; frame skipped")
                continue
            yield frame

    def _peek_frame_id(self, topic: str) -> str:
        for _, _, msg in self._messages([topic]):
            return normalize_frame_id(str(msg.header.frame_id))
        return ""

    def static_transforms(self) -> list[StaticTransform]:
        if self.topic_types.get(TF_STATIC) not in TFMESSAGE:
            return []
        try:
            return transforms_of(msg for _, _, msg in self._messages([TF_STATIC]))
        except AttributeError as err:
            raise RecordingError(f"{where(self.path, TF_STATIC)}: not a tf2_msgs/TFMessage ({err})") from None
