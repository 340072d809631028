"""Motion model of a tracked robot: a constant-velocity Kalman filter with gating, and an RTS smoother.

This is the tool's motion model for ground-truth trajectories. The tracker hands over, per robot and frame,
the measured position of the robot's box (m, z-up world frame), its stamp (s) and how much to trust it. Live
use reads the forward filter (:meth:`MotionFilter.update`, :meth:`MotionFilter.predict`): it only knows the
past. Recordings read the Rauch-Tung-Striebel smoother (:meth:`MotionFilter.smooth`), which uses the whole
recording and is the exact Gaussian posterior of every state given all measurements of its segment, so it
is the better ground truth wherever the future is available.

Model. The state is ``[position (3), velocity (3)]`` with white-noise acceleration of spectral density
``accel_std**2`` per axis (the continuous Wiener-velocity model), discretised exactly for each interval
``dt``: ``F = [[I, dt I], [0, I]]`` and ``Q = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]``. The exact
discretisation matters because stamps are irregular (5-20 Hz, with gaps): predicting over ``dt1`` then
``dt2`` gives the same state as predicting over ``dt1 + dt2`` at once, so a gated-out measurement leaves the
estimate exactly where it would have been without that frame.

Measurement noise (:func:`measurement_std`). A box centre from ``n`` points averages ``n`` noisy surface
points, hence the ``point_std / sqrt(n)`` term; a box that does not match the robot's datasheet dimensions
(partial view, merged with a person or a wall) has its centre displaced by roughly its size error, hence the
term proportional to the fit error; ``base_std`` is a floor for what neither term sees (calibration, the
sensor's systematic error) and keeps a 1000-point perfect fit from being believed to the micrometre.

Gating. A measurement whose innovation has a squared Mahalanobis distance above ``chi2.ppf(gate_probability,
3)`` is not used (the step is recorded with ``accepted=False`` and the prediction as its state): one wrong
cluster (a person next to the robot, a reflection) must not bend a ground-truth trajectory. If the target
really jumped (a re-find picked the robot up elsewhere, or the track was swapped), the measurements keep
failing the gate: after ``max_rejects`` consecutive gated-out measurements, the next one that fails the gate
restarts the filter on itself. ``max_rejects=0`` thus never rejects: every gate failure restarts.

Segments. The filter restarts (``restarted=True``, new ``segment`` index) on the first measurement, after a
jump (above) and on a measurement more than ``max_gap`` seconds after the last *accepted* one: over such a
gap the constant-velocity prediction says little and the robot may have been carried, turned or swapped, so
the smoother treats each segment on its own and never mixes data across a boundary. Gated-out steps count as
no measurement for the gap.

Heading (:class:`YawFilter`). The same constant-rate model in one dimension (yaw, yaw rate), with
``yaw_accel_std``. The state holds the *unwrapped* yaw so that the smoother works on a continuous angle;
innovations are wrapped to (-pi, pi] and every output yaw is wrapped to (-pi, pi]. There is no gate for the
yaw: heading measurements come from box fits whose errors are not Gaussian outliers but 90/180 degree
ambiguities, which the heading logic upstream resolves (``pipeline.model_fit``) and a chi-square gate could
only turn into a lag; the caller expresses its trust through ``std``. :meth:`YawFilter.skip` records a
predict-only step at a stamp that needs a heading but has no measurement; the smoother then interpolates it
from the measurements on both sides.

All matrices are small (6x6, 2x2); the forward filter is plain numpy per step and the smoother's gains are
computed for a whole history in one batched solve.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "FilterStep",
    "MotionConfig",
    "MotionFilter",
    "YawFilter",
    "YawStep",
    "cv_transition",
    "measurement_std",
    "wrap_angle",
]


@dataclass
class MotionConfig:
    """Tunables of the motion model (module docstring); plain dataclass, the pipeline wraps it in pydantic."""

    accel_std: float = 1.0  # m/s^2, white-noise acceleration of the CV model (per axis)
    base_std: float = 0.01  # m, measurement noise floor
    point_std: float = 0.1  # m, noise ~ point_std / sqrt(n_points)
    fit_std: float = 0.1  # m per unit fit error (partial views, merges)
    gate_probability: float = 0.999  # chi-square gate (3 dof) on the innovation
    max_rejects: int = 5  # consecutive gated measurements after which the filter restarts on the measurement
    max_gap: float = 1.0  # s without a measurement after which a new segment starts (no smoothing across)
    init_velocity_std: float = 1.0  # m/s
    yaw_accel_std: float = 1.0  # rad/s^2, white-noise angular acceleration of the yaw filter
    init_yaw_rate_std: float = 1.0  # rad/s, yaw-rate std of a (re)started yaw filter

    def __post_init__(self) -> None:
        for name in ("accel_std", "base_std", "point_std", "fit_std", "yaw_accel_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        for name in ("max_gap", "init_velocity_std", "init_yaw_rate_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not 0 < self.gate_probability < 1:
            raise ValueError(f"gate_probability must be in (0, 1), got {self.gate_probability}")
        if self.max_rejects < 0:
            raise ValueError(f"max_rejects must be >= 0, got {self.max_rejects}")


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


def measurement_std(n_points, fit_error, config: MotionConfig | None = None, fit_var: float | None = None):
    """Position noise (m) of a box centre: ``sqrt(base^2 + point^2 / n + (fit * err)^2)``.

    Why each term: module docstring. ``n_points`` (>= 1) and ``fit_error`` (>= 0) may be arrays (broadcast);
    scalars give a float. ``fit_var`` (m^2), the variance of a model fit's position (pipeline.shape_fit),
    replaces the ``point^2 / n`` rule of thumb where a fit measured the position.
    """
    config = config or MotionConfig()
    n = np.asarray(n_points, dtype=float)
    err = np.asarray(fit_error, dtype=float)
    if np.any(~(n >= 1)):
        raise ValueError(f"n_points must be >= 1, got {n_points}")
    if np.any(~(err >= 0)) or not np.all(np.isfinite(err)):
        raise ValueError(f"fit_error must be finite and >= 0, got {fit_error}")
    spread = config.point_std**2 / n if fit_var is None else max(float(fit_var), 0.0)
    std = np.sqrt(config.base_std**2 + spread + (config.fit_std * err) ** 2)
    return float(std) if std.ndim == 0 else std


def wrap_angle(angle):
    """Angle(s) wrapped to (-pi, pi]."""
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2 * np.pi)
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def cv_transition(dt: float, accel_var: float, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation ``(F, Q)`` of the constant-velocity model over ``dt`` for state ``[p (dim), v (dim)]``.

    ``accel_var`` is the spectral density ``q`` of the white acceleration (``accel_std**2``). The matrices
    are read-only and shared: a sensor's frames come at a few fixed intervals, and every filter of every
    track predicted with freshly built ones (a tenth of a millisecond each, several per robot and frame).
    """
    return _cv_transition(float(dt), float(accel_var), int(dim))


