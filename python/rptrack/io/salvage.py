"""What is left of a damaged recording: the messages before the damage, read without the file's index.

A recorder that is killed leaves its file without the parts written at the end (a ROS 1 bag's index, an
MCAP file's summary and footer, a ROS 2 bag's metadata.yaml), a copy that runs out of space cuts it anywhere,
and a bad disk corrupts a chunk. The regular readers (rosbags, mcap) refuse such files or stop with an error.
Here each format is read front to back without its index, record by record, up to the first record that
cannot be read (:mod:`rptrack.io.scanners`).

:class:`SalvagedRecording` serves those messages like any other recording, and says where the file broke in
one line (a :class:`~rptrack.io.frames.RecordingWarning` when it is opened, and :attr:`broken` for a run's
summary). Nothing read means a :class:`~rptrack.io.frames.RecordingError`, as for any unreadable file.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from rptrack.io.base import choose_topics
from rptrack.io.frames import RecordingError, warn
from rptrack.io.messages import TFMESSAGE, MessageRecording, broken_line
from rptrack.io.scanners import Damage, RawMessage, scanner_of


def storage_files(path: Path) -> list[Path]:
    """The files of a recording: the file itself, or a ROS 2 bag folder's .mcap / .db3 files (in name order:
    the order a split bag was written in)."""
    if path.is_dir():
        return sorted(p for p in path.iterdir() if p.suffix in (".mcap", ".db3") and p.is_file())
    return [path]


class SalvagedRecording(MessageRecording):
    """The readable messages of a damaged recording (see the module docstring).

    ``reason`` says why the regular reader refused the file. :attr:`broken` says, in one line, where the
    recording breaks off ("" when every file was read to its end); :attr:`read_messages` counts the messages
    before that.
    """

    def __init__(self, path: Path, topics: str | Iterable[str] | None = None, start: float | None = None,
                 duration: float | None = None, *, all_topics: bool = False, reason: str = ""):
        super().__init__(Path(path), start, duration)
        path = self.path
        self.files = storage_files(path)
        self._scanners = [(f, scanner_of(f)) for f in self.files]
        if not self.files or any(s is None for _, s in self._scanners):
            raise RecordingError(f"{path}: not a readable ROS bag ({reason or 'unknown format'})")
        self._warned: set[str] = set()
        self._stores: dict[str, Any] = {}
        self.broken = ""
        counts: dict[str, int] = {}
        types: dict[str, str] = {}
        self.start_ns: int | None = None
        self.read_messages = 0
        damage = None
        for f, scan in self._scanners:
            try:
                for m in scan(f):
                    topic = m.connection.topic
                    types.setdefault(topic, m.connection.msgtype)
                    counts[topic] = counts.get(topic, 0) + 1
                    self.start_ns = m.log_ns if self.start_ns is None else min(self.start_ns, m.log_ns)
                    self.read_messages += 1
            except Damage as err:
                damage = (f, err)
                break
            except OSError as err:
                damage = (f, Damage("the start", f"cannot be read ({err.strerror or err})"))
                break
        if self.read_messages == 0:
            why = reason or (damage[1].why if damage else "no messages")
            at = f"; {damage[0]} breaks at {damage[1].where}: {damage[1].why}" if damage and reason else ""
            raise RecordingError(f"{path}: not a readable ROS bag ({why}{at}); no message could be read")
        if damage is not None:
            f, err = damage
            self.broken = broken_line(f, err.where, err.why, self.read_messages)
            warn(f"{path}: {reason or 'damaged'}; reading the {self.read_messages} messages before the damage: "
                 f"{f} breaks off at {err.where} ({err.why})")
        else:
            warn(f"{path}: read without its index ({reason}); all {self.read_messages} messages read")
        self.topic_types = types
        pc2 = ("sensor_msgs/msg/PointCloud2",)
        self.available_topics = {t: n for t, n in counts.items() if types[t] in pc2}
        self.topics = choose_topics(path, topics, self.available_topics, self.topic_types, all_topics)
        self.frame_ids  # noqa: B018 - checks that the first message decodes

    def _store(self, encoding: str):
        ts = self._stores.get(encoding)
        if ts is None:
            from rosbags.typesys import Stores, get_types_from_msg, get_typestore

            ts = get_typestore(Stores.ROS1_NOETIC if encoding == "ros1" else Stores.ROS2_HUMBLE)
            if TFMESSAGE[0] not in ts.types:  # rosbags' Noetic store has no tf2_msgs
                ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TFMESSAGE[0]))
            self._stores[encoding] = ts
        return ts

    def _decode(self, m: RawMessage):
        ts = self._store(m.connection.encoding)
        if m.connection.encoding == "ros1":
            return ts.deserialize_ros1(m.data, m.connection.msgtype)
        return ts.deserialize_cdr(m.data, m.connection.msgtype)

    def _messages(self, topics, start_ns=None, stop_ns=None) -> Iterator[tuple[Any, int, Any]]:
        wanted = set(topics)
        for f, scan in self._scanners:
            try:
                for m in scan(f):
                    conn = m.connection
                    if conn.topic not in wanted:
                        continue
                    if (start_ns is not None and m.log_ns < start_ns) or (stop_ns is not None and m.log_ns >= stop_ns):
                        continue
                    try:
                        msg = self._decode(m)
                    except Exception as err:  # noqa: BLE001 - rosbags raises several types on bad data
                        self._undecodable(conn.topic, m.log_ns, err)
                        continue
                    yield conn, m.log_ns, msg
            except (Damage, OSError):
                return  # where it broke, said when the recording was opened

    def _first_ns(self) -> int:
        return self.start_ns or 0
