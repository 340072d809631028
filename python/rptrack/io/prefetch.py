"""Reading ahead: a recording's frames read, decoded and filtered in a thread while the tracker runs.

Offline, every frame is first read (a bag chunk decompressed, a PointCloud2 decoded, the range gate and the
flying-pixel filter applied) and then tracked; the two take similar time, and most of both runs in native
code that releases the GIL. With the reading in a thread of its own, the wall time is about that of the
slower of the two instead of their sum. The frames come out in the order they were read, so the results
are those of reading in line; an error in the reader is raised where the frame it broke on would have come.

``RPTRACK_READ_AHEAD`` (environment) sets how many frames are read ahead by default (4); 0 reads in line,
without the thread: the baseline that benches/bench_recording.py compares the pipelined run with.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Iterable, Iterator
from typing import TypeVar

__all__ = ["DEFAULT_DEPTH", "prefetched", "read_ahead"]

T = TypeVar("T")
_END = object()
DEFAULT_DEPTH = 4


def read_ahead() -> int:
    """Frames read ahead by default: ``RPTRACK_READ_AHEAD`` where set (0: in line), else :data:`DEFAULT_DEPTH`."""
    text = os.environ.get("RPTRACK_READ_AHEAD", "").strip()
    if not text:
        return DEFAULT_DEPTH
    try:
        depth = int(text)
    except ValueError:
        raise ValueError(f"RPTRACK_READ_AHEAD must be a whole number of frames (0: read in line), got {text!r}") \
            from None
    if depth < 0:
        raise ValueError(f"RPTRACK_READ_AHEAD must be 0 or more, got {depth}")
    return depth


def prefetched(items: Iterable[T], depth: int | None = None) -> Iterator[T]:
    """``items`` in order, produced up to ``depth`` ahead by a reader thread (None: :func:`read_ahead`; 0:
    in line, no thread).

    The reader stops when the consumer stops (an error, Ctrl-C, an early break) and is joined before this
    generator ends, so that whatever ``items`` reads from can be closed right after."""
    depth = read_ahead() if depth is None else int(depth)
    if depth <= 0:
        yield from items
        return
    out: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(entry) -> bool:
        while not stop.is_set():
            try:
                out.put(entry, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def read():
        try:
            for item in items:
                if not put((item, None)):
                    return
            put((_END, None))
        except BaseException as e:  # raised in the consumer, in order
            put((_END, e))

    reader = threading.Thread(target=read, name="rptrack-reader", daemon=True)
    reader.start()
    try:
        while True:
            item, error = out.get()
            if item is _END:
                if error is not None:
                    raise error
                return
            yield item
    finally:
        stop.set()
        reader.join()
