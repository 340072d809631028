"""The smoother's manoeuvre detection (rptrack.tracking.maneuver) and the refiltered RTS pass it drives."""

import numpy as np
import pytest

from rptrack.tracking.maneuver import maneuver_scale, runs_that_fit
from rptrack.tracking.motion import MotionConfig, MotionFilter, cv_transition

NAN = np.nan


# --- the detector, by hand ---------------------------------------------------------------------------------


def test_maneuver_scale_hand_computed():
    # Updates 1..10 (step 0 restarts): d2 / median = 1 except three 30s. Means of 3: 1, 1, 10.67, 20.3, 30,
    # 20.3, 10.67, 1 -> windows 2..6 fire (> 10); window j covers steps j+1..j+3, plus one lead step before.
    d2 = [NAN, 1, 1, 1, 1, 30, 30, 30, 1, 1, 1]
    scale = maneuver_scale(d2, np.zeros(11, int), window=3, threshold=10.0, gain=5.0, lead=1)
    np.testing.assert_array_equal(scale, [1, 1, 5, 5, 5, 5, 5, 5, 5, 5, 1])
    # Relative to the robot's own median: the same innovations ten times larger give the same answer.
    scaled = maneuver_scale(np.array(d2) * 10, np.zeros(11, int), window=3, threshold=10.0, gain=5.0, lead=1)
    np.testing.assert_array_equal(scaled, scale)
    # Above the highest mean: nothing.
    assert np.all(maneuver_scale(d2, np.zeros(11, int), window=3, threshold=31.0, gain=5.0, lead=1) == 1)


def test_maneuver_scale_isolated_outlier_and_gaps():
    # One outlier among ones: the best window mean is (30 + 1 + 1) / 3 = 10.67, below 11.
    d2 = [NAN, 1, 1, 1, 30, 1, 1, 1]
    assert np.all(maneuver_scale(d2, np.zeros(8, int), window=3, threshold=11.0, gain=5.0, lead=1) == 1)
    # Steps without an update (nan: gated out, predict only) are passed over: updates 1, 2, 4 make a window.
    # Median 1; means (20,20,20) on steps 1-4, (20,20,1) on 2-5, (20,1,1) = 7.3 on 4-6 fire, (1,1,1) not.
    d2 = [NAN, 20, 20, NAN, 20, 1, 1, 1, 1, 1]
    scale = maneuver_scale(d2, np.zeros(10, int), window=3, threshold=5.0, gain=4.0, lead=0)
    np.testing.assert_array_equal(scale, [1, 4, 4, 4, 4, 4, 4, 1, 1, 1])
    scale = maneuver_scale(d2, np.zeros(10, int), window=3, threshold=8.0, gain=4.0, lead=0)
    np.testing.assert_array_equal(scale, [1, 4, 4, 4, 4, 4, 1, 1, 1, 1])


def test_maneuver_scale_stays_in_its_segment():
    # A window across a restart does not fire, and the lead does not reach into the previous segment.
    d2 = [NAN, 1, 1, 1, 30, NAN, 30, 30, 30, 1, 1]
    seg = np.array([0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1])
    scale = maneuver_scale(d2, seg, window=3, threshold=20.0, gain=3.0, lead=2)
    # Means (median 1): (1,1,1) (1,1,30) = 10.7, two across the restart, (30,30,30) on steps 6-8 and
    # (30,30,1) = 20.3 on 7-9 fire, (30,1,1) not; lead 2 -> from step 5 (the segment's first), not 4.
    np.testing.assert_array_equal(scale, [1, 1, 1, 1, 1, 3, 3, 3, 3, 3, 1])


def test_maneuver_scale_rejects_bad_parameters():
    with pytest.raises(ValueError):
        maneuver_scale([1.0, 2.0], [0], window=1, threshold=1.0, gain=2.0, lead=0)
    with pytest.raises(ValueError):
        maneuver_scale([1.0, 2.0], [0, 0], window=0, threshold=1.0, gain=2.0, lead=0)
    with pytest.raises(ValueError):
        maneuver_scale([1.0, 2.0], [0, 0], window=1, threshold=1.0, gain=0.5, lead=0)


def test_runs_that_fit_hand_computed():
    scale = np.array([1, 5, 5, 1, 1, 1, 5, 1])
    plain = np.array([1, 4, 4, 1, 1, 1, 1.2, NAN])
    raised = np.array([1, 1, 1, 1, 1, 1, 1.0, NAN])
    # Run 1-2 with one step each side: 9 / 3 = 3; run 6 with steps 5 and 7 (no measurement): 2.2 / 2 = 1.1.
    np.testing.assert_array_equal(runs_that_fit(scale, plain, raised, np.zeros(8, int), span=1, min_ratio=1.5),
                                  [1, 5, 5, 1, 1, 1, 1, 1])
    assert np.all(runs_that_fit(scale, plain, raised, np.zeros(8, int), span=1, min_ratio=3.5) == 1)


# --- the refiltered smoother ------------------------------------------------------------------------------


