"""ROS recordings: ROS 1 ``.bag``, ROS 2 bag folders (sqlite3 or mcap storage) and standalone ``.db3`` files,
read with ``rosbags`` (``AnyReader``); standalone ``.mcap`` files and ROS 2 bag folders of one .mcap file with
``mcap`` (:mod:`rptrack.io.mcap_file`), except a ROS 2 one without definitions its decoder reads, which rosbags
reads with its store of standard types.

Frames come from sensor_msgs/PointCloud2 topics, stamped with their header stamp (the receive time when the
header stamp is zero but the receive time is not: an unset header, with a warning). Frame ids lose a leading
``/`` (ROS 1 style) here and in :meth:`static_transforms`, so that both name the same TF frames.

Damaged files: one that the regular reader refuses (cut off, no index or summary) is read front to back up
to its damage by :mod:`rptrack.io.salvage`; one that breaks while it is read (a corrupt chunk) ends there.
Either way the frames before the damage come out, a one-line warning says where it broke, and
``recording.broken`` keeps that line for the run's summary; only a file with nothing readable is an error.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from rptrack.io.base import Recording, choose_topics
from rptrack.io.frames import RecordingError
from rptrack.io.mcap_file import McapRecording, NeedsTypeStore, mcap_profile, single_mcap
from rptrack.io.messages import POINTCLOUD2, MessageRecording, Unreadable, first_line
from rptrack.io.salvage import SalvagedRecording

__all__ = ["BagRecording", "McapRecording", "open_bag"]


def open_bag(path: Path, topics=None, start=None, duration=None, *, all_topics: bool = False) -> Recording:
    """The reader of a ``.bag`` / ``.db3`` / ``.mcap`` file or a ROS 2 bag folder; a damaged one that the
    regular reader refuses is salvaged (see the module docstring)."""
    try:
        profile, storage = None, None
        if path.suffix.lower() == ".mcap" and path.is_file():
            profile = mcap_profile(path)
        elif path.is_dir():
            storage = single_mcap(path)
            profile = "ros2" if storage is not None else None
        if profile in ("ros1", "ros2"):
            try:
                return McapRecording(path, topics, start, duration, all_topics=all_topics, profile=profile,
                                     storage=storage)
            except NeedsTypeStore:
                pass  # rosbags, with its store of standard types
        return BagRecording(path, topics, start, duration, all_topics=all_topics)
    except RecordingError as err:
        if not isinstance(err, Unreadable):
            raise
        reason = err.reason
    return SalvagedRecording(path, topics, start, duration, all_topics=all_topics, reason=reason)


def _open_reader(path: Path):
    """An open AnyReader over ``path``, its message types built from the definitions the bag carries (ROS 1 bags,
    MCAP files and rosbag2 from Humble on carry them). Only a bag without any (older rosbag2) gets a whole
    store of standard types to read with: building one costs about 0.1 s of every run's start."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    reader = AnyReader([path])
    try:
        reader.open()
        return reader
    except AnyReaderError:
        pass  # no definitions in the bag (or not readable at all: then the second try says why)
    from rosbags.typesys import Stores, get_typestore

    store = Stores.ROS1_NOETIC if path.suffix.lower() == ".bag" else Stores.ROS2_HUMBLE
    reader = AnyReader([path], default_typestore=get_typestore(store))
    reader.open()
    return reader

class BagRecording(MessageRecording):
    """A ROS 1 bag, a ROS 2 bag folder, or a standalone .db3 / ros2-profile .mcap, via rosbags."""

    def __init__(self, path: Path, topics: str | Iterable[str] | None = None, start: float | None = None,
                 duration: float | None = None, *, all_topics: bool = False):
        super().__init__(Path(path), start, duration)
        path = self.path
        self._reader = None
        try:
            reader = _open_reader(path)
        except Exception as err:  # rosbags raises several types; the user needs one line
            raise Unreadable(f"{path}: not a readable ROS bag ({_hint(path, err)})", _hint(path, err)) from None
        self._reader = reader
        try:
            infos = reader.topics
            self.topic_types = {t: str(i.msgtype) for t, i in infos.items()}
            self.available_topics = {t: int(i.msgcount) for t, i in infos.items() if i.msgtype in POINTCLOUD2}
            self.topics = choose_topics(path, topics, self.available_topics, self.topic_types, all_topics)
            self._warned: set[str] = set()
            self.frame_ids  # noqa: B018 - read now: peeking later would interleave with an iteration
        except BaseException:
            self.close()
            raise

    def close(self):
        if self._reader is not None:
            reader, self._reader = self._reader, None
            try:
                reader.close()
            except Exception:  # noqa: BLE001 - closing a broken bag must not hide the first error
                pass

    def _open_reader(self):
        if self._reader is None:
            raise RecordingError(f"{self.path}: the recording is closed")
        return self._reader

    def _connections(self, topics):
        return [c for c in self._open_reader().connections if c.topic in topics]

    def _messages(self, topics, start_ns=None, stop_ns=None) -> Iterator[tuple[Any, int, Any]]:
        """(connection, log time ns, deserialised message); bad messages are skipped with a warning."""
        reader = self._open_reader()
        conns = self._connections(topics)
        if not conns:
            return
        gen = reader.messages(connections=conns, start=start_ns, stop=stop_ns)
        n, last = 0, None
        while True:
            try:
                conn, t, raw = next(gen)
            except StopIteration:
                return
            except Exception as err:  # noqa: BLE001 - a damaged bag: what came before it is kept
                if n == 0:
                    raise RecordingError(f"{self.path}: cannot read further ({_hint(self.path, err)})") from None
                self._break(f"the message after +{(last - reader.start_time) * 1e-9:.3f} s", _hint(self.path, err), n)
                return
            n, last = n + 1, t
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as err:  # noqa: BLE001
                self._undecodable(conn.topic, t, err)
                continue
            yield conn, t, msg

    def _first_ns(self) -> int:
        return self._open_reader().start_time

def _hint(path: Path, err: BaseException) -> str:
    text = first_line(err)
    low = text.lower()
    if "index" in low and path.suffix.lower() == ".bag":
        return "its index is damaged or missing (truncated, or recording was interrupted); `rosbag reindex` " \
               "can repair it"
    if "end magic" in low or "footer" in low:
        return "it ends before its footer (truncated); `mcap recover` can repair it"
    if "malformed" in low:
        return f"{text}: truncated or damaged"
    return text
