"""The Kalman filter under :mod:`rptrack.tracking.motion`: constant velocity in ``dim`` dimensions, exact
discretisation, a chi-square gate, segments and a batched RTS smoother.

:mod:`~rptrack.tracking.motion` explains the model and wraps these in its public filters (positions, yaw);
this module holds the arithmetic: the transition ``(F, Q)`` over an interval (:func:`cv_transition`, per axis
white-noise acceleration), the forward step with its gate and restarts (:class:`CVFilter`), the wrapped
innovation of an angle (:class:`AngleCVFilter`) and the chi-square quantile of the 3-dof gate.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["AngleCVFilter", "CVFilter", "axis_predict", "axis_update", "chi2_3dof_quantile", "cv_transition",
           "wrap_angle"]


def chi2_3dof_quantile(p: float) -> float:
    """The ``p`` quantile of the chi-square distribution with 3 degrees of freedom (the position gate).

    Its CDF has the closed form ``erf(sqrt(x/2)) - sqrt(2x/pi) exp(-x/2)`` (for p above 1/2 compared through
    its complement, ``erfc(sqrt(x/2)) + sqrt(2x/pi) exp(-x/2)``, so the far tail keeps its digits), which is
    increasing, so bisection finds the quantile to double precision; ``scipy.stats`` would cost a quarter of
    a second and 20 MiB at start-up for this one number.
    """
    if not 0 < p < 1:
        raise ValueError(f"a probability in (0, 1) is needed, got {p!r}")

    def below(x: float) -> bool:  # CDF(x) < p, on the side of the distribution that keeps its digits
        tail = math.sqrt(2 * x / math.pi) * math.exp(-x / 2)
        if p <= 0.5:
            return math.erf(math.sqrt(x / 2)) - tail < p
        return math.erfc(math.sqrt(x / 2)) + tail > 1.0 - p

    lo, hi = 0.0, 1.0
    while below(hi):
        hi *= 2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if below(mid) else (lo, mid)
    return 0.5 * (lo + hi)


def wrap_angle(angle):
    """Angle(s) wrapped to (-pi, pi]."""
    if isinstance(angle, float):  # one angle: Python's float % is NumPy's mod (the same bits), without an array
        return float(math.pi - (math.pi - angle) % (2 * math.pi))
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2 * np.pi)
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def cv_transition(dt: float, accel_var, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation ``(F, Q)`` of the constant-velocity model over ``dt`` for state ``[p (dim), v (dim)]``.

    ``accel_var`` is the spectral density ``q`` of the white acceleration (``accel_std**2``): one value for
    every axis, or one per axis (``dim`` values: a drone accelerates up and down harder than sideways). The matrices
    are read-only and shared: a sensor's frames come at a few fixed intervals, and every filter of every
    track predicted with freshly built ones (a tenth of a millisecond each, several per robot and frame).
    """
    return _cv_transition(float(dt), _per_axis(accel_var, dim), int(dim))


def _per_axis(accel_var, dim: int) -> tuple[float, ...]:
    """``accel_var`` (one value, or one per axis) as one float per axis: the transitions' cache key."""
    return tuple(float(v) for v in np.broadcast_to(np.asarray(accel_var, dtype=float), (int(dim),)))


@functools.lru_cache(maxsize=256)
def _cv_transition(dt: float, accel_var: tuple[float, ...], dim: int) -> tuple[np.ndarray, np.ndarray]:
    block_f = np.array([[1.0, dt], [0.0, 1.0]])
    block_q = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    f, q = np.kron(block_f, np.eye(dim)), np.kron(block_q, np.diag(accel_var))
    f.setflags(write=False)
    q.setflags(write=False)
    return f, q


def axis_predict(p: float, v: float, pp: float, pv: float, vv: float, dt: float, q00: float, q01: float,
                 q11: float) -> tuple[float, float, float, float, float]:
    """One axis of the constant-velocity model predicted over ``dt`` in plain floats: (position, rate) and their
    covariance (pp, pv, vv) under F = [[1, dt], [0, 1]] plus the process noise (q00, q01, q11)."""
    return p + dt * v, v, pp + dt * (2.0 * pv + dt * vv) + q00, pv + dt * vv + q01, vv + q11