@functools.lru_cache(maxsize=256)
def _cv_transition(dt: float, accel_var: float, dim: int) -> tuple[np.ndarray, np.ndarray]:
    block_f = np.array([[1.0, dt], [0.0, 1.0]])
    block_q = accel_var * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    eye = np.eye(dim)
    f, q = np.kron(block_f, eye), np.kron(block_q, eye)
    f.setflags(write=False)
    q.setflags(write=False)
    return f, q


@dataclass
class FilterStep:
    """One step of a :class:`MotionFilter`: what :meth:`~MotionFilter.update` returns.

    ``position``/``velocity``/``covariance`` are the filtered state (or, from :meth:`~MotionFilter.smooth`, the
    smoothed one); the covariance is over ``[position, velocity]``. ``accepted`` is False when the measurement
    was gated out (the state is then the prediction). ``restarted``: the filter (re)started on this
    measurement (first one, after a gap, or after ``max_rejects``). ``segment``: index of the continuous
    segment. ``distance2``: squared Mahalanobis distance of the innovation, the value the gate compared (nan on
    a first start or a restart after a gap; a restart after ``max_rejects`` keeps the distance that failed).
    """

    stamp: float
    position: np.ndarray
    velocity: np.ndarray
    covariance: np.ndarray
    accepted: bool
    restarted: bool
    segment: int
    distance2: float = math.nan


