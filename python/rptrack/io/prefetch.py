"""Reading ahead: a recording's frames read, decoded and filtered in a thread while the tracker runs.

Offline, every frame is first read (a bag chunk decompressed, a PointCloud2 decoded, the range gate and the
flying-pixel filter applied) and then tracked; the two take similar time, and most of both runs in native
code that releases the GIL. With the reading in a thread of its own, the wall time is about that of the
slower of the two instead of their sum. The frames come out in the order they were read, so the results
are those of reading in line; an error in the reader is raised where the frame it broke on would have come.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterable, Iterator
from typing import TypeVar

__all__ = ["prefetched"]

T = TypeVar("T")
_END = object()


def prefetched(items: Iterable[T], depth: int = 4) -> Iterator[T]:
    """``items`` in order, produced up to ``depth`` ahead by a reader thread.

    The reader stops when the consumer stops (an error, Ctrl-C, an early break) and is joined before this
    generator ends, so that whatever ``items`` reads from can be closed right after."""
    out: queue.Queue = queue.Queue(maxsize=max(1, int(depth)))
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
