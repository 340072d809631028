"""Motion model of a tracked robot: a constant-velocity Kalman filter with gating, and an RTS smoother.

This is the tool's motion model for ground-truth trajectories. The tracker hands over, per robot and frame,
the measured position of the robot's box (m, z-up world frame), its stamp (s) and how much to trust it. Live
use reads the forward filter (:meth:`MotionFilter.update`, :meth:`MotionFilter.predict`): it only knows the
past. Recordings read the Rauch-Tung-Striebel smoother (:meth:`MotionFilter.smooth`), which uses the whole
recording and is the exact Gaussian posterior of every state given all measurements of its segment, so it
is the better ground truth wherever the future is available.

Model. The state is ``[position (3), velocity (3)]`` with white-noise acceleration of spectral density
``accel_std**2`` per axis (the continuous Wiener-velocity model), discretised exactly for each interval
``dt``: ``F = [[I, dt I], [0, I]]`` and ``Q = [[dt^3/3 D, dt^2/2 D], [dt^2/2 D, dt D]]`` with ``D =
diag(q_x, q_y, q_z)``: ``accel_std**2`` on every axis, except ``vertical_accel_std**2`` along z for a flying
robot (:class:`MotionFilter`). The exact
discretisation matters because stamps are irregular (5-20 Hz, with gaps): predicting over ``dt1`` then
``dt2`` gives the same state as predicting over ``dt1 + dt2`` at once, so a gated-out measurement leaves the
estimate exactly where it would have been without that frame.

Measurement noise (:func:`measurement_std`). A box centre from ``n`` points averages ``n`` noisy surface
points, hence the ``point_std / sqrt(n)`` term; a box that does not match the robot's datasheet dimensions
(partial view, merged with a person or a wall) has its centre displaced by roughly its size error, hence the
term proportional to the fit error; ``base_std`` is a floor for what neither term sees (calibration, the
sensor's systematic error) and keeps a 1000-point perfect fit from being believed to the micrometre.
:meth:`MotionFilter.update` takes that noise as one value for all axes or one per axis, plus a covariance
where the caller knows the directions it measured badly (a drone's partial view: rptrack.tracking.estimate).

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

Abrupt stops (:mod:`rptrack.tracking.maneuver`). With ``maneuver_gain`` above 1, :meth:`MotionFilter.smooth`
raises the horizontal process noise around the stops, starts and corners that the forward filter's
innovations show (the constant-velocity smoother rounds them off), filters the recorded measurements again
with it and smooths that, for the positions; the live filter only records a little more per step.

All matrices are small (6x6, 2x2); the forward filter is plain numpy per step and the smoother's gains are
computed for a whole history in one batched solve (the arithmetic: :mod:`rptrack.tracking.kalman`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rptrack.tracking.kalman import AngleCVFilter, CVFilter, chi2_3dof_quantile, cv_transition, wrap_angle
from rptrack.tracking.maneuver import maneuver_scale, runs_that_fit

__all__ = [
    "FilterStep",
    "chi2_3dof_quantile",
    "MotionConfig",
    "MotionFilter",
    "YawFilter",
    "YawStep",
    "cv_transition",
    "measurement_std",
    "wrap_angle",
]


HORIZONTAL = (0, 1)  # the axes a stop shows on and the smoother's manoeuvres raise (z has its own noise)


@dataclass
class MotionConfig:
    """Tunables of the motion model (module docstring); plain dataclass, the pipeline wraps it in pydantic."""

    accel_std: float = 1.0  # m/s^2, white-noise acceleration of the CV model (per axis)
    vertical_accel_std: float | None = None  # m/s^2, along z for a flying robot (None: accel_std; see MotionFilter)
    base_std: float = 0.01  # m, measurement noise floor
    point_std: float = 0.1  # m, noise ~ point_std / sqrt(n_points)
    fit_std: float = 0.1  # m per unit fit error (partial views, merges)
    gate_probability: float = 0.999  # chi-square gate (3 dof) on the innovation
    max_rejects: int = 5  # consecutive gated measurements after which the filter restarts on the measurement
    max_gap: float = 1.0  # s without a measurement after which a new segment starts (no smoothing across)
    init_velocity_std: float = 1.0  # m/s
    yaw_accel_std: float = 1.0  # rad/s^2, white-noise angular acceleration of the yaw filter
    init_yaw_rate_std: float = 1.0  # rad/s, yaw-rate std of a (re)started yaw filter
    # Smoother only (tracking.maneuver): process noise times maneuver_gain around runs of maneuver_window
    # updates whose mean squared normalised innovation per axis exceeds maneuver_threshold (1: off).
    maneuver_gain: float = 1.0
    maneuver_window: int = 3
    maneuver_threshold: float = 20.0
    maneuver_lead: int = 2
    maneuver_span: int = 5  # steps each side of a raised run whose residuals count too
    maneuver_min_ratio: float = 1.5  # the plain smoother's squared residuals over the raised one's that keep a run

    def __post_init__(self) -> None:
        for name in ("accel_std", "base_std", "point_std", "fit_std", "yaw_accel_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        if self.vertical_accel_std is not None and not (math.isfinite(self.vertical_accel_std)
                                                        and self.vertical_accel_std >= 0):
            raise ValueError(f"vertical_accel_std must be finite and >= 0, got {self.vertical_accel_std}")
        for name in ("max_gap", "init_velocity_std", "init_yaw_rate_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not 0 < self.gate_probability < 1:
            raise ValueError(f"gate_probability must be in (0, 1), got {self.gate_probability}")
        if self.max_rejects < 0:
            raise ValueError(f"max_rejects must be >= 0, got {self.max_rejects}")
        if not (math.isfinite(self.maneuver_gain) and self.maneuver_gain >= 1):
            raise ValueError(f"maneuver_gain must be finite and >= 1, got {self.maneuver_gain}")
        if self.maneuver_window < 1 or self.maneuver_lead < 0 or self.maneuver_span < 1:
            raise ValueError(f"maneuver_window and maneuver_span must be >= 1 and maneuver_lead >= 0, got "
                             f"{self.maneuver_window}, {self.maneuver_span} and {self.maneuver_lead}")
        if not (math.isfinite(self.maneuver_min_ratio) and self.maneuver_min_ratio >= 1):
            raise ValueError(f"maneuver_min_ratio must be finite and >= 1, got {self.maneuver_min_ratio}")
        if not (math.isfinite(self.maneuver_threshold) and self.maneuver_threshold > 0):
            raise ValueError(f"maneuver_threshold must be finite and > 0, got {self.maneuver_threshold}")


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


class MotionFilter:
    """Constant-velocity Kalman filter of one robot's 3-D position, with gating, segments and RTS smoothing.

    Call :meth:`update` once per frame the robot is measured, with stamps non-decreasing (an equal stamp
    updates without predicting; an earlier one is a ValueError). :meth:`predict` extrapolates without
    changing anything (live display); :meth:`smooth` gives the recording's best trajectory. Behaviour of the
    gate, restarts and segments: module docstring.

    ``keep_history=False`` keeps no history (long live runs that never smooth); :attr:`history` and
    :meth:`smooth` are then empty.

    ``flying``: the robot flies (a drone), so its vertical acceleration noise is ``vertical_accel_std``: a
    drone taking off or landing accelerates up and down about 2 m/s^2, which the horizontal ``accel_std``
    (the smoother's stiffness, right for its horizontal path) turns into a 5 cm overshoot. A ground robot's
    height is the floor's, and a vertical velocity it does not have is better known the stiffer it is
    (motion compensation skips a robot whose velocity it knows badly), so it keeps ``accel_std`` on all axes.
    It may be set while filtering (:attr:`flying`): it applies from the next prediction on.
    """

    def __init__(self, config: MotionConfig | None = None, *, keep_history: bool = True, flying: bool = False):
        self.config = config or MotionConfig()
        gate = chi2_3dof_quantile(self.config.gate_probability)
        c = self.config
        self._kf = CVFilter(3, c.accel_std**2, c.init_velocity_std**2, gate, c.max_gap, c.max_rejects, keep_history)
        self._flying = False
        self.flying = flying
        self._steps: list[FilterStep] = []

    @property
    def flying(self) -> bool:
        """Whether the vertical acceleration noise is ``vertical_accel_std`` (class docstring)."""
        return self._flying

    @flying.setter
    def flying(self, value: bool) -> None:
        c = self.config
        self._flying = bool(value)
        vertical = c.accel_std if not self._flying or c.vertical_accel_std is None else c.vertical_accel_std
        self._kf._accel_var = (c.accel_std**2, c.accel_std**2, vertical**2)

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

    def update(self, stamp: float, position, std, covariance=None) -> FilterStep:
        """Predict to ``stamp``, gate the measured ``position`` (3,), update.

        The measurement's noise is ``std`` (m): one value for every axis, or three (x, y, z), plus
        ``covariance`` ((3, 3), m^2) where given: a model fit measures some directions far better than
        others (a drone seen from one side: along the view and in height, not across).
        """
        z = np.asarray(position, dtype=float).reshape(-1)
        if z.shape != (3,):
            raise ValueError(f"position must have 3 values, got shape {np.shape(position)}")
        accepted, restarted, distance2 = self._kf._update(stamp, z, std, covariance)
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
        measurements around them). The forward filter is unchanged and can go on updating. With
        ``maneuver_gain`` above 1 the positions follow abrupt stops and starts (:meth:`_maneuver_positions`).
        """
        xs, Ps = self._kf._smoothed()
        positions = self._maneuver_positions(xs)
        return [
            FilterStep(s.stamp, p.copy(), x[3:].copy(), P, s.accepted, s.restarted, s.segment, s.distance2)
            for s, p, x, P in zip(self._steps, positions, xs, Ps, strict=True)
        ]

    def _maneuver_positions(self, xs: np.ndarray) -> np.ndarray:
        """The smoothed positions with the process noise raised around the manoeuvres that pass the fit test
        (rptrack.tracking.maneuver), or the plain smoother's ``xs`` positions where there are none.

        Only positions: the raised noise lets the velocity follow the measurement noise inside a run (on
        tof_stop_and_go the heading from it went from 0.3 to 6.9 degrees RMS while driving), so velocities
        and covariances stay the plain smoother's.
        """
        scale = self.maneuver_scale()
        if scale is None or not np.any(scale > 1):
            return xs[:, :3]
        c = self.config
        raised = self._kf._smoothed(np.column_stack([scale, scale, np.ones_like(scale)]))[0]
        z = self._kf._measurements()[:, :2]
        kept = runs_that_fit(scale, np.sum((z - xs[:, :2]) ** 2, axis=1), np.sum((z - raised[:, :2]) ** 2, axis=1),
                             np.asarray(self._kf._rec_seg), span=c.maneuver_span, min_ratio=c.maneuver_min_ratio)
        if not np.any(kept > 1):
            return xs[:, :3]
        if not np.array_equal(kept, scale):
            raised = self._kf._smoothed(np.column_stack([kept, kept, np.ones_like(kept)]))[0]
        return raised[:, :3]

    def maneuver_scale(self) -> np.ndarray | None:
        """Per step of :attr:`history`, the factor on the horizontal process noise around the abrupt stops,
        starts and turns that the forward filter's innovations show (rptrack.tracking.maneuver): the
        candidates, which :meth:`smooth` keeps where the raised noise fits the measurements far better; None
        when ``maneuver_gain`` is 1 (the plain smoother)."""
        c = self.config
        if c.maneuver_gain == 1 or not self._steps:
            return None
        d2, segment = self._kf._innovations(HORIZONTAL)
        return maneuver_scale(d2, segment, window=c.maneuver_window, threshold=c.maneuver_threshold,
                              gain=c.maneuver_gain, lead=c.maneuver_lead)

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
        c = self.config
        self._kf = AngleCVFilter(1, c.yaw_accel_std**2, c.init_yaw_rate_std**2, math.inf, c.max_gap, c.max_rejects,
                                 keep_history)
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
