"""Recording files read front to back, record by record, without their index: the messages up to the first
record that cannot be read, and where that is (:class:`Damage`). :mod:`rptrack.io.salvage` serves them as a
recording.

- ROS 1 ``.bag`` (format 2.0): records with their headers, chunks uncompressed, bz2 or lz4; a chunk cut off
  in the middle still gives the whole messages at its start;
- ``.mcap`` (ros1 or ros2 profile): its records, chunks uncompressed, zstd or lz4, their CRCs checked; a
  chunk cut off in the middle likewise;
- ROS 2 ``.db3``: the ``messages`` table in row order, the file served at the size its header states and
  every read past its real end an error (SQLite refuses a file shorter than it says, and would read the
  missing pages as zeros: messages with zeroed points).

Files are streamed (ROS 1, SQLite) or mapped (MCAP), never read into memory whole: a recording may be far
larger than memory.
"""

from __future__ import annotations

import bz2
import io
import itertools
import mmap
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from rptrack.io.mcap_file import MCAP_MAGIC
from rptrack.io.messages import first_line

ROS1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
MAX_HEADER = 1 << 24  # bytes: no ROS 1 record header is this long; a longer one is damage


class Damage(Exception):  # noqa: N818 - where a file stops being readable, not an error of ours
    """The file cannot be read beyond this point: ``where`` (a byte offset or a message), ``why``."""

    def __init__(self, where: str, why: str):
        super().__init__(f"{where}: {why}")
        self.where, self.why = where, why


@dataclass(frozen=True)
class Connection:
    """A topic as a damaged file describes it; ``encoding`` is 'ros1' or 'cdr'."""

    topic: str
    msgtype: str
    encoding: str
    definition: str = ""


@dataclass(frozen=True)
class RawMessage:
    connection: Connection
    log_ns: int
    data: bytes


def _after(first_ns: int | None, last_ns: int | None, where: str) -> str:
    """Where damage is, for people: after which message (by its log time from the first one), and
    ``where`` in the file."""
    if last_ns is None or first_ns is None:
        return f"the start ({where})"
    return f"the message after +{(last_ns - first_ns) * 1e-9:.3f} s ({where})"


def msgtype_name(name: str) -> str:
    """'sensor_msgs/PointCloud2' (ROS 1 style) as 'sensor_msgs/msg/PointCloud2' (rosbags' names)."""
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name


# --------------------------------------------------------------------------------------------- ROS 1


def _fields(header: memoryview, at: int) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos, end = 0, len(header)
    while pos < end:
        if pos + 4 > end:
            raise Damage(f"byte {at + pos}", "record header ends inside a field")
        (n,) = struct.unpack_from("<I", header, pos)
        pos += 4
        if n > end - pos:
            raise Damage(f"byte {at + pos}", "record header field runs past the header")
        field = bytes(header[pos:pos + n])
        pos += n
        name, sep, value = field.partition(b"=")
        if not sep:
            raise Damage(f"byte {at + pos - n}", "record header field without '='")
        out[name.decode("ascii", "replace")] = value
    return out


def _records(read, size: int, base: int = 0) -> Iterator[tuple[int, dict[str, bytes], bytes, bool]]:
    """(offset, header fields, data, whether complete) of the ROS 1 records that ``read(n)`` returns, ``size``
    bytes in all; offsets count from ``base`` (a chunk's records are numbered within the file). A chunk cut off
    by the end of the data comes out incomplete, before the :class:`Damage`."""
    pos = 0
    while pos < size:
        if size - pos < 4:
            raise Damage(f"byte {base + pos}", "the file ends inside a record (truncated)")
        (hlen,) = struct.unpack("<I", read(4))
        if hlen > MAX_HEADER:
            raise Damage(f"byte {base + pos}", f"a record header of {hlen} bytes (corrupt)")
        if hlen > size - pos - 8:
            raise Damage(f"byte {base + pos}", "the file ends inside a record (truncated)")
        header = _fields(memoryview(read(hlen)), base + pos + 4)
        (dlen,) = struct.unpack("<I", read(4))
        if dlen > size - pos - 8 - hlen:
            if header.get("op") == b"\x05":  # a chunk cut off: the whole records at its start are readable
                yield base + pos, header, read(size - pos - 8 - hlen), False
            what = "chunk" if header.get("op") == b"\x05" else "record"
            raise Damage(f"byte {base + pos}", f"the file ends inside the {what} there (truncated)")
        yield base + pos, header, read(dlen), True
        pos += 8 + hlen + dlen


