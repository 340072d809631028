"""The live loop: a reader thread (source, decoding, scan integration, sensor merging) feeding the tracker
through a short queue that drops its oldest frames when the tracker falls behind.

Latency is measured from the moment a frame's sensor stamp was due (for a replay: its stamp mapped onto
the wall clock; for a driver: its stamp on the driver's clock) to the moment the frame's poses went out.
The Rust kernels release the GIL, so the reader keeps decoding while the tracker computes.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from rptrack.pipeline.flying_pixels import RawFilter, sensor_kind
from rptrack.sensors.integration import Merged, ScanIntegrator
from rptrack.sensors.rig import SensorRig
from rptrack.tracker import Tracker

Sink = Callable[[float, Tracker, list], None]  # (stamp, tracker, poses of the frame)


LATENCY_WINDOW = 3000  # frames the latency percentiles are taken over (5 min at 10 Hz)


@dataclass
class LiveStats:
    """Counts of a live run and its latencies: the percentiles over the last ``LATENCY_WINDOW`` frames (a run
    of days must not grow a list per frame), the maximum over the whole run."""

    received: int = 0  # merged frames offered to the tracker
    processed: int = 0
    dropped: int = 0
    poses: int = 0
    latencies: deque = field(default_factory=lambda: deque(maxlen=LATENCY_WINDOW))  # seconds, newest last
    worst: float = float("nan")  # the largest latency of the whole run (s)
    started: float = field(default_factory=time.monotonic)

    def add_latency(self, seconds: float):
        self.latencies.append(seconds)
        if not seconds <= self.worst:  # also replaces the initial NaN
            self.worst = seconds

    def percentile(self, q: float) -> float:
        return float(np.percentile(self.latencies, q)) if self.latencies else float("nan")

    def line(self) -> str:
        elapsed = time.monotonic() - self.started
        fps = self.processed / elapsed if elapsed > 0 else 0.0
        worst = f"{1000 * self.worst:.1f}" if self.latencies else "nan"
        return (f"{self.processed} frames ({fps:.1f}/s), {self.poses} poses, {self.dropped} dropped; latency p50 "
                f"{1000 * self.percentile(50):.1f} ms, p99 {1000 * self.percentile(99):.1f} ms, max {worst} ms")


class LiveTracker:
    """Runs ``tracker`` on ``source``'s stream until the source ends or :meth:`stop` is called.

    ``poses``: topic -> 4x4 pose of its sensor in the common frame (identity for topics not listed);
    ``integrate``: scan-integration window (s) per topic, or None; ``max_pending``: merged frames allowed
    to wait for the tracker (the oldest go first when more arrive).
    """

    def __init__(self, tracker: Tracker, source, topics: Sequence[str], poses: dict | None = None,
                 integrate: float | None = None, sinks: Sequence[Sink] = (), max_pending: int = 2,
                 tolerance: float = 0.05, on_status: Callable[[LiveStats], None] | None = None,
                 status_every: float = 1.0):
        self.tracker = tracker
        self.source = source
        # Poses come refined (ReplaySource.open registers the sensors before the stream starts).
        self.rig = SensorRig(list(topics), dict(poses or {}), tolerance=tolerance, refine=False)
        self.integrators = {t: ScanIntegrator(integrate) for t in topics} if integrate else {}
        self.raw = RawFilter(tracker.config.input)  # per message, in its sensor's frame, as `rptrack track` does
        self.sinks = list(sinks)
        self.max_pending = max(1, int(max_pending))
        self.stats = LiveStats()
        self.on_status, self.status_every = on_status, status_every
        self._pending: deque = deque()
        self._cv = threading.Condition()
        self._stop = threading.Event()
        self._reader_done = threading.Event()
        self._reader_error: BaseException | None = None

    # -- reader side
    def _offer(self, merged, due: float):
        with self._cv:
            if len(self._pending) >= self.max_pending:
                self._pending.popleft()  # the oldest waiting frame is the least useful now
                self.stats.dropped += 1
            self._pending.append((merged, due))
            self.stats.received += 1
            self._cv.notify()

    def _read(self):
        due_of: dict[float, float] = {}
        try:
            for f in self.source.frames():
                if self._stop.is_set():
                    break
                if f.topic not in self.rig.topics:
                    continue
                pts, stamp, times = f.points, f.stamp, f.times
                refine = self.tracker.config.refine
                if refine.sensor == "auto" and f.topic == self.rig.main:  # the fit's noise model, as track does
                    refine.sensor = sensor_kind(pts, f.grid)
                if self.raw.active:
                    keep = self.raw.mask(pts, grid=f.grid, sensor=f.topic)
                    if not keep.all():
                        pts = np.ascontiguousarray(pts[keep])
                        times = None if times is None else times[keep]
                        if not len(pts):
                            continue
                if f.topic in self.integrators:
                    merged = self.integrators[f.topic].push(pts, stamp, times)
                    if merged is None:
                        continue  # held until the message period is known (sensors.integration)
                else:
                    merged = Merged.message(pts, stamp, times)  # one message (a sweep: its point times)
                pts, stamp, times = merged.points, merged.stamp, merged.times
                if f.topic == self.rig.main:
                    due_of[stamp] = f.received
                for merged in self.rig.push(f.topic, pts, stamp, times):
                    self._offer(merged, due_of.pop(merged.stamp, time.monotonic()))
            for topic, integrator in self.integrators.items():
                held = integrator.flush()
                if held is not None:
                    for merged in self.rig.push(topic, held.points, held.stamp, held.times):
                        self._offer(merged, due_of.pop(merged.stamp, time.monotonic()))
            for merged in self.rig.flush():
                self._offer(merged, due_of.pop(merged.stamp, time.monotonic()))
        except BaseException as e:  # reported by run() in the main thread
            self._reader_error = e
        finally:
            self._reader_done.set()
            with self._cv:
                self._cv.notify()

    # -- tracker side
    def run(self) -> LiveStats:
        """Tracks until the stream ends (or stop()); returns the statistics. Ctrl-C stops it cleanly: the
        sinks are closed (TUM files complete) and the exception is re-raised."""
        reader = threading.Thread(target=self._read, name="rptrack-reader", daemon=True)
        self.stats.started = time.monotonic()
        reader.start()
        last_status = time.monotonic()
        try:
            while True:
                with self._cv:
                    while not self._pending and not self._reader_done.is_set() and not self._stop.is_set():
                        self._cv.wait(0.1)
                    if self._stop.is_set() or (not self._pending and self._reader_done.is_set()):
                        break
                    merged, due = self._pending.popleft()
                (cloud, stamp), times = merged, merged.times
                poses = self.tracker.process(cloud, stamp, times)
                for sink in self.sinks:
                    sink(stamp, self.tracker, poses)
                self.stats.processed += 1
                self.stats.poses += len(poses)
                self.stats.add_latency(time.monotonic() - due)
                if self.on_status is not None and time.monotonic() - last_status >= self.status_every:
                    last_status = time.monotonic()
                    self.on_status(self.stats)
        finally:
            self.stop()
            reader.join(timeout=5.0)
            for sink in self.sinks:
                close = getattr(sink, "close", None)
                if close is not None:
                    close()
        if self._reader_error is not None:
            raise self._reader_error
        return self.stats

    def stop(self):
        self._stop.set()
        self.source.stop()
        with self._cv:
            self._cv.notify_all()
