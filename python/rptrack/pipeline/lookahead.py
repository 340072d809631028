"""Offline, the next frame's per-point stages run while this frame's tracking does.

A frame's ground removal and background model (:meth:`rptrack.tracker.Tracker.prepare`) are Rust kernels that
release the GIL; its clusters, tracks, refinement and poses (:meth:`~rptrack.tracker.Tracker.finish`) are mostly
Python. The background model of frame k+1 depends on frames up to k only through the model itself, not on their
tracks, so frame k+1 is prepared in a worker thread while frame k is finished in the caller's: on two cores a
ToF frame then costs about the longer of the two parts instead of their sum. Frames are prepared in order, one
at a time, and finished in order, so the poses are those :meth:`~rptrack.tracker.Tracker.process` gives. A frame
whose preparation reads what finishing the earlier ones changes (before the floor is fitted, a scanned cloud
that the tracks compensate, a stamp going back) is prepared after them, as ``process`` would.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

from rptrack import _core


def enabled() -> bool:
    """Preparing ahead is on unless ``RPTRACK_TRACK_AHEAD=0`` (benchmarks compare the two)."""
    return os.environ.get("RPTRACK_TRACK_AHEAD", "1") != "0"


def split_threads(n: int) -> tuple[int, int]:
    """The kernel threads of the preparing and of the finishing thread while both run: ``n`` between them, at
    least one each (the preparing thread takes the odd one)."""
    finish = max(1, n // 2)
    return max(1, n - finish), finish


class Lookahead:
    """Runs ``tracker`` one frame ahead: :meth:`push` a frame, get back the frames finished so far with their
    poses (the one pushed before, once this one is being prepared); :meth:`flush` finishes the last."""

    def __init__(self, tracker, ahead: bool | None = None):
        self.tracker = tracker
        self.ahead = enabled() if ahead is None else ahead
        self._pool: ThreadPoolExecutor | None = None
        self._pending: tuple[Any, Future | Any] | None = None  # (item, its preparation: a future or done)
        self._latest: float | None = None  # the latest stamp pushed

    def push(self, points, stamp: float, times=None, item: Any = None) -> list[tuple[Any, list]]:
        """Adds a frame (``item``: what to hand back with its poses); returns ``[(item, poses)]`` of the frames
        finished by this call, in order."""
        tr = self.tracker
        parallel = self.ahead and self._pending is not None and tr.can_prepare_ahead(stamp, times, self._latest)
        self._latest = stamp if self._latest is None else max(self._latest, float(stamp))
        out = []
        if parallel:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(1, thread_name_prefix="rptrack-prepare")
            # The two threads share the configured threads instead of each taking them all: the worker's
            # kernels (ground, the voxels where the background model matches them, the model) one half, the
            # caller's (region growing, the fits) the other. Each taking every core slowed both: on two cores
            # one thread each was faster (one robot 4.4 against 5.3 ms a frame, docs/speed.md; two robots 5.1
            # against 6.8 ms).
            prepare_threads, finish_threads = split_threads(_core.resolve_threads(tr.config.threads))
            nxt = self._pool.submit(tr.prepare, points, stamp, times, threads=prepare_threads)
            out.append(self._finish_pending(finish_threads))
            self._pending = (item, nxt)
        else:
            if self._pending is not None:
                out.append(self._finish_pending())
            self._pending = (item, tr.prepare(points, stamp, times))
        return out

    def flush(self) -> list[tuple[Any, list]]:
        """Finishes the last frame pushed."""
        return [self._finish_pending()] if self._pending is not None else []

    def _finish_pending(self, threads: int | None = None) -> tuple[Any, list]:
        """The pending frame finished, its kernels with ``threads`` (None: the configured ones)."""
        item, prepared = self._pending
        self._pending = None
        if isinstance(prepared, Future):
            prepared = prepared.result()  # its error, if any, is raised here, in frame order
        return item, self.tracker.finish(prepared, threads=threads)

    def close(self):
        """Waits for a frame still being prepared and stops the worker."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __enter__(self) -> Lookahead:
        return self

    def __exit__(self, *exc):
        self.close()


def tracked(tracker, frames, ahead: bool | None = None) -> Iterator[tuple[Any, list]]:
    """``(frame, poses)`` for every ``(points, stamp, times)`` frame of ``frames``, prepared one ahead."""
    with Lookahead(tracker, ahead) as la:
        for f in frames:
            yield from la.push(f[0], f[1], f[2] if len(f) > 2 else None, f)
        yield from la.flush()