@dataclass
class YawStep:
    """One step of a :class:`YawFilter`.

    ``yaw`` (rad, wrapped to (-pi, pi]) and ``yaw_rate`` (rad/s) are the filtered or smoothed state;
    ``covariance`` is over ``[yaw, yaw_rate]``. ``measured`` is False for a :meth:`~YawFilter.skip` step
    (predict only). ``restarted`` and ``segment`` as for :class:`FilterStep`.
    """

    stamp: float
    yaw: float
    yaw_rate: float
    covariance: np.ndarray
    measured: bool
    restarted: bool
    segment: int


class _CVFilter:
    """Constant-velocity Kalman filter in ``dim`` dimensions with gating, segments and an RTS smoother.

    The public filters wrap it: they choose the dimension, the noise, the gate and the innovation (wrapped
    for angles), and turn the internal ``(x, P)`` records into their step objects.
    """

    def __init__(self, dim: int, accel_var: float, init_rate_var: float, gate: float, config: MotionConfig,
                 keep_history: bool):
        self._dim = dim
        self._accel_var = accel_var
        self._init_rate_var = init_rate_var
        self._gate = gate
        self._config = config
        self._keep = keep_history
        self.reset()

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
        F, Q = cv_transition(dt, self._accel_var, self._dim)
        if dt == 0:
            return self._x.copy(), self._P.copy(), F
        P = F @ self._P @ F.T + Q
        return F @ self._x, 0.5 * (P + P.T), F

    def _predict_only(self, stamp) -> tuple[np.ndarray, np.ndarray]:
        if self._x is None:
            raise RuntimeError("the filter has no state yet: it needs a measurement first")
        x, P, _ = self._predicted(self._check_stamp(stamp))
        return x, P

    def _record(self, stamp, x, P, xp, Pp, F) -> None:
        self._x, self._P, self._stamp = x, P, stamp
        if self._keep:
            self._rec_x.append(x)
            self._rec_P.append(P)
            self._rec_xp.append(xp)
            self._rec_Pp.append(Pp)
            self._rec_F.append(F)
            self._rec_seg.append(self._segment)

    def _restart(self, stamp: float, z: np.ndarray, var: float) -> None:
        d = self._dim
        x = np.concatenate([z, np.zeros(d)])
        P = np.diag(np.concatenate([np.full(d, var), np.full(d, self._init_rate_var)]))
        self._segment += 1
        self._rejects = 0
        self._measured = stamp
        # A segment's first step has no predecessor: its "prediction" is itself (never used by the smoother).
        self._record(stamp, x, P, x.copy(), P.copy(), np.eye(2 * d))

    def _update(self, stamp, z: np.ndarray, std) -> tuple[bool, bool, float]:
        """Predict to ``stamp``, gate, update. Returns ``(accepted, restarted, distance2)``."""
        stamp = self._check_stamp(stamp)
        std = float(std)
        if not (math.isfinite(std) and std > 0):
            raise ValueError(f"std must be finite and > 0, got {std}")
        if not np.all(np.isfinite(z)):
            raise ValueError(f"measurement must be finite, got {z}")
        var = std * std
        if self._x is None or stamp - self._measured > self._config.max_gap:
            self._restart(stamp, z, var)
            return True, True, math.nan
        d = self._dim
        xp, Pp, F = self._predicted(stamp)
        y = self._innovation(z - xp[:d])
        S = Pp[:d, :d] + var * np.eye(d)
        distance2 = float(y @ np.linalg.solve(S, y))
        if distance2 > self._gate:
            if self._rejects >= self._config.max_rejects:
                self._restart(stamp, z, var)
                return True, True, distance2
            self._rejects += 1
            self._record(stamp, xp, Pp, xp, Pp, F)
            return False, False, distance2
        K = np.linalg.solve(S, Pp[:d]).T  # P H^T S^-1 with H = [I 0], S and P symmetric
        x = xp + K @ y
        A = np.eye(2 * d)
        A[:, :d] -= K  # I - K H
        P = A @ Pp @ A.T + var * (K @ K.T)  # Joseph form: stays symmetric PSD whatever the rounding
        self._rejects = 0
        self._measured = stamp
        self._record(stamp, x, 0.5 * (P + P.T), xp, Pp, F)
        return True, False, distance2

    def _skip(self, stamp) -> None:
        if self._x is None:
            raise RuntimeError("the filter has no state yet: it needs a measurement first")
        stamp = self._check_stamp(stamp)
        xp, Pp, F = self._predicted(stamp)
        self._record(stamp, xp, Pp, xp, Pp, F)

    # --- smoother ---------------------------------------------------------------------------------------

    def _smoothed(self) -> tuple[np.ndarray, np.ndarray]:
        """RTS over each segment separately: smoothed ``(x (N, 2d), P (N, 2d, 2d))`` for every recorded step."""
        n = len(self._rec_x)
        if n == 0:
            return np.zeros((0, 2 * self._dim)), np.zeros((0, 2 * self._dim, 2 * self._dim))
        xf = np.array(self._rec_x)
        Pf = np.array(self._rec_P)
        xs = xf.copy()
        Ps = Pf.copy()
        if n == 1:
            return xs, Ps
        xp = np.array(self._rec_xp)
        Pp = np.array(self._rec_Pp)
        F = np.array(self._rec_F)
        seg = np.array(self._rec_seg)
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


