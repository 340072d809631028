"""Scan integration for partial-scan LiDARs (a Livox rosette covers its field of view only over time).

Each incoming message is merged with the messages of the last ``window`` seconds, so a merged cloud is
emitted for every message (the overlapping windows of the reference's consecutive merge). The merged
cloud is stamped at the mean measurement time of its points when the cloud carries per-point times, and
otherwise at the middle of the span its messages cover (a sweep's header stamp is usually its first
point, and a sweep lasts one message period), so a pose is stamped when its points were measured rather
than at the start of the window.

Without per-point times the stamp needs the message period. It is the median of the recent spacings of the
messages (one message that follows its predecessor closely — jitter, a split or re-sent packet — does not
move it, where a running mean did and made the merged stamps go back), or the ``period`` given. Until a
period is known (the first message, with no ``period`` given) the message is held back and merged into the
next one's cloud; :meth:`ScanIntegrator.flush` returns a held message at the end of a stream. Merged stamps
never decrease: a message stamped a little earlier than its predecessor (less than ``restart_after``) is
merged as if simultaneous; a larger jump back is a new recording or a loop and starts the integration anew.

Each merged cloud also says when its points were measured (:class:`Merged` ``.times``, relative to its
stamp): the cloud's own per-point times where it has them, else the middle of its message's sweep. The
tracker moves the points on a moving robot's path by these times (motion compensation: the robot is
smeared over the window otherwise, see :mod:`rptrack.tracking.deskew`).
"""

from __future__ import annotations

from collections import deque

import numpy as np

_SPACINGS = 15  # message spacings the period is the median of


class Merged(tuple):
    """A merged cloud: unpacks as ``(points, stamp)``, and ``times`` says when each point was measured.

    ``times`` is an (N,) float32 array of each point's measurement time minus ``stamp`` (s), or None where
    that is not known. A 2-tuple with an attribute (as ``os.stat_result``), so that code that only wants
    the cloud and its stamp unpacks it as before.
    """

    def __new__(cls, points: np.ndarray, stamp: float, times: np.ndarray | None = None):
        obj = super().__new__(cls, (points, stamp))
        obj.times = times
        return obj

    @classmethod
    def message(cls, points: np.ndarray, stamp: float, times: np.ndarray | None = None) -> Merged:
        """One message as it is (not integrated), ``times`` its points' absolute measurement times or None."""
        return cls(points, stamp, None if times is None else (np.asarray(times) - stamp).astype(np.float32))

    @property
    def points(self) -> np.ndarray:
        return self[0]

    @property
    def stamp(self) -> float:
        return self[1]


class ScanIntegrator:
    """Merges each message with those of the last ``window`` seconds; see the module docstring.

    ``period``: the messages' nominal spacing (s), used until it has been measured; ``restart_after``: a
    message this many seconds earlier than the newest starts the integration anew.
    """

    def __init__(self, window: float, period: float | None = None, restart_after: float = 1.0):
        window = float(window)
        if not (np.isfinite(window) and window > 0):
            raise ValueError(f"integration window must be a positive number of seconds, got {window}")
        if period is not None and not (np.isfinite(period) and period > 0):
            raise ValueError(f"message period must be a positive number of seconds, got {period}")
        if not restart_after > 0:
            raise ValueError(f"restart_after must be a positive number of seconds, got {restart_after}")
        self.window = window
        self.period_hint = None if period is None else float(period)
        self.restart_after = float(restart_after)
        self._buf: deque = deque()  # (stamp, points, times or None)
        self._spacings: deque = deque(maxlen=_SPACINGS)
        self._last_when: float | None = None
        self._held = False  # the buffer holds a message whose cloud was not emitted yet (period unknown)

    @property
    def period(self) -> float | None:
        """The message period in use: the median recent spacing, else the hint, else None."""
        if self._spacings:
            return float(np.median(self._spacings))
        return self.period_hint

    def _restart(self):
        self._buf.clear()
        self._spacings.clear()
        self._last_when = None
        self._held = False

    def push(self, points: np.ndarray, stamp: float, times: np.ndarray | None = None) -> Merged | None:
        """Adds one message (``times``: its points' absolute measurement times, s, or None); returns the
        merged cloud (:class:`Merged`: ``(points, stamp)`` and ``times``), or None while the first message
        is held back (no per-point times and no period known yet)."""
        stamp = float(stamp)
        if self._buf:
            newest = self._buf[-1][0]
            if stamp < newest - self.restart_after:
                self._restart()  # stamps jumped back: a new recording or a loop
            elif stamp > newest:
                self._spacings.append(stamp - newest)
            else:
                stamp = newest  # a small step back (or a repeat): simultaneous with the newest
        self._buf.append((stamp, points, times))
        # The newest message always stays, however short the window.
        while len(self._buf) > 1 and self._buf[0][0] <= stamp - self.window + 1e-9:
            self._buf.popleft()
        with_times = all(b[2] is not None for b in self._buf)
        if not with_times and self.period is None:
            self._held = True
            return None
        self._held = False
        return self._merged(with_times)

    def flush(self):
        """The held-back message's cloud at the end of a stream (stamped at its header stamp, as no period
        was ever seen), or None when nothing is held."""
        if not self._held:
            return None
        self._held = False
        return self._merged(all(b[2] is not None for b in self._buf))

    def _merged(self, with_times: bool) -> Merged:
        pts = [b[1] for b in self._buf]
        merged = pts[0] if len(pts) == 1 else np.concatenate(pts)
        stamp = self._buf[-1][0]
        # Each point's measurement time: its own, or the middle of its message's sweep.
        half = 0.5 * (self.period or 0.0)
        t = np.concatenate([np.asarray(b[2], np.float64) if b[2] is not None
                            else np.full(len(b[1]), b[0] + half) for b in self._buf])
        if with_times:
            when = float(np.mean(t)) if len(t) else stamp
        else:
            when = 0.5 * (self._buf[0][0] + stamp + (self.period or 0.0))
        if self._last_when is not None:
            when = max(when, self._last_when)
        self._last_when = when
        return Merged(merged, when, (t - when).astype(np.float32))