def _decompress(kind: bytes, data: bytes, size: int, at: int) -> bytes:
    try:
        if kind == b"none":
            out = data
        elif kind == b"bz2":
            out = bz2.decompress(data)
        elif kind == b"lz4":
            import lz4.frame

            out = lz4.frame.decompress(data)
        else:
            raise Damage(f"byte {at}", f"chunk compression {kind.decode('ascii', 'replace')!r} is unknown")
    except Damage:
        raise
    except Exception as err:  # noqa: BLE001 - bz2/lz4 raise several types on corrupt data
        raise Damage(f"byte {at}", f"chunk cannot be decompressed ({first_line(err)})") from None
    if len(out) != size:
        raise Damage(f"byte {at}", f"chunk unpacks to {len(out)} bytes, its header says {size}")
    return out


def _u32(fields: dict[str, bytes], name: str, at: int) -> int:
    value = fields.get(name)
    if value is None or len(value) != 4:
        raise Damage(f"byte {at}", f"record without a valid {name!r} field")
    return struct.unpack("<I", value)[0]


def scan_ros1(path: Path) -> Iterator[RawMessage]:
    """The messages of a ROS 1 bag in file order, read without its index; :class:`Damage` where it breaks."""
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        if fh.read(len(ROS1_MAGIC)) != ROS1_MAGIC:
            raise Damage("byte 0", "not a ROS 1 bag (no '#ROSBAG V2.0' line)")
        conns: dict[int, Connection] = {}
        first = last = None
        try:
            for m in _ros1_records(fh.read, size - len(ROS1_MAGIC), len(ROS1_MAGIC), conns):
                first, last = m.log_ns if first is None else first, m.log_ns
                yield m
        except Damage as err:
            raise Damage(_after(first, last, err.where), err.why) from None


def _ros1_records(read, size: int, base: int, conns: dict[int, Connection]) -> Iterator[RawMessage]:
    for at, fields, data, complete in _records(read, size, base):
        op = fields.get("op", b"")
        if op == b"\x05" and not complete:
            inner = _partial(fields.get("compression", b"none").decode("ascii", "replace"), data)
            try:
                yield from _ros1_records(io.BytesIO(inner).read, len(inner), at, conns)
            except Damage:
                pass  # the cut, which the caller reports
        elif op == b"\x05":  # chunk
            unpacked = _u32(fields, "size", at)
            inner = io.BytesIO(_decompress(fields.get("compression", b"none"), data, unpacked, at))
            yield from _ros1_records(inner.read, unpacked, at, conns)
        elif op == b"\x07":  # connection: its data is a header of topic, type, md5sum, message_definition
            cid = _u32(fields, "conn", at)
            info = _fields(memoryview(data), at)
            topic = (info.get("topic") or fields.get("topic") or b"").decode("utf-8", "replace")
            conns[cid] = Connection(topic, msgtype_name(info.get("type", b"").decode("utf-8", "replace")), "ros1",
                                    info.get("message_definition", b"").decode("utf-8", "replace"))
        elif op == b"\x02":  # message data
            cid = _u32(fields, "conn", at)
            stamp = fields.get("time")
            if stamp is None or len(stamp) != 8:
                raise Damage(f"byte {at}", "message record without a valid 'time' field")
            secs, nsecs = struct.unpack("<II", stamp)
            conn = conns.get(cid)
            if conn is None:
                raise Damage(f"byte {at}", f"message of connection {cid}, which no record before it defines")
            yield RawMessage(conn, secs * 1_000_000_000 + nsecs, data)
        # bag header (0x03), index data (0x04) and chunk info (0x06): nothing to read


# --------------------------------------------------------------------------------------------- MCAP


class _Cut(Exception):  # noqa: N818 - internal: the records end inside one
    pass


def _take(buf: memoryview, pos: int, n: int) -> memoryview:
    if n < 0 or pos + n > len(buf):
        raise _Cut
    return buf[pos:pos + n]