class _AngleCVFilter(_CVFilter):
    """The 1-D filter on an angle: the residual of two angles is only known modulo 2 pi, so it is wrapped."""

    def _innovation(self, residual: np.ndarray) -> np.ndarray:
        return wrap_angle(residual)


class MotionFilter:
    """Constant-velocity Kalman filter of one robot's 3-D position, with gating, segments and RTS smoothing.

    Call :meth:`update` once per frame the robot is measured, with stamps non-decreasing (an equal stamp
    updates without predicting; an earlier one is a ValueError). :meth:`predict` extrapolates without
    changing anything (live display); :meth:`smooth` gives the recording's best trajectory. Behaviour of the
    gate, restarts and segments: module docstring.

    ``keep_history=False`` keeps no history (long live runs that never smooth); :attr:`history` and
    :meth:`smooth` are then empty.
    """

    def __init__(self, config: MotionConfig | None = None, *, keep_history: bool = True):
        self.config = config or MotionConfig()
        gate = chi2_3dof_quantile(self.config.gate_probability)
        self._kf = _CVFilter(3, self.config.accel_std**2, self.config.init_velocity_std**2, gate, self.config,
                             keep_history)
        self._steps: list[FilterStep] = []

    @property
    def gate(self) -> float:
        """Threshold on the squared Mahalanobis distance of the innovation: the chi-square (3 dof) quantile of
        ``gate_probability``."""
        return self._kf._gate

    @property
    def initialized(self) -> bool:
        """Whether there is a state to predict from (a measurement since construction or :meth:`reset`)."""
        return self._kf.initialized

    @property
    def stamp(self) -> float | None:
        """The stamp of the last measurement (None before the first)."""
        return self._kf._stamp if self._kf.initialized else None

    def update(self, stamp: float, position, std: float) -> FilterStep:
        """Predict to ``stamp``, gate the measured ``position`` (3,) of noise ``std`` (m, per axis), update."""
        z = np.asarray(position, dtype=float).reshape(-1)
        if z.shape != (3,):
            raise ValueError(f"position must have 3 values, got shape {np.shape(position)}")
        accepted, restarted, distance2 = self._kf._update(stamp, z, std)
        x, P = self._kf._x, self._kf._P
        step = FilterStep(self._kf._stamp, x[:3].copy(), x[3:].copy(), P.copy(), accepted, restarted,
                          self._kf._segment, distance2)
        if self._kf._keep:
            self._steps.append(step)
        return step

    def predict(self, stamp: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(position, velocity, covariance)`` predicted at ``stamp`` (>= the last one); the state is unchanged.

        The prediction is made whatever the time since the last measurement (its covariance says how much it
        is worth); RuntimeError before the first measurement.
        """
        x, P = self._kf._predict_only(stamp)
        return x[:3].copy(), x[3:].copy(), P

    @property
    def history(self) -> list[FilterStep]:
        """Every step returned by :meth:`update` since construction or :meth:`reset`, oldest first."""
        return list(self._steps)

    def smooth(self) -> list[FilterStep]:
        """RTS-smoothed steps: same stamps and flags as :attr:`history`, smoothed position, velocity, covariance.

        Each segment is smoothed on its own. Gated-out steps get a smoothed state too (from the
        measurements around them). The forward filter is unchanged and can go on updating.
        """
        xs, Ps = self._kf._smoothed()
        return [
            FilterStep(s.stamp, x[:3].copy(), x[3:].copy(), P, s.accepted, s.restarted, s.segment, s.distance2)
            for s, x, P in zip(self._steps, xs, Ps, strict=True)
        ]

    def reset(self) -> None:
        """Forget state and history; the next measurement restarts the filter in segment 0."""
        self._kf.reset()
        self._steps = []


class YawFilter:
    """Constant-rate Kalman filter of one robot's heading (yaw, yaw rate), with wrap-around and RTS smoothing.

    Same shape as :class:`MotionFilter` (module docstring for the model and the angle handling): no gate,
    restarts on the first measurement and after ``max_gap`` seconds without one (new segment). Stamps must be
    non-decreasing across :meth:`update` and :meth:`skip`. Steps are :class:`YawStep` objects, from
    :meth:`update`, :meth:`skip`, :attr:`history` and :meth:`smooth` alike.
    """

    def __init__(self, config: MotionConfig | None = None, *, keep_history: bool = True):
        self.config = config or MotionConfig()
        self._kf = _AngleCVFilter(1, self.config.yaw_accel_std**2, self.config.init_yaw_rate_std**2, math.inf,
                                  self.config, keep_history)
        self._steps: list[YawStep] = []

    @property
    def initialized(self) -> bool:
        """Whether there is a state to predict from (a measurement since construction or :meth:`reset`)."""
        return self._kf.initialized

    def _step(self, measured: bool, restarted: bool) -> YawStep:
        x, P = self._kf._x, self._kf._P
        step = YawStep(self._kf._stamp, wrap_angle(x[0]), float(x[1]), P.copy(), measured, restarted,
                       self._kf._segment)
        if self._kf._keep:
            self._steps.append(step)
        return step

    def update(self, stamp: float, yaw: float, std: float) -> YawStep:
        """Predict to ``stamp`` and update with the measured ``yaw`` (rad, any range) of noise ``std`` (rad)."""
        z = np.array([wrap_angle(float(yaw))])
        _, restarted, _ = self._kf._update(stamp, z, std)
        return self._step(True, restarted)

    def skip(self, stamp: float) -> YawStep:
        """A step without measurement: predict to ``stamp`` and record it, so that :meth:`smooth` interpolates.

        RuntimeError before the first measurement (there is nothing to predict from).
        """
        self._kf._skip(stamp)
        return self._step(False, False)

    def predict(self, stamp: float) -> tuple[float, float, np.ndarray]:
        """``(yaw, yaw_rate, covariance)`` predicted at ``stamp``, the state unchanged; yaw wrapped to (-pi, pi]."""
        x, P = self._kf._predict_only(stamp)
        return wrap_angle(x[0]), float(x[1]), P

    @property
    def history(self) -> list[YawStep]:
        """Every step from :meth:`update` and :meth:`skip` since construction or :meth:`reset`, oldest first."""
        return list(self._steps)

    def smooth(self) -> list[YawStep]:
        """RTS-smoothed :class:`YawStep` list, same stamps and flags as :attr:`history`, per segment.

        The smoother runs on the unwrapped yaw the filter keeps internally; the yaws are wrapped on output
        (``np.unwrap`` of them gives the continuous heading back).
        """
        xs, Ps = self._kf._smoothed()
        return [
            YawStep(s.stamp, wrap_angle(x[0]), float(x[1]), P, s.measured, s.restarted, s.segment)
            for s, x, P in zip(self._steps, xs, Ps, strict=True)
        ]

    def reset(self) -> None:
        """Forget state and history; the next measurement restarts the filter in segment 0."""
        self._kf.reset()
        self._steps = []
