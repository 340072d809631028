"""The constant-velocity filter of a fleet track's box centre (:class:`~rptrack.tracking.fleet.TrackMotion`), in
plain floats.

It is :class:`~rptrack.tracking.kalman.CVFilter` in three dimensions (the same exact discretisation, gate,
rejects, restarts and Joseph-form update) for the case the tracks need: the same white-noise acceleration and
the same measurement noise on every axis, and no cross-axis covariance. Then the six-state filter's axes never
couple (its transition, process noise, measurement noise and starting covariance are all per axis), so each
axis is a two-state (position, velocity) filter of its own, and the gate's squared Mahalanobis distance is the
sum of the axes' ones. A fleet updates one such filter for every track (every robot-sized thing in view) every
frame: NumPy's 6x6 products and solves took about 70 us an update, a third of what a second robot of a fleet
cost the tracker (issue 12); this takes a few.
"""

from __future__ import annotations

import math

import numpy as np

from rptrack.tracking.kalman import axis_predict, axis_update

__all__ = ["CentreFilter"]


class CentreFilter:
    """Per-axis constant-velocity Kalman filter of a 3-D point measured with isotropic noise ``std`` (m).

    ``accel_std`` (m/s^2) is the white acceleration's spectral density's root, ``init_velocity_std`` (m/s) a
    (re)started filter's velocity spread, ``gate`` the squared Mahalanobis distance above which a measurement is
    rejected, ``max_rejects`` the rejections in a row after which the filter restarts on the measurement, and
    ``max_gap`` (s) the time without an accepted measurement after which it restarts too.
    """

    def __init__(self, accel_std: float, std: float, gate: float, max_rejects: int, max_gap: float,
                 init_velocity_std: float):
        values = {"accel_std": accel_std, "std": std, "gate": gate, "max_gap": max_gap,
                  "init_velocity_std": init_velocity_std}
        for name, v in values.items():
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        if max_rejects < 0:
            raise ValueError(f"max_rejects must be >= 0, got {max_rejects!r}")
        self._q = float(accel_std) ** 2
        self._r = float(std) ** 2
        self._v0 = float(init_velocity_std) ** 2
        self._gate = float(gate)
        self._max_rejects = int(max_rejects)
        self._max_gap = float(max_gap)
        # Per axis: position, velocity and the covariance's (pp, pv, vv).
        self._x: list[tuple[float, float]] | None = None
        self._P: list[tuple[float, float, float]] = []
        self.stamp = -math.inf  # of the last step, accepted or not
        self._measured = -math.inf  # of the last accepted measurement
        self._rejects = 0

    @property
    def initialized(self) -> bool:
        """Whether the filter has a state (a measurement came)."""
        return self._x is not None

    def _restart(self, stamp: float, z) -> None:
        self._x = [(float(v), 0.0) for v in z]
        self._P = [(self._r, 0.0, self._v0)] * 3
        self.stamp = self._measured = stamp
        self._rejects = 0

    def _predicted(self, stamp: float) -> tuple[list[tuple[float, float]], list[tuple[float, float, float]]]:
        dt = stamp - self.stamp
        if dt == 0:
            return self._x, self._P
        q = self._q
        q00, q01, q11 = q * (dt**3 / 3), q * (dt**2 / 2), q * dt
        steps = [axis_predict(p, v, pp, pv, vv, dt, q00, q01, q11)
                 for (p, v), (pp, pv, vv) in zip(self._x, self._P, strict=True)]
        return [s[:2] for s in steps], [s[2:] for s in steps]

    def update(self, stamp: float, z) -> bool:
        """Predict to ``stamp`` (not before the last step's), gate the measured point ``z`` (3,), update; whether
        it was accepted (a restart accepts it)."""
        stamp = float(stamp)
        if not math.isfinite(stamp) or stamp < self.stamp:
            raise ValueError(f"stamps must be finite and non-decreasing: {stamp} after {self.stamp}")
        z = [float(v) for v in z]
        if len(z) != 3 or not all(math.isfinite(v) for v in z):
            raise ValueError(f"measurement must be three finite numbers, got {z}")
        if self._x is None or stamp - self._measured > self._max_gap:
            self._restart(stamp, z)
            return True
        xp, Pp = self._predicted(stamp)
        r = self._r
        d2 = sum((zk - xk[0]) ** 2 / (pk[0] + r) for zk, xk, pk in zip(z, xp, Pp, strict=True))
        if d2 > self._gate:
            if self._rejects >= self._max_rejects:
                self._restart(stamp, z)
                return True
            self._rejects += 1
            self._x, self._P, self.stamp = xp, Pp, stamp
            return False
        steps = [axis_update(p, v, pp, pv, vv, r, zk - p) for zk, (p, v), (pp, pv, vv) in zip(z, xp, Pp, strict=True)]
        x, P = [s[:2] for s in steps], [s[2:] for s in steps]
        self._x, self._P, self.stamp, self._measured, self._rejects = x, P, stamp, stamp, 0
        return True

    def predict(self, stamp: float) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), its covariance (3, 3)) at ``stamp`` (not before the last step's); nothing changes."""
        if self._x is None:
            raise RuntimeError("the filter has no state yet: it needs a measurement first")
        if stamp < self.stamp:
            raise ValueError(f"stamps must be non-decreasing: {stamp} after {self.stamp}")
        x, P = self._predicted(float(stamp))
        return np.array([p for p, _ in x]), np.diag([pp for pp, _, _ in P])
