"""ROS recordings: ROS 1 ``.bag``, ROS 2 bag folders (sqlite3 or mcap storage), standalone ``.db3`` and
``.mcap`` files, read with ``rosbags`` (``AnyReader``); ``.mcap`` files with the ``ros1`` profile (which
AnyReader refuses) with ``mcap`` and ``mcap-ros1-support``.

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

import numpy as np

from rptrack.io.base import Recording, choose_topics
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

POINTCLOUD2 = ("sensor_msgs/msg/PointCloud2", "sensor_msgs/PointCloud2")
TFMESSAGE = ("tf2_msgs/msg/TFMessage", "tf2_msgs/TFMessage")
TF_STATIC = "/tf_static"
MCAP_MAGIC = b"\x89MCAP0\r\n"


def _first_line(err: BaseException) -> str:
    text = str(err).strip() or type(err).__name__
    return text.splitlines()[0].rstrip(".")


def mcap_profile(path: Path) -> str | None:
    """The profile of an MCAP file's header ('ros1', 'ros2', ...); None when it is not an MCAP file."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError as err:
        raise RecordingError(f"{path}: cannot be read ({err.strerror or err})") from None
    if not head.startswith(MCAP_MAGIC):
        return None
    # Header record: opcode 0x01, uint64 length, then the profile as a uint32-length-prefixed string.
    rec = head[len(MCAP_MAGIC):]
    if len(rec) < 13 or rec[0] != 0x01:
        return ""
    n = int.from_bytes(rec[9:13], "little")
    return rec[13:13 + n].decode("utf-8", "replace")


def open_bag(path: Path, topics=None, start=None, duration=None, *, all_topics: bool = False) -> Recording:
    """The reader of a ``.bag`` / ``.db3`` / ``.mcap`` file or a ROS 2 bag folder; a damaged one that the
    regular reader refuses is salvaged (see the module docstring)."""
    try:
        if path.suffix.lower() == ".mcap" and mcap_profile(path) == "ros1":
            return McapRos1Recording(path, topics, start, duration, all_topics=all_topics)
        return BagRecording(path, topics, start, duration, all_topics=all_topics)
    except RecordingError as err:
        if not isinstance(err, Unreadable):
            raise
        reason = err.reason
    from rptrack.io.salvage import SalvagedRecording

    return SalvagedRecording(path, topics, start, duration, all_topics=all_topics, reason=reason)


class Unreadable(RecordingError):
    """The regular reader cannot open the file at all (the salvage reader may still read part of it)."""

    def __init__(self, message: str, reason: str):
        super().__init__(message)
        self.reason = reason


def broken_line(path: Path, where: str, why: str, n: int) -> str:
    """Where a recording broke off, in the words of the warning and the run's summary."""
    return f"{path} breaks off at {where} ({why}): {n} messages read before it, tracked up to there"


def _frame(path: Path, topic: str, msg: Any, log_time_ns: int, warned: set) -> Frame:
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


def _transforms(msgs: Iterable[Any]) -> list[StaticTransform]:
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


class _MessageRecording(Recording):
    """What both bag readers do once they yield ``(channel, log time ns, message)`` from ``_messages``:
    frames in the --start/--duration window, the first frame_id of a topic, and /tf_static."""

    topic_types: dict[str, str]
    _warned: set[str]
    broken: str = ""  # where the recording broke off ("" while it did not)

    def _break(self, where: str, why: str, n: int):
        """A pass that read ``n`` messages met damage: warn once, and remember where for the summary."""
        if not self.broken:
            self.broken = broken_line(self.path, where, why, n)
            warn(self.broken)

    def _messages(self, topics, start_ns=None, stop_ns=None) -> Iterator[tuple[Any, int, Any]]:
        raise NotImplementedError

    def _first_ns(self) -> int:
        """The log time (ns) the --start window counts from."""
        raise NotImplementedError

    def _frames(self) -> Iterator[Frame]:
        start_ns, stop_ns = self._window_ns(self._first_ns())
        for channel, t, msg in self._messages(self.topics, start_ns, stop_ns):
            try:
                frame = _frame(self.path, channel.topic, msg, t, self._warned)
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
            return _transforms(msg for _, _, msg in self._messages([TF_STATIC]))
        except AttributeError as err:
            raise RecordingError(f"{where(self.path, TF_STATIC)}: not a tf2_msgs/TFMessage ({err})") from None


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


class BagRecording(_MessageRecording):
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
                self.skipped += 1
                warn(f"{where(self.path, conn.topic)}: message at {t * 1e-9!r} s cannot be decoded "
                     f"({_first_line(err)}); skipped")
                continue
            yield conn, t, msg

    def _first_ns(self) -> int:
        return self._open_reader().start_time


def _hint(path: Path, err: BaseException) -> str:
    text = _first_line(err)
    low = text.lower()
    if "index" in low and path.suffix.lower() == ".bag":
        return "its index is damaged or missing (truncated, or recording was interrupted); `rosbag reindex` " \
               "can repair it"
    if "end magic" in low or "footer" in low:
        return "it ends before its footer (truncated); `mcap recover` can repair it"
    if "malformed" in low:
        return f"{text}: truncated or damaged"
    return text


