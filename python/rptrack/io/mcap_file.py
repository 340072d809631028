"""Standalone ``.mcap`` files of either profile, and ROS 2 bag folders of one .mcap file, read with the ``mcap``
library: ``mcap-ros2-support`` decodes the ROS 2 profile's CDR messages and ``mcap-ros1-support`` the ROS 1
profile's (which rosbags refuses).

Why not rosbags for ROS 2 MCAP files too: opening one through rosbags' AnyReader costs its ROS 1 and ROS 2
readers' imports (ruamel.yaml among them) and a message type store built from the file's definitions, about
0.1 s of every run's start (issue 12: the first frame within 0.5 s); the mcap library reads the same messages
as fast. A file whose clouds or transforms the ROS 2 decoder cannot read (no schema, or IDL schemas) raises
:class:`NeedsTypeStore`, and :func:`rptrack.io.bag.open_bag` gives it to rosbags instead, which brings its own
store of standard types.

Damage: a ROS 2 file cut off before its footer (a recorder that was killed), or whose summary fails its CRC, is
:class:`~rptrack.io.messages.Unreadable` here, as it is for rosbags, so that :mod:`rptrack.io.salvage` reads it
up to the damage as before; a ROS 1 file is read linearly up to its last complete message, with a warning. A
file written without a summary or without chunk indexes is read front to back, in file order. A file that
breaks while it is read (a corrupt chunk) ends there, with the frames before it: chunks' CRCs are checked (the
mcap library does not by default, and a corrupt uncompressed chunk would give wrong points, not an error).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from rptrack.io.base import choose_topics
from rptrack.io.frames import RecordingError, warn, where
from rptrack.io.messages import POINTCLOUD2, MessageRecording, Unreadable, broken_line, first_line

__all__ = ["MCAP_MAGIC", "McapRecording", "NeedsTypeStore", "mcap_profile", "single_mcap"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
TRUNCATED = "it ends before its footer (truncated); `mcap recover` can repair it"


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


def single_mcap(folder: Path) -> Path | None:
    """The one uncompressed .mcap file of a ROS 2 bag folder, which :class:`McapRecording` reads as rosbags would
    read the folder (the file holds its own schemas, channels and counts); None for anything else (sqlite3
    storage, a bag split into several files, file compression, an unreadable metadata.yaml): rosbags reads
    those."""
    import yaml

    try:
        with open(folder / "metadata.yaml", encoding="utf-8") as fh:
            info = yaml.load(fh, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))["rosbag2_bagfile_information"]
        files = info["relative_file_paths"]
        if info.get("storage_identifier") != "mcap" or info.get("compression_format") or len(files) != 1:
            return None
        file = folder / str(files[0])
    except Exception:  # noqa: BLE001 - whatever is odd about it, rosbags says what
        return None
    return file if file.suffix == ".mcap" and file.is_file() and mcap_profile(file) == "ros2" else None


class NeedsTypeStore(Exception):
    """A ROS 2 MCAP file whose clouds or transforms carry no definition the ROS 2 decoder reads."""


def _decoder_factory(profile: str):
    if profile == "ros1":
        from mcap_ros1.decoder import DecoderFactory
    else:
        from mcap_ros2.decoder import DecoderFactory
    return DecoderFactory()


class McapRecording(MessageRecording):
    """A standalone .mcap file with the ``ros1`` or ``ros2`` profile, via mcap (see the module docstring)."""

    def __init__(self, path: Path, topics: str | Iterable[str] | None = None, start: float | None = None,
                 duration: float | None = None, *, all_topics: bool = False, profile: str = "ros2",
                 storage: Path | None = None):
        """``path``: the recording as the user named it; ``storage``: the .mcap file to read, where that is not
        ``path`` itself (a ROS 2 bag folder's only file, :func:`single_mcap`)."""
        from mcap.reader import make_reader

        if profile not in ("ros1", "ros2"):
            raise ValueError(f"an MCAP profile 'ros1' or 'ros2' is needed, got {profile!r}")
        super().__init__(Path(path), start, duration)
        self.storage = Path(storage) if storage is not None else self.path
        path = self.storage
        self.profile = profile
        self._factory = _decoder_factory(profile)
        self._decoders: dict[int, Any] = {}
        self._warned: set[str] = set()
        self._make_reader = make_reader
        self.truncated = False
        self.linear = False  # read front to back (no chunk indexes), in file order
        self._closed = False
        try:
            with open(path, "rb") as fh:
                self._scan(fh)
        except OSError as err:
            raise RecordingError(f"{self.storage}: cannot be read ({err.strerror or err})") from None
        path = self.path
        if profile == "ros2":
            self._check_decodable()
        self.topics = choose_topics(path, topics, self.available_topics, self.topic_types, all_topics)
        self.frame_ids  # noqa: B018 - checks that the first message decodes

    def _scan(self, fh):
        """Channels, schemas and message counts, from the summary or, without one, a pass over the file."""
        channels, schemas, counts = {}, {}, {}
        self.start_ns = None
        try:
            summary = self._make_reader(fh, validate_crcs=True).get_summary()
        except Exception:  # noqa: BLE001 - no footer (cut off), or a summary that fails its CRC
            if self.profile == "ros2":
                raise Unreadable(f"{self.path}: not a readable ROS bag ({TRUNCATED})", TRUNCATED) from None
            summary = None
        # Without chunk indexes (a file written without a summary, or unchunked) the messages are read front to
        # back: the library's own fallback would neither check the CRCs nor spare the memory of sorting them.
        self.linear = summary is None or not summary.chunk_indexes
        self._summary = summary
        if summary is not None and summary.statistics is not None:
            channels, schemas = dict(summary.channels), dict(summary.schemas)
            counts = dict(summary.statistics.channel_message_counts)
            self.start_ns = summary.statistics.message_start_time
        else:
            from mcap.reader import NonSeekingReader

            fh.seek(0)
            n = 0
            try:
                linear = NonSeekingReader(fh, validate_crcs=True)
                for schema, channel, message in linear.iter_messages(log_time_order=False):
                    channels[channel.id] = channel
                    if schema is not None:
                        schemas[schema.id] = schema
                    counts[channel.id] = counts.get(channel.id, 0) + 1
                    t = message.log_time
                    self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
                    n += 1
            except Exception as err:  # noqa: BLE001
                if n == 0:
                    raise RecordingError(f"{self.path}: not a readable MCAP file ({first_line(err)})") from None
                self.truncated = True
                self.broken = broken_line(self.path, f"message {n + 1}", first_line(err), n)
                warn(f"{self.path}: MCAP file is truncated ({first_line(err)}); reading its first {n} messages")
        self._channels, self._schemas = channels, schemas
        self.topic_types, self.available_topics = {}, {}
        for cid, ch in channels.items():
            schema = schemas.get(ch.schema_id)
            name = schema.name if schema is not None else "?"
            self.topic_types[ch.topic] = name
            if name in POINTCLOUD2:
                self.available_topics[ch.topic] = self.available_topics.get(ch.topic, 0) + int(counts.get(cid, 0))

    def _check_decodable(self):
        """Raises :class:`NeedsTypeStore` where a channel has no definition the ROS 2 decoder reads (none, IDL,
        or one it cannot parse); checked for every channel before the topics are chosen (a cloud topic
        without a schema would not even be known as a cloud)."""
        for ch in self._channels.values():
            schema = self._schemas.get(ch.schema_id)
            try:
                dec = self._factory.decoder_for(ch.message_encoding, schema)  # built once, kept by the factory
            except Exception:  # noqa: BLE001 - a definition it cannot parse (empty, or not .msg syntax)
                dec = None
            if dec is None:
                raise NeedsTypeStore(f"{self.path}: {ch.topic} has no ros2msg definition the decoder reads")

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

        try:
            fh = open(self.storage, "rb")  # one handle per pass: passes may interleave
        except OSError as err:
            raise RecordingError(f"{self.storage}: cannot be read ({err.strerror or err})") from None
        with fh:
            yield from self._messages_from(fh, NonSeekingReader, topics, start_ns, stop_ns)

    def _messages_from(self, fh, non_seeking, topics, start_ns, stop_ns):
        if self.truncated or self.linear:
            gen = non_seeking(fh, validate_crcs=True).iter_messages(topics=list(topics), log_time_order=False)
        else:
            # The window is handed to the index, which skips the chunks outside it (--start into a long recording
            # reads only what it needs); the checks below stay for the linear passes.
            gen = self._seeking_reader(fh).iter_messages(
                topics=list(topics), starting_at=start_ns, ending_before=stop_ns, log_time_order=True)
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
                    raise RecordingError(f"{self.path}: cannot read further ({first_line(err)})") from None
                self._break(f"the message after +{(last - (self.start_ns or last)) * 1e-9:.3f} s", first_line(err), n)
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
                self._undecodable(channel.topic, t, err)
                continue
            yield channel, t, msg

    def _seeking_reader(self, fh):
        """A reader of ``fh`` through its chunk indexes that knows the summary read when the file was opened.

        mcap reads a file's summary anew for each reader, and each pass over the file (the first cloud's frame_id,
        /tf_static, the frames) makes one: a 10-minute ToF recording's 1500 chunk indexes took 10 ms to read and
        check every time, four times before its first frame reached the tracker. The summary is handed to the
        reader where the library keeps it (``SeekingReader._summary``, mcap 1.x); a reader without that attribute
        reads its own, as before."""
        reader = self._make_reader(fh, validate_crcs=True)
        if self._summary is not None and getattr(reader, "_summary", False) is None:
            reader._summary = self._summary
        return reader

    def _first_ns(self) -> int:
        return self.start_ns or 0