def axis_update(p: float, v: float, pp: float, pv: float, vv: float, r: float,
                y: float) -> tuple[float, float, float, float, float]:
    """One axis's Kalman update in plain floats with the innovation ``y`` of a position measured with variance
    ``r``: the new (position, rate, pp, pv, vv), the covariance in Joseph form as :meth:`CVFilter._update`."""
    s = pp + r
    k0, k1 = pp / s, pv / s
    b, c = 1.0 - k0, -k1  # I - K H = [[b, 0], [c, 1]]; (I - KH) P (I - KH)^T + K R K^T
    return (p + k0 * y, v + k1 * y, b * b * pp + r * k0 * k0, b * (c * pp + pv) + r * k0 * k1,
            c * (c * pp + pv) + c * pv + vv + r * k1 * k1)


class CVFilter:
    """Constant-velocity Kalman filter in ``dim`` dimensions with gating, segments and an RTS smoother.

    The public filters wrap it: they choose the dimension, the noise, the gate and the innovation (wrapped
    for angles), and turn the internal ``(x, P)`` records into their step objects.
    """

    def __init__(self, dim: int, accel_var, init_rate_var: float, gate: float, max_gap: float, max_rejects: int,
                 keep_history: bool):
        self._dim = dim
        self._accel_var = accel_var  # one value, or one per axis (cv_transition)
        self._init_rate_var = init_rate_var
        self._gate = gate
        self._max_gap = max_gap
        self._max_rejects = max_rejects
        self._keep = keep_history
        self.reset()

    @property
    def _accel_var(self):
        return self._accel

    @_accel_var.setter
    def _accel_var(self, value) -> None:
        # The transitions' cache key, made once here rather than at every prediction (cv_transition's own
        # normalisation of the same value: a few microseconds, several times per robot and frame).
        self._accel = value
        self._q = _per_axis(value, self._dim)

    def reset(self) -> None:
        """Forget the state and the history; the next measurement starts segment 0."""
        self._x: np.ndarray | None = None
        self._P: np.ndarray | None = None
        self._stamp = -math.inf  # stamp of the last step (any kind)
        self._measured = -math.inf  # stamp of the last accepted measurement
        self._segment = -1
        self._rejects = 0
        # Per step, for the smoother: filtered (x, P), predicted (x, P) and the F that predicted it.
        self._rec_x: list[np.ndarray] = []
        self._rec_P: list[np.ndarray] = []
        self._rec_xp: list[np.ndarray] = []
        self._rec_Pp: list[np.ndarray] = []
        self._rec_F: list[np.ndarray] = []
        self._rec_seg: list[int] = []
        # ... and what made them, for a smoother that filters again with other process noise (refiltered):
        # the Q of the prediction, the measurement and its noise (None on a predict-only step), the update's
        # innovation and its covariance (None where there was none) and whether the step restarted its segment.
        self._rec_Q: list[np.ndarray] = []
        self._rec_z: list[np.ndarray | None] = []
        self._rec_R: list[np.ndarray | None] = []
        self._rec_y: list[np.ndarray | None] = []
        self._rec_S: list[np.ndarray | None] = []
        self._rec_start: list[bool] = []

    @property
    def initialized(self) -> bool:
        """Whether the filter has a state (it got at least one measurement since construction or reset)."""
        return self._x is not None

    # --- forward filter ---------------------------------------------------------------------------------

    def _innovation(self, residual: np.ndarray) -> np.ndarray:
        return residual

    def _check_stamp(self, stamp) -> float:
        stamp = float(stamp)
        if not math.isfinite(stamp):
            raise ValueError(f"stamp must be finite, got {stamp}")
        if stamp < self._stamp:
            raise ValueError(f"stamps must be non-decreasing: {stamp} after {self._stamp}")
        return stamp

    def _predicted(self, stamp: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dt = stamp - self._stamp
        F, Q = _cv_transition(float(dt), self._q, self._dim)  # = cv_transition(dt, self._accel_var, self._dim)
        self._last_Q = Q
        if dt == 0:
            return self._x.copy(), self._P.copy(), F
        P = F @ self._P @ F.T + Q
        return F @ self._x, 0.5 * (P + P.T), F

    def _predict_only(self, stamp) -> tuple[np.ndarray, np.ndarray]:
        if self._x is None:
            raise RuntimeError("the filter has no state yet: it needs a measurement first")
        x, P, _ = self._predicted(self._check_stamp(stamp))
        return x, P

    def _record(self, stamp, x, P, xp, Pp, F, Q, z=None, R=None, y=None, S=None, start=False) -> None:
        self._x, self._P, self._stamp = x, P, stamp
        if self._keep:
            self._rec_x.append(x)
            self._rec_P.append(P)
            self._rec_xp.append(xp)
            self._rec_Pp.append(Pp)
            self._rec_F.append(F)
            self._rec_seg.append(self._segment)
            self._rec_Q.append(Q)
            self._rec_z.append(z)
            self._rec_R.append(R)
            self._rec_y.append(y)
            self._rec_S.append(S)
            self._rec_start.append(start)

    def _restart(self, stamp: float, z: np.ndarray, R: np.ndarray) -> None:
        d = self._dim
        x = np.concatenate([z, np.zeros(d)])
        P = np.zeros((2 * d, 2 * d))
        P[:d, :d] = R
        P[d:, d:] = self._init_rate_var * np.eye(d)
        self._segment += 1
        self._rejects = 0
        self._measured = stamp
        # A segment's first step has no predecessor: its "prediction" is itself (never used by the smoother).
        self._record(stamp, x, P, x.copy(), P.copy(), np.eye(2 * d), np.zeros((2 * d, 2 * d)), start=True)

    def _noise(self, std, covariance) -> np.ndarray:
        """The measurement's covariance: ``diag(std^2)`` (``std`` one value for every axis or one per axis)
        plus ``covariance`` ((d, d), symmetric positive semi-definite) where given."""
        d = self._dim
        if isinstance(std, (float, int, np.floating, np.integer)):  # one value for every axis: no array to check
            v = float(std)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"std must be finite and > 0 (one value or {d}), got {std}")
            R = np.diag(np.full(d, v * v))
        else:
            std = np.broadcast_to(np.asarray(std, dtype=float), (d,)) if np.ndim(std) <= 1 else np.asarray(std)
            if std.shape != (d,) or not (np.all(np.isfinite(std)) and np.all(std > 0)):
                raise ValueError(f"std must be finite and > 0 (one value or {d}), got {std}")
            R = np.diag(std * std)
        if covariance is not None:
            c = np.asarray(covariance, dtype=float)
            if c.shape != (d, d) or not np.all(np.isfinite(c)):
                raise ValueError(f"covariance must be a finite ({d}, {d}) matrix, got shape {c.shape}")
            R = R + 0.5 * (c + c.T)
        return R

    def _update(self, stamp, z: np.ndarray, std, covariance=None) -> tuple[bool, bool, float]:
        """Predict to ``stamp``, gate, update. Returns ``(accepted, restarted, distance2)``."""
        stamp = self._check_stamp(stamp)
        R = self._noise(std, covariance)
        if not np.all(np.isfinite(z)):
            raise ValueError(f"measurement must be finite, got {z}")
        if self._x is None or stamp - self._measured > self._max_gap:
            self._restart(stamp, z, R)
            return True, True, math.nan
        d = self._dim
        xp, Pp, F = self._predicted(stamp)
        y = self._innovation(z - xp[:d])
        S = Pp[:d, :d] + R
        distance2 = float(y @ np.linalg.solve(S, y))
        if distance2 > self._gate:
            if self._rejects >= self._max_rejects:
                self._restart(stamp, z, R)
                return True, True, distance2
            self._rejects += 1
            self._record(stamp, xp, Pp, xp, Pp, F, self._last_Q)
            return False, False, distance2
        x, P = _updated(xp, Pp, y, R, S)
        self._rejects = 0
        self._measured = stamp
        self._record(stamp, x, P, xp, Pp, F, self._last_Q, z, R, y, S)
        return True, False, distance2

    def _skip(self, stamp) -> None:
        if self._x is None:
            raise RuntimeError("the filter has no state yet: it needs a measurement first")
        stamp = self._check_stamp(stamp)
        xp, Pp, F = self._predicted(stamp)
        self._record(stamp, xp, Pp, xp, Pp, F, self._last_Q)

    # --- smoother ---------------------------------------------------------------------------------------

    def _innovations(self, axes) -> tuple[np.ndarray, np.ndarray]:
        """Per recorded step: the squared normalised innovation of its update on ``axes`` only (nan on
        restarts, gated-out and predict-only steps; one batched solve) and its segment index; what a
        manoeuvre detector reads (tracking.maneuver)."""
        n = len(self._rec_x)
        d2 = np.full(n, np.nan)
        at = [k for k, y in enumerate(self._rec_y) if y is not None]
        if at:
            ax = np.asarray(axes)
            y = np.array([self._rec_y[k] for k in at])[:, ax]
            S = np.array([self._rec_S[k] for k in at])[:, ax[:, None], ax[None, :]]
            d2[at] = np.einsum("ni,ni->n", y, np.linalg.solve(S, y[..., None])[..., 0])
        return d2, np.array(self._rec_seg, dtype=int)

    def _measurements(self) -> np.ndarray:
        """Per recorded step the measurement it was updated with, (N, d); nan rows where there was none."""
        z = np.full((len(self._rec_x), self._dim), np.nan)
        for k, y in enumerate(self._rec_y):
            if y is not None:
                z[k] = self._rec_z[k]
        return z

    def _smoothed(self, q_scale=None) -> tuple[np.ndarray, np.ndarray]:
        """RTS over each segment separately: smoothed ``(x (N, 2d), P (N, 2d, 2d))`` for every recorded step.

        ``q_scale`` (N,) or (N, d) (per axis), where given, multiplies the process noise (the acceleration's
        spectral density, per axis) of the prediction into each step: the
        recorded measurements are filtered again with it (same gate decisions and restarts as the forward
        filter made) and that filter is smoothed. A manoeuvre detector raises it around an abrupt stop, so
        that the smoother follows the stop instead of rounding it off; the live filter is not changed.
        """
        n = len(self._rec_x)
        if n == 0:
            return np.zeros((0, 2 * self._dim)), np.zeros((0, 2 * self._dim, 2 * self._dim))
        if q_scale is None:
            xf, Pf = np.array(self._rec_x), np.array(self._rec_P)
            xp, Pp = np.array(self._rec_xp), np.array(self._rec_Pp)
        else:
            xf, Pf, xp, Pp = self._refiltered(np.asarray(q_scale, dtype=float))
        return _rts(xf, Pf, xp, Pp, np.array(self._rec_F), np.array(self._rec_seg))

    def _refiltered(self, q_scale: np.ndarray) -> tuple[np.ndarray, ...]:
        """The forward pass again over the recorded measurements, with ``q_scale[k] * Q_k`` into step k."""
        n, s, d = len(self._rec_x), 2 * self._dim, self._dim
        if q_scale.shape == (n,):
            q_scale = np.repeat(q_scale[:, None], d, axis=1)
        if q_scale.shape != (n, d) or not np.all(np.isfinite(q_scale) & (q_scale > 0)):
            raise ValueError(f"q_scale must be ({n},) or ({n}, {d}) finite values > 0, got shape {q_scale.shape}")
        # Q = kron(block, diag(q)): axis i's density times s_i is Q times sqrt(s_i s_j) on its rows and columns.
        root = np.sqrt(np.tile(q_scale, 2))
        factor = root[:, :, None] * root[:, None, :]
        xf, Pf = np.empty((n, s)), np.empty((n, s, s))
        xp, Pp = np.empty((n, s)), np.empty((n, s, s))
        x = P = None
        for k in range(n):
            if self._rec_start[k]:
                x, P = self._rec_x[k], self._rec_P[k]
                xp[k], Pp[k] = x, P
            else:
                F = self._rec_F[k]
                x = F @ x
                P = F @ P @ F.T + factor[k] * self._rec_Q[k]
                P = 0.5 * (P + P.T)
                xp[k], Pp[k] = x, P
                z = self._rec_z[k]
                if z is not None:
                    R = self._rec_R[k]
                    x, P = _updated(x, P, self._innovation(z - x[:d]), R, P[:d, :d] + R)
            xf[k], Pf[k] = x, P
        return xf, Pf, xp, Pp