class McapRos1Recording(_MessageRecording):
    """A standalone .mcap file with the ros1 profile, via mcap and mcap-ros1-support.

    A file without its summary section (cut off while recording) is read linearly up to its last complete
    message, with a warning.
    """

    def __init__(self, path: Path, topics: str | Iterable[str] | None = None, start: float | None = None,
                 duration: float | None = None, *, all_topics: bool = False):
        from mcap.reader import make_reader
        from mcap_ros1.decoder import DecoderFactory

        super().__init__(Path(path), start, duration)
        path = self.path
        self._factory = DecoderFactory()
        self._decoders: dict[int, Any] = {}
        self._warned: set[str] = set()
        self._make_reader = make_reader
        self.truncated = False
        self._closed = False
        try:
            with open(path, "rb") as fh:
                self._scan(fh)
        except OSError as err:
            raise RecordingError(f"{path}: cannot be read ({err.strerror or err})") from None
        self.topics = choose_topics(path, topics, self.available_topics, self.topic_types, all_topics)
        self.frame_ids  # noqa: B018 - checks that the first message decodes

    def _scan(self, fh):
        """Channels, schemas and message counts, from the summary or, without one, a pass over the file."""
        channels, schemas, counts = {}, {}, {}
        self.start_ns = None
        try:
            summary = self._make_reader(fh).get_summary()
        except Exception:  # noqa: BLE001 - no footer: cut off
            summary = None
        if summary is not None and summary.statistics is not None:
            channels, schemas = dict(summary.channels), dict(summary.schemas)
            counts = dict(summary.statistics.channel_message_counts)
            self.start_ns = summary.statistics.message_start_time
        else:
            from mcap.reader import NonSeekingReader

            fh.seek(0)
            n = 0
            try:
                for schema, channel, message in NonSeekingReader(fh).iter_messages(log_time_order=False):
                    channels[channel.id] = channel
                    if schema is not None:
                        schemas[schema.id] = schema
                    counts[channel.id] = counts.get(channel.id, 0) + 1
                    t = message.log_time
                    self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
                    n += 1
            except Exception as err:  # noqa: BLE001
                if n == 0:
                    raise RecordingError(f"{self.path}: not a readable MCAP file ({_first_line(err)})") from None
                self.truncated = True
                self.broken = broken_line(self.path, f"message {n + 1}", _first_line(err), n)
                warn(f"{self.path}: MCAP file is truncated ({_first_line(err)}); reading its first {n} messages")
        self._channels, self._schemas = channels, schemas
        self.topic_types, self.available_topics = {}, {}
        for cid, ch in channels.items():
            schema = schemas.get(ch.schema_id)
            name = schema.name if schema is not None else "?"
            self.topic_types[ch.topic] = name
            if name in POINTCLOUD2:
                self.available_topics[ch.topic] = self.available_topics.get(ch.topic, 0) + int(counts.get(cid, 0))

    def close(self):
        self._closed = True

    def _decode(self, schema, channel, message):
        dec = self._decoders.get(channel.id)
        if dec is None:
            dec = self._factory.decoder_for(channel.message_encoding, schema)
            if dec is None:
                raise RecordingError(f"{where(self.path, channel.topic)}: no decoder for "
                                     f"{channel.message_encoding!r} messages")
            self._decoders[channel.id] = dec
        return dec(message.data)

    def _messages(self, topics, start_ns=None, stop_ns=None) -> Iterator[tuple[Any, int, Any]]:
        if self._closed:
            raise RecordingError(f"{self.path}: the recording is closed")
        from mcap.reader import NonSeekingReader

        with open(self.path, "rb") as fh:  # one handle per pass: passes may interleave
            yield from self._messages_from(fh, NonSeekingReader, topics, start_ns, stop_ns)

    def _messages_from(self, fh, non_seeking, topics, start_ns, stop_ns):
        if self.truncated:
            gen = non_seeking(fh).iter_messages(topics=list(topics), log_time_order=False)
        else:
            gen = self._make_reader(fh).iter_messages(topics=list(topics), log_time_order=True)
        n, last = 0, None
        while True:
            try:
                schema, channel, message = next(gen)
            except StopIteration:
                return
            except Exception as err:  # noqa: BLE001
                if self.truncated:
                    return  # the cut-off end, already warned about
                if n == 0:
                    raise RecordingError(f"{self.path}: cannot read further ({_first_line(err)})") from None
                self._break(f"the message after +{(last - (self.start_ns or last)) * 1e-9:.3f} s", _first_line(err), n)
                return
            t = message.log_time
            n, last = n + 1, t
            if start_ns is not None and t < start_ns:
                continue
            if stop_ns is not None and t >= stop_ns:
                if self.truncated:
                    continue
                return
            try:
                msg = self._decode(schema, channel, message)
            except RecordingError:
                raise
            except Exception as err:  # noqa: BLE001
                self.skipped += 1
                warn(f"{where(self.path, channel.topic)}: message at {t * 1e-9!r} s cannot be decoded "
                     f"({_first_line(err)}); skipped")
                continue
            yield channel, t, msg

    def _first_ns(self) -> int:
        return self.start_ns or 0
