"""Scan integration for partial-scan LiDARs (a Livox rosette covers its field of view only over time).

Each incoming message is merged with the messages of the last ``window`` seconds, so a merged cloud is
emitted for every message (the overlapping windows of the reference's consecutive merge). The merged
cloud is stamped at the mean measurement time of its points when the cloud carries per-point times, and
otherwise at the middle of the span its messages cover (a sweep's header stamp is usually its first
point), so a pose is stamped when its points were measured rather than at the start of the window.
"""

from __future__ import annotations

from collections import deque

import numpy as np


class ScanIntegrator:
    def __init__(self, window: float):
        if not window > 0:
            raise ValueError(f"integration window must be positive seconds, got {window}")
        self.window = float(window)
        self._buf: deque = deque()  # (stamp, points, times or None)
        self._period: float | None = None

    def push(self, points: np.ndarray, stamp: float, times: np.ndarray | None = None):
        """Adds one message; returns (merged points, stamp)."""
        if self._buf and stamp < self._buf[-1][0]:
            self._buf.clear()  # stamps went back: a new recording or a loop
        if self._buf:
            dt = stamp - self._buf[-1][0]
            if dt > 0:
                self._period = dt if self._period is None else 0.9 * self._period + 0.1 * dt
        self._buf.append((stamp, points, times))
        while self._buf and self._buf[0][0] <= stamp - self.window + 1e-9:
            self._buf.popleft()
        pts = [b[1] for b in self._buf]
        merged = pts[0] if len(pts) == 1 else np.concatenate(pts)
        if all(b[2] is not None for b in self._buf):
            t = np.concatenate([b[2] for b in self._buf]) if len(self._buf) > 1 else self._buf[0][2]
            when = float(np.mean(t)) if len(t) else stamp
        else:
            period = self._period or 0.0
            when = 0.5 * (self._buf[0][0] + stamp + period)
        return merged, when
