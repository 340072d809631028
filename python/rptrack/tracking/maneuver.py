"""Manoeuvre detection for the smoother: where the forward filter's innovations say the robot stopped or
started abruptly, the process noise is raised, so that the RTS smoother follows the stop.

Why. The constant-velocity model's white acceleration (``accel_std``, 0.3 m/s^2) is what makes the smoother
smooth: it is right while a robot drives or flies along, and wrong for the few frames in which a drone stops
dead at the end of a line (0.4 m/s to hover in a tenth of a second) or a ground robot brakes. There the
smoother rounds the corner of the velocity off and the position overshoots or lags by several centimetres.
A larger ``accel_std`` everywhere would follow the stop and lose the smoothing everywhere else.

How. During such a manoeuvre the forward filter's predictions run ahead of (or behind) the measurements for
a few frames in a row, so its squared normalised innovations (``d2``) run far above their usual level. That
level is the robot's own median ``d2`` over its history, not the chi-square's: the measurement noise is a
rule of thumb (tracking.motion.measurement_std) that overstates a drone's by a factor of several, so that its
median ``d2`` is 0.05-0.15 instead of 2.37. For each window of ``window`` consecutive updates of one
segment whose mean ``d2 / median`` exceeds ``threshold``, the process noise of the
steps in the window and of the ``lead`` steps before it (the manoeuvre began before the innovations showed
it) is multiplied by ``gain``. Isolated outliers (one bad measurement in a window) raise the mean far less
than a run of consistent misses does, and the gate has already removed the worst. The forward filter is
left as it is (the live output, every robot, every frame); the smoother filters the recorded measurements
again with these process noises (:meth:`rptrack.tracking.kalman.CVFilter._smoothed`) and smooths that.

A drone's measurement errors come in runs too (partial views, its points merged with the floor before it
takes off), so a candidate is kept only where the raised noise fits the measurements around it clearly
better than the plain smoother (:func:`runs_that_fit`, a likelihood-ratio test of the two models). Only the
horizontal axes are read and raised (tracking.motion): a flying robot's vertical noise is already its own
(vertical_accel_std), and its height errors are what raising it would follow.
"""

from __future__ import annotations

import numpy as np

__all__ = ["maneuver_scale", "runs_that_fit"]


def maneuver_scale(d2, segment, *, window: int, threshold: float, gain: float, lead: int) -> np.ndarray:
    """Per-step multiplier of the process noise (1 or ``gain``) from the forward filter's innovations.

    ``d2`` (N,): squared normalised innovation of each step's update, nan where there was none (restart,
    gated out, predict only); ``segment`` (N,): the steps' segment indices. Windows are over consecutive
    updates of one segment (steps without an update are passed over, not counted). Module docstring: why.
    """
    d2 = np.asarray(d2, dtype=float)
    segment = np.asarray(segment)
    n = len(d2)
    if segment.shape != (n,):
        raise ValueError(f"d2 and segment must have the same length, got {n} and {segment.shape}")
    if window < 1 or lead < 0 or not (threshold > 0 and gain >= 1):
        raise ValueError(f"bad manoeuvre parameters: window {window}, lead {lead}, threshold {threshold}, "
                         f"gain {gain}")
    scale = np.ones(n)
    steps = np.flatnonzero(np.isfinite(d2))  # the updates
    if len(steps) < window or gain == 1:
        return scale
    # Mean d2 / median(d2) over each run of `window` consecutive updates (cumulative sums: no loop).
    median = float(np.median(d2[steps]))
    if not median > 0:
        return scale
    values = d2[steps] / median
    sums = np.concatenate([[0.0], np.cumsum(values)])
    means = (sums[window:] - sums[:-window]) / window
    first, last = steps[: len(means)], steps[window - 1 :]
    hits = (means > threshold) & (segment[first] == segment[last])
    # Mark [first - lead, last] of every window that fired, within its segment: a difference array.
    lo = np.maximum(first[hits] - lead, 0)
    lo = np.maximum(lo, np.searchsorted(segment, segment[first[hits]], side="left"))  # segments ascend
    marks = np.zeros(n + 1)
    np.add.at(marks, lo, 1)
    np.add.at(marks, last[hits] + 1, -1)
    scale[np.cumsum(marks[:n]) > 0] = gain
    return scale



def runs_that_fit(scale, plain, raised, segment, *, span: int, min_ratio: float) -> np.ndarray:
    """``scale`` with every raised run (consecutive steps above 1) reset to 1 unless the smoother with the
    raised process noise fits the measurements around it much better than the plain one: the sum of squared
    residuals ``plain`` (N,) over the run and ``span`` steps each side (within its segment; nan where a step
    has no measurement) is at least ``min_ratio`` times the sum of ``raised`` (N,) there.

    Why: a stop the plain smoother rounds off leaves residuals of several times the noise for a few frames,
    which the raised noise removes; measurement errors that come in runs (a drone's partial views, its points
    merged with the floor while it stands) raise the innovations too, but the raised smoother only follows
    them a little closer (the ratio stays near 1), so it gains nothing there but noise. A likelihood-ratio
    test of the two models, one run at a time, on scale-free sums (the configured measurement noise is a
    rule of thumb, not the truth).
    """
    scale = np.array(scale, dtype=float)
    plain = np.nan_to_num(np.asarray(plain, dtype=float))
    raised = np.nan_to_num(np.asarray(raised, dtype=float))
    segment = np.asarray(segment)
    n = len(scale)
    up = np.concatenate([[False], scale > 1, [False]])
    starts = np.flatnonzero(up[1:] & ~up[:-1])
    ends = np.flatnonzero(up[:-1] & ~up[1:])  # one past each run
    for lo, hi in zip(starts, ends, strict=True):  # a few runs per recording, not a loop over steps
        near = np.arange(max(lo - span, 0), min(hi + span, n))
        near = near[segment[near] == segment[lo]]
        if not plain[near].sum() >= min_ratio * raised[near].sum():
            scale[lo:hi] = 1.0
    return scale