def _mcap_string(buf: memoryview, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", _take(buf, pos, 4))
    return bytes(_take(buf, pos + 4, n)).decode("utf-8", "replace"), pos + 4 + n


def _partial(compression: str, data: bytes) -> bytes:
    """What the readable start of a cut-off chunk unpacks to (as much as a streaming decompressor gives);
    ``compression`` as MCAP ("", "zstd", "lz4") or ROS 1 ("none", "bz2", "lz4") name it."""
    if compression in ("", "none"):
        return data
    try:
        if compression == "bz2":
            return bz2.BZ2Decompressor().decompress(data)
        if compression == "zstd":
            import zstandard

            return zstandard.ZstdDecompressor().decompressobj().decompress(data)
        if compression == "lz4":
            import lz4.frame

            return lz4.frame.LZ4FrameDecompressor().decompress(data)
    except Exception:  # noqa: BLE001 - the cut may fall inside a block: nothing more to read
        return b""
    return b""


def _unpack_chunk(compression: str, data: bytes, size: int, at: int) -> bytes:
    try:
        if compression == "":
            out = data
        elif compression == "zstd":
            import zstandard

            out = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        elif compression == "lz4":
            import lz4.frame

            out = lz4.frame.decompress(data)
        else:
            raise Damage(f"byte {at}", f"chunk compression {compression!r} is unknown")
    except Damage:
        raise
    except Exception as err:  # noqa: BLE001 - decompressors raise several types on corrupt data
        raise Damage(f"byte {at}", f"chunk cannot be decompressed ({first_line(err)})") from None
    if len(out) != size:
        raise Damage(f"byte {at}", f"chunk unpacks to {len(out)} bytes, its header says {size}")
    return out


def _mcap_records(buf: memoryview, base: int, state: dict) -> Iterator[RawMessage]:
    """The messages of MCAP records in ``buf`` (file offsets from ``base``); schemas and channels go into
    ``state``. A record cut off at the end of ``buf`` raises :class:`_Cut` after the ones before it."""
    pos = 0
    while pos < len(buf):
        at = base + pos
        head = _take(buf, pos, 9)
        op, length = head[0], struct.unpack_from("<Q", head, 1)[0]
        if op == 0x06:  # a chunk: its records may be read even when the chunk itself is cut off
            body = buf[pos + 9:pos + 9 + length] if length <= len(buf) - pos - 9 else buf[pos + 9:]
            yield from _mcap_chunk(body, at, state, complete=len(body) == length)
            if len(body) < length:
                raise _Cut
        else:
            rec = _take(buf, pos + 9, length)
            if op == 0x03:  # schema
                sid = struct.unpack_from("<H", rec, 0)[0]
                name, q = _mcap_string(rec, 2)
                _, q = _mcap_string(rec, q)
                (n,) = struct.unpack_from("<I", _take(rec, q, 4))
                state["schemas"][sid] = (name, bytes(_take(rec, q + 4, n)).decode("utf-8", "replace"))
            elif op == 0x04:  # channel
                cid, sid = struct.unpack_from("<HH", _take(rec, 0, 4))
                topic, q = _mcap_string(rec, 4)
                encoding, _ = _mcap_string(rec, q)
                name, text = state["schemas"].get(sid, ("", ""))
                state["channels"][cid] = Connection(topic, msgtype_name(name),
                                                    "ros1" if encoding == "ros1" else "cdr", text)
            elif op == 0x05:  # message
                cid, _, log_ns, _ = struct.unpack_from("<HIQQ", _take(rec, 0, 22))
                conn = state["channels"].get(cid)
                if conn is None:
                    raise Damage(f"byte {at}", f"message on channel {cid}, which no record before it defines")
                yield RawMessage(conn, log_ns, bytes(rec[22:]))
            elif op == 0x0F:  # data end: the summary follows
                state["end"] = True
                return
        pos += 9 + length


def _mcap_chunk(body: memoryview, at: int, state: dict, complete: bool) -> Iterator[RawMessage]:
    try:
        _, _, size, crc = struct.unpack_from("<QQQI", _take(body, 0, 28))
        compression, q = _mcap_string(body, 28)
        (n,) = struct.unpack_from("<Q", _take(body, q, 8))
    except (_Cut, struct.error):
        raise _Cut from None
    data = bytes(body[q + 8:q + 8 + n])
    if complete and len(data) == n:
        inner = _unpack_chunk(compression, data, size, at)
        if crc and zlib.crc32(inner) != crc:
            raise Damage(f"byte {at}", "chunk fails its CRC check (corrupt)")
        yield from _mcap_records(memoryview(inner), at, state)
    else:  # cut off inside the chunk: the whole records at its start
        try:
            yield from _mcap_records(memoryview(_partial(compression, data)), at, state)
        except _Cut:
            pass
        raise _Cut


def scan_mcap(path: Path) -> Iterator[RawMessage]:
    """The messages of an MCAP file in file order, read without its summary (a chunk cut off in the middle
    gives its whole messages); :class:`Damage` where it breaks."""
    with open(path, "rb") as fh:
        if fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise Damage("byte 0", "not an MCAP file (no magic)")
        # Mapped, not read: a recording may be larger than memory. Not closed here: the views handed out
        # keep it alive, and it goes with the last of them.
        raw = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    state: dict = {"schemas": {}, "channels": {}, "end": False}
    first = last = None
    try:
        for m in _mcap_records(memoryview(raw)[len(MCAP_MAGIC):], len(MCAP_MAGIC), state):
            first, last = m.log_ns if first is None else first, m.log_ns
            yield m
    except (_Cut, struct.error):
        raise Damage(_after(first, last, f"byte {len(raw)}, its end"),
                     "the file ends inside a record (truncated)") from None
    except Damage as err:
        raise Damage(_after(first, last, err.where), err.why) from None
    if not state["end"]:
        raise Damage(_after(first, last, f"byte {len(raw)}, its end"), "the file ends before its summary (truncated)")


# --------------------------------------------------------------------------------------------- ROS 2 sqlite3


def _cut_vfs(path: Path):
    """An SQLite VFS (apsw, which rosbags reads sqlite3 bags with) that serves ``path`` at the size its
    header states and fails every read past the file's real end, so that a row stored in a page the cut
    took is an error instead of zeros. Returns (vfs, its name); ``vfs.unregister()`` when done."""
    import apsw

    with open(path, "rb") as fh:
        head = fh.read(100)
        real = os.fstat(fh.fileno()).st_size
    if not head.startswith(SQLITE_MAGIC):
        raise Damage("byte 0", "not an SQLite database (no magic)")
    page = int.from_bytes(head[16:18], "big")
    page = 65536 if page == 1 else page
    stated = page * int.from_bytes(head[28:32], "big")

    class CutFile(apsw.VFSFile):
        def xFileSize(self):  # noqa: N802 - the VFS interface's name
            return max(real, stated)

        def xRead(self, amount, offset):  # noqa: N802
            if offset + amount > real:
                raise apsw.IOError(f"page at byte {offset} is past the file's end at byte {real} (cut off)")
            return super().xRead(amount, offset)

    name = f"rptrack-salvage-{next(_VFS_IDS)}"

    class CutVFS(apsw.VFS):
        def __init__(self):
            super().__init__(name, "")

        def xOpen(self, filename, flags):  # noqa: N802
            return CutFile("", filename, flags)

    return CutVFS(), name


_VFS_IDS = itertools.count()


def scan_db3(path: Path) -> Iterator[RawMessage]:
    """The messages of a ROS 2 sqlite3 bag in row (recording) order; :class:`Damage` where it breaks."""
    import apsw

    vfs, name = _cut_vfs(path)
    try:
        try:
            con = apsw.Connection(str(path), flags=apsw.SQLITE_OPEN_READONLY, vfs=name)
            cols = {row[1] for row in con.execute("PRAGMA table_info(topics)")}
            fmt = ", serialization_format" if "serialization_format" in cols else ""
            conns = {}
            for row in con.execute(f"SELECT id, name, type{fmt} FROM topics"):
                encoding = "ros1" if (len(row) > 3 and row[3] == "ros1") else "cdr"
                conns[row[0]] = Connection(str(row[1]), msgtype_name(str(row[2])), encoding)
            rows = con.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY rowid")
        except apsw.Error as err:
            raise Damage("the start", f"its tables cannot be read ({first_line(err)})") from None
        try:
            n, first, last = 0, None, None
            while True:
                try:
                    row = next(rows, None)
                except apsw.Error as err:
                    raise Damage(_after(first, last, f"row {n + 1}"),
                                 f"{first_line(err)} (truncated or damaged)") from None
                if row is None:
                    return
                if not (isinstance(row[0], int) and isinstance(row[1], int) and isinstance(row[2], bytes)):
                    raise Damage(_after(first, last, f"row {n + 1}"), "a row of no message (damaged)")
                n, last = n + 1, row[1]
                first = last if first is None else first
                conn = conns.get(row[0])
                if conn is not None:
                    yield RawMessage(conn, row[1], row[2])
        finally:
            con.close()
    finally:
        vfs.unregister()


def scanner_of(path: Path):
    """The scanner for a file by its first bytes (the suffix may lie), or None when it is none of them."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(16)
    except OSError:
        return None
    if head.startswith(b"#ROSBAG"):
        return scan_ros1
    if head.startswith(MCAP_MAGIC):
        return scan_mcap
    if head.startswith(SQLITE_MAGIC):
        return scan_db3
    return None