def batch_posterior(stamps, zs, std, accel_vars, init_rate_var):
    """Joint Gaussian posterior of all states (3-D CV) from one information matrix, with process noise
    ``accel_vars[k]`` (3 values) between states k-1 and k: the exact answer the refiltered RTS must give."""
    n, s = len(stamps), 6
    J = np.zeros((n * s, n * s))
    h = np.zeros(n * s)
    P0 = np.diag([std**2] * 3 + [init_rate_var] * 3)
    J[:s, :s] += np.linalg.inv(P0)
    h[:s] += np.linalg.solve(P0, np.r_[zs[0], 0, 0, 0])
    H = np.hstack([np.eye(3), np.zeros((3, 3))])
    for k in range(1, n):
        F, Q = cv_transition(stamps[k] - stamps[k - 1], accel_vars[k], 3)
        A = np.zeros((s, n * s))
        A[:, (k - 1) * s : k * s] = -F
        A[:, k * s : (k + 1) * s] = np.eye(s)
        J += A.T @ np.linalg.solve(Q, A)
        J[k * s : (k + 1) * s, k * s : (k + 1) * s] += H.T @ H / std**2
        h[k * s : (k + 1) * s] += H.T @ zs[k] / std**2
    return np.linalg.solve(J, h).reshape(n, s)


def test_refiltered_smoother_is_the_batch_posterior_with_scaled_noise():
    rng = np.random.default_rng(3)
    stamps = np.cumsum(rng.uniform(0.05, 0.15, 25))
    zs = np.column_stack([0.4 * stamps, 0.1 * stamps, np.ones_like(stamps)]) + rng.normal(0, 0.01, (25, 3))
    config = MotionConfig(accel_std=0.3, gate_probability=0.999999)
    f = MotionFilter(config)
    for t, z in zip(stamps, zs, strict=True):
        f.update(t, z, 0.01)
    scale = np.ones((25, 3))
    scale[10:14, :2] = 30.0  # the horizontal axes of four steps, as the smoother raises them
    xs, _ = f._kf._smoothed(scale)
    expected = batch_posterior(stamps, zs, 0.01, [0.09 * row for row in scale], 1.0)
    np.testing.assert_allclose(xs, expected, rtol=0, atol=1e-9)
    # All ones: the plain smoother exactly.
    np.testing.assert_allclose(f._kf._smoothed(np.ones(25))[0], f._kf._smoothed()[0], rtol=0, atol=1e-12)
    with pytest.raises(ValueError):
        f._kf._smoothed(np.ones(24))


def dead_stops(seed, rate=10.0, speed=0.4, length=2.0, hover=1.0, legs=6, noise=0.003):
    """A drone flying a line back and forth at ``speed``, stopping dead at each end and hovering."""
    t_leg = length / speed
    t = np.arange(0, legs * (t_leg + hover), 1 / rate)
    leg, r = np.divmod(t, t_leg + hover)
    forward = leg % 2 == 0
    x = np.where(r < t_leg, speed * r, length)
    x = np.where(forward, x, length - x)
    truth = np.column_stack([x, 0.3 * x, np.full_like(x, 1.2)])
    rng = np.random.default_rng(seed)
    return t, truth, truth + rng.normal(0, noise, truth.shape)


def smoothed_errors(config, seed, told=0.01):
    t, truth, zs = dead_stops(seed)
    f = MotionFilter(config, flying=True)
    for ti, z in zip(t, zs, strict=True):
        f.update(ti, z, told)
    return np.linalg.norm(np.array([s.position for s in f.smooth()]) - truth, axis=1), f


def test_dead_stops_are_followed():
    # Measured with 3 mm noise, told 1 cm (base_std, the pipeline's floor: its noise is a rule of thumb above
    # the true one, and the detector reads innovations relative to the robot's own median).
    plain = MotionConfig(accel_std=0.3, vertical_accel_std=1.0)
    adaptive = MotionConfig(accel_std=0.3, vertical_accel_std=1.0, maneuver_gain=30.0)
    worst_plain = worst = rms_plain = rms = 0.0
    for seed in range(3):
        e0, _ = smoothed_errors(plain, seed)
        e1, f = smoothed_errors(adaptive, seed)
        worst_plain, worst = max(worst_plain, e0.max()), max(worst, e1.max())
        rms_plain, rms = rms_plain + np.mean(e0**2), rms + np.mean(e1**2)
        assert np.any(f.maneuver_scale() > 1)
        # Only positions change: velocities (the heading's source) stay the plain smoother's.
        _, f_plain = smoothed_errors(plain, seed)
        np.testing.assert_array_equal([s.velocity for s in f.smooth()], [s.velocity for s in f_plain.smooth()])
    # Measured: max 1.70 cm -> 0.95 cm; RMS 0.41 cm -> 0.33 cm (3 seeds).
    assert worst < 0.7 * worst_plain
    assert rms < 0.9 * rms_plain


def test_straight_flight_keeps_its_smoothing():
    # No stop: the detector finds nothing, and the smoother is the plain one exactly.
    rng = np.random.default_rng(5)
    t = np.arange(0, 10, 0.1)
    truth = np.column_stack([0.4 * t, -0.2 * t, np.full_like(t, 1.0)])
    zs = truth + rng.normal(0, 0.01, truth.shape)
    steps = []
    for config in (MotionConfig(), MotionConfig(maneuver_gain=30.0)):
        f = MotionFilter(config, flying=True)
        for ti, z in zip(t, zs, strict=True):
            f.update(ti, z, 0.01)
        steps.append(np.array([s.position for s in f.smooth()]))
    np.testing.assert_array_equal(steps[0], steps[1])


def test_maneuver_config_validation():
    for bad in ({"maneuver_gain": 0.5}, {"maneuver_window": 0}, {"maneuver_threshold": 0.0},
                {"maneuver_lead": -1}, {"maneuver_span": 0}, {"maneuver_min_ratio": 0.9}):
        with pytest.raises(ValueError):
            MotionConfig(**bad)