def _updated(xp: np.ndarray, Pp: np.ndarray, y: np.ndarray, R: np.ndarray,
             S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The predicted state ``(xp, Pp)`` updated by the innovation ``y`` of a position measured with covariance
    ``R`` (``S = Pp[:d, :d] + R``): the forward filter's step and the refiltering smoother's."""
    d = len(y)
    K = np.linalg.solve(S, Pp[:d]).T  # P H^T S^-1 with H = [I 0], S and P symmetric
    A = np.eye(len(xp))
    A[:, :d] -= K  # I - K H
    P = A @ Pp @ A.T + K @ R @ K.T  # Joseph form: stays symmetric PSD whatever the rounding
    return xp + K @ y, 0.5 * (P + P.T)


def _rts(xf, Pf, xp, Pp, F, seg) -> tuple[np.ndarray, np.ndarray]:
    """The RTS backward pass over filtered ``(xf, Pf)`` and predicted ``(xp, Pp)`` states, per segment."""
    n = len(xf)
    xs = xf.copy()
    Ps = Pf.copy()
    if n == 1:
        return xs, Ps
    # Gains C_k = Pf_k F_{k+1}^T Pp_{k+1}^-1 for all k at once (solve, never invert); they do not depend
    # on the smoothed values, only the backward recursion below does.
    C = np.swapaxes(np.linalg.solve(Pp[1:], F[1:] @ Pf[:-1]), -1, -2)
    for k in range(n - 2, -1, -1):
        if seg[k + 1] != seg[k]:
            continue  # last step of a segment: smoothed = filtered, nothing from the next segment
        xs[k] = xf[k] + C[k] @ (xs[k + 1] - xp[k + 1])
        P = Pf[k] + C[k] @ (Ps[k + 1] - Pp[k + 1]) @ C[k].T
        Ps[k] = 0.5 * (P + P.T)
    return xs, Ps


class AngleCVFilter(CVFilter):
    """The 1-D filter on an angle: the residual of two angles is only known modulo 2 pi, so it is wrapped.

    Its step with one noise value and no covariance (every yaw measurement) is worked out in plain floats: the
    same equations as :meth:`CVFilter._update` on (angle, rate), with the same records for the smoother, for a
    fifth of its cost (NumPy's 2x2 products and solves took 70-80 us a step, more than the position filter's;
    the results agree to rounding, a test compares them).
    """

    def _innovation(self, residual: np.ndarray) -> np.ndarray:
        return wrap_angle(residual)

    def _update(self, stamp, z: np.ndarray, std, covariance=None) -> tuple[bool, bool, float]:
        if covariance is not None or not isinstance(std, (float, int, np.floating, np.integer)) \
                or self._x is None or np.shape(z) != (1,):
            return super()._update(stamp, z, std, covariance)
        stamp = self._check_stamp(stamp)
        r = float(std)
        if not (math.isfinite(r) and r > 0):
            raise ValueError(f"std must be finite and > 0 (one value or 1), got {std}")
        r *= r
        zk = float(z[0])
        if not math.isfinite(zk):
            raise ValueError(f"measurement must be finite, got {z}")
        if stamp - self._measured > self._max_gap:
            self._restart(stamp, z, np.array([[r]]))
            return True, True, math.nan
        dt = stamp - self._stamp
        F, Q = _cv_transition(float(dt), self._q, 1)
        (a, w), P = self._x.tolist(), self._P
        pp, pv, vv = float(P[0, 0]), float(P[0, 1]), float(P[1, 1])
        if dt != 0:
            a, w, pp, pv, vv = axis_predict(a, w, pp, pv, vv, dt, float(Q[0, 0]), float(Q[0, 1]), float(Q[1, 1]))
        xp, Pp = np.array([a, w]), np.array([[pp, pv], [pv, vv]])
        y = wrap_angle(zk - a)
        s = pp + r
        distance2 = y * y / s
        if distance2 > self._gate:
            if self._rejects >= self._max_rejects:
                self._restart(stamp, z, np.array([[r]]))
                return True, True, distance2
            self._rejects += 1
            self._record(stamp, xp, Pp, xp, Pp, F, Q)
            return False, False, distance2
        a, w, p00, p01, p11 = axis_update(a, w, pp, pv, vv, r, y)
        self._rejects = 0
        self._measured = stamp
        self._record(stamp, np.array([a, w]), np.array([[p00, p01], [p01, p11]]), xp, Pp, F, Q, z, np.array([[r]]),
                     np.array([y]), np.array([[s]]))
        return True, False, distance2
