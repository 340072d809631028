"""Constant-velocity Kalman filter with gating, RTS smoother and yaw filter (rptrack.tracking.motion)."""

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rptrack.tracking.motion import (
    MotionConfig,
    MotionFilter,
    YawFilter,
    cv_transition,
    measurement_std,
    wrap_angle,
)


def run_filter(stamps, measurements, std, config=None):
    f = MotionFilter(config)
    stds = np.broadcast_to(np.asarray(std, dtype=float), (len(stamps),))
    steps = [f.update(t, z, s) for t, z, s in zip(stamps, measurements, stds, strict=True)]
    return f, steps


def positions(steps):
    return np.array([s.position for s in steps])


def rmse(estimate, truth):
    return float(np.sqrt(np.mean(np.sum((np.asarray(estimate) - truth) ** 2, axis=-1))))


def batch_posterior(stamps, measurements, stds, used, dim, accel_var, init_rate_var):
    """The joint Gaussian posterior of all states of one segment, from one big information matrix.

    Prior on the first state: the first measurement's position (its variance) and zero rate (init variance),
    which is how the filter starts; process terms between consecutive states; measurement terms for the
    later steps flagged in ``used`` (gated-out ones have none). Returns means (N, 2 dim) and covariances.
    """
    n, s = len(stamps), 2 * dim
    J = np.zeros((n * s, n * s))
    h = np.zeros(n * s)
    P0 = np.diag([stds[0] ** 2] * dim + [init_rate_var] * dim)
    m0 = np.concatenate([measurements[0], np.zeros(dim)])
    J[:s, :s] += np.linalg.inv(P0)
    h[:s] += np.linalg.solve(P0, m0)
    H = np.hstack([np.eye(dim), np.zeros((dim, dim))])
    for k in range(1, n):
        F, Q = cv_transition(stamps[k] - stamps[k - 1], accel_var, dim)
        A = np.zeros((s, n * s))
        A[:, (k - 1) * s : k * s] = -F
        A[:, k * s : (k + 1) * s] = np.eye(s)
        J += A.T @ np.linalg.solve(Q, A)
        if used[k]:
            Rinv = np.eye(dim) / stds[k] ** 2
            J[k * s : (k + 1) * s, k * s : (k + 1) * s] += H.T @ Rinv @ H
            h[k * s : (k + 1) * s] += H.T @ Rinv @ measurements[k]
    cov = np.linalg.inv(J)
    mean = np.linalg.solve(J, h)
    return mean.reshape(n, s), np.array([cov[k * s : (k + 1) * s, k * s : (k + 1) * s] for k in range(n)])


# --- measurement noise ---------------------------------------------------------------------------------------


def test_measurement_std_hand_computed():
    c = MotionConfig()
    # sqrt(0.01^2 + 0.1^2 / 100) = sqrt(2e-4)
    assert measurement_std(100, 0.0, c) == pytest.approx(math.sqrt(2e-4), rel=1e-12)
    # sqrt(1e-4 + 0.01 / 25 + (0.1 * 0.5)^2) = sqrt(1e-4 + 4e-4 + 25e-4) = sqrt(3e-3)
    assert measurement_std(25, 0.5, c) == pytest.approx(math.sqrt(3e-3), rel=1e-12)
    # One point, fit error 1: sqrt(1e-4 + 1e-2 + 1e-2)
    assert measurement_std(1, 1.0, c) == pytest.approx(math.sqrt(0.0201), rel=1e-12)
    custom = MotionConfig(base_std=0.02, point_std=0.3, fit_std=0.2)
    # sqrt(4e-4 + 0.09 / 9 + (0.2 * 0.25)^2) = sqrt(4e-4 + 1e-2 + 2.5e-3) = sqrt(0.0129)
    assert measurement_std(9, 0.25, custom) == pytest.approx(math.sqrt(0.0129), rel=1e-12)
    assert isinstance(measurement_std(10, 0.1), float)


def test_measurement_std_monotonic_and_vectorised():
    n = np.array([1, 2, 5, 10, 100, 1000, 10**6])
    by_n = measurement_std(n, 0.2)
    assert by_n.shape == n.shape
    assert np.all(np.diff(by_n) < 0)
    assert by_n[-1] > 0.01  # the floor: never below base_std
    err = np.linspace(0, 1.5, 16)
    by_err = measurement_std(50, err)
    assert np.all(np.diff(by_err) > 0)
    grid = measurement_std(n[:, None], err[None, :])
    assert grid.shape == (7, 16)
    np.testing.assert_allclose(grid[3], measurement_std(10, err), rtol=1e-15)
    for bad_n, bad_err in [(0, 0.1), (-3, 0.1), (10, -0.1), (10, math.nan), (math.nan, 0.1)]:
        with pytest.raises(ValueError):
            measurement_std(bad_n, bad_err)


def test_config_validation():
    for kwargs in [{"gate_probability": 1.0}, {"gate_probability": 0.0}, {"max_rejects": -1}, {"max_gap": 0.0},
                   {"accel_std": -1.0}, {"init_velocity_std": 0.0}, {"base_std": math.inf}]:
        with pytest.raises(ValueError):
            MotionConfig(**kwargs)


# --- one step by hand ----------------------------------------------------------------------------------------


def test_one_predict_update_step_hand_computed():
    # Stationary target at the origin, first measurement exact with std 0.1 at t = 0, second at t = 0.1 reads
    # x = 0.05 (std 0.1). Per axis, q = 1, dt = 0.1:
    #   P0 = diag(0.01, 1)
    #   P- = F P0 F^T + Q = [[0.01 + 0.01 + 0.001/3, 0.1 + 0.005], [0.105, 1 + 0.1]] = [[61/3000, 0.105], [0.105, 1.1]]
    #   S = 61/3000 + 0.01 = 91/3000, K = P- H^T / S = [61/91, 315/91]
    #   P+ = P- - K S K^T = [[61/9100, 3.15/91], [3.15/91, 1.1 - 33.075/91]]
    f = MotionFilter()
    first = f.update(0.0, [0.0, 0.0, 0.0], 0.1)
    assert first.restarted and first.accepted and first.segment == 0 and math.isnan(first.distance2)
    np.testing.assert_allclose(first.covariance, np.diag([0.01] * 3 + [1.0] * 3), rtol=0, atol=1e-17)

    p_pred = np.array([[61 / 3000, 0.105], [0.105, 1.1]])
    pos, vel, cov = f.predict(0.1)
    np.testing.assert_array_equal(pos, 0.0)
    np.testing.assert_array_equal(vel, 0.0)
    np.testing.assert_allclose(cov, np.kron(p_pred, np.eye(3)), rtol=0, atol=1e-15)

    step = f.update(0.1, [0.05, 0.0, 0.0], 0.1)
    gain = np.array([61 / 91, 315 / 91])
    assert step.accepted and not step.restarted and step.segment == 0
    np.testing.assert_allclose(step.position, [0.05 * gain[0], 0, 0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(step.velocity, [0.05 * gain[1], 0, 0], rtol=0, atol=1e-15)
    p_post = np.array([[61 / 9100, 3.15 / 91], [3.15 / 91, 1.1 - 33.075 / 91]])
    np.testing.assert_allclose(step.covariance, np.kron(p_post, np.eye(3)), rtol=0, atol=1e-15)
    # The gate's statistic: 0.05^2 / S = 7.5 / 91, and the gate is chi2(3) at 0.999.
    assert step.distance2 == pytest.approx(float(Fraction(75, 910)), rel=1e-12)
    assert f.gate == pytest.approx(16.266236196238, rel=1e-10)


def test_predict_does_not_change_the_state_and_stamps_must_not_go_back():
    stamps = [0.0, 0.1, 0.25]
    zs = [[0, 0, 0], [0.1, 0, 0], [0.2, 0.05, 0]]
    f_ref, ref = run_filter(stamps, zs, 0.02)
    f = MotionFilter()
    with pytest.raises(RuntimeError):
        f.predict(0.0)
    f.update(stamps[0], zs[0], 0.02)
    f.update(stamps[1], zs[1], 0.02)
    f.predict(0.2)
    f.predict(5.0)
    step = f.update(stamps[2], zs[2], 0.02)
    np.testing.assert_array_equal(step.position, ref[2].position)
    np.testing.assert_array_equal(step.covariance, ref[2].covariance)
    with pytest.raises(ValueError):
        f.update(0.2, zs[2], 0.02)
    with pytest.raises(ValueError):
        f.predict(0.2)
    assert len(f.history) == 3  # the refused update left no trace
    for bad in [([0, 0], 0.02), ([0, 0, math.nan], 0.02), ([0, 0, 0], 0.0), ([0, 0, 0], -1.0)]:
        with pytest.raises(ValueError):
            f.update(0.3, *bad)
    f.reset()
    assert f.history == [] and not f.initialized
    assert f.update(0.0, [1, 2, 3], 0.1).restarted  # after reset, earlier stamps are fine again


def test_equal_stamps_update_without_predicting():
    # Two measurements at one stamp = one measurement at their information-weighted mean.
    z1, s1 = np.array([1.0, 0.0, 0.5]), 0.02
    z2, s2 = np.array([1.03, -0.01, 0.5]), 0.04
    w1, w2 = 1 / s1**2, 1 / s2**2
    fused = (w1 * z1 + w2 * z2) / (w1 + w2)
    a = MotionFilter()
    a.update(0.0, [0.9, 0.0, 0.5], 0.02)
    a.update(0.1, z1, s1)
    step = a.update(0.1, z2, s2)
    b = MotionFilter()
    b.update(0.0, [0.9, 0.0, 0.5], 0.02)
    ref = b.update(0.1, fused, 1 / math.sqrt(w1 + w2))
    assert step.stamp == 0.1 and step.accepted
    np.testing.assert_allclose(step.position, ref.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(step.velocity, ref.velocity, rtol=0, atol=1e-12)
    np.testing.assert_allclose(step.covariance, ref.covariance, rtol=0, atol=1e-12)


# --- smoother = batch posterior ------------------------------------------------------------------------------


def test_rts_smoother_equals_batch_posterior():
    rng = np.random.default_rng(3)
    stamps = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.2, 7))])
    truth = np.array([0.5, -1.0, 0.2]) + stamps[:, None] * np.array([0.6, 0.3, -0.1])
    zs = truth + rng.normal(0, 0.03, truth.shape)
    zs[4] += [0.0, 1.5, 0.0]  # one outlier: gated out, no measurement term in the batch
    stds = rng.uniform(0.02, 0.06, len(stamps))
    config = MotionConfig(accel_std=0.7, init_velocity_std=0.8)
    f, steps = run_filter(stamps, zs, stds, config)
    used = [s.accepted for s in steps]
    assert used == [True] * 4 + [False] + [True] * 3
    assert {s.segment for s in steps} == {0}

    mean, cov = batch_posterior(stamps, zs, stds, used, 3, 0.7**2, 0.8**2)
    smoothed = f.smooth()
    assert [s.stamp for s in smoothed] == list(stamps)
    assert [s.accepted for s in smoothed] == used
    np.testing.assert_allclose([np.r_[s.position, s.velocity] for s in smoothed], mean, rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.covariance for s in smoothed], cov, rtol=0, atol=1e-9)
    # The last step of the smoother is the filter's, and the filter's last step is the batch marginal.
    np.testing.assert_allclose(np.r_[steps[-1].position, steps[-1].velocity], mean[-1], rtol=0, atol=1e-9)
    # Smoothing leaves the forward filter alone: it can go on.
    np.testing.assert_array_equal(f.history[-1].covariance, steps[-1].covariance)


# --- constant-velocity trajectory ----------------------------------------------------------------------------


def test_constant_velocity_convergence_and_rmse():
    rng = np.random.default_rng(0)
    stamps = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.2, 200))])  # 5-20 Hz
    velocity = np.array([0.5, -0.3, 0.1])
    truth = np.array([1.0, 2.0, 0.5]) + stamps[:, None] * velocity
    noise = 0.05
    zs = truth + rng.normal(0, noise, truth.shape)
    f, steps = run_filter(stamps, zs, noise, MotionConfig(accel_std=0.05))
    assert all(s.accepted for s in steps) and steps[-1].segment == 0

    vel_err = np.linalg.norm([s.velocity for s in steps] - velocity, axis=1)
    assert vel_err[0] == pytest.approx(np.linalg.norm(velocity))  # starts at rest
    # Measured: 0.087 at most over the last 50 steps, 0.045 at the end; the filter claims 0.078 (3-axis std).
    assert vel_err[-50:].max() < 0.12
    assert vel_err[-50:].max() < 1.5 * math.sqrt(np.trace(steps[-1].covariance[3:, 3:]))
    assert vel_err[-50:].mean() < 0.5 * vel_err[:10].mean()

    smoothed = f.smooth()
    raw, forward, smooth = rmse(zs, truth), rmse(positions(steps), truth), rmse(positions(smoothed), truth)
    # Measured: raw 0.0876, forward 0.0409 (0.47 of raw), smoothed 0.0190 (0.46 of forward).
    assert raw == pytest.approx(noise * math.sqrt(3), rel=0.05)
    assert forward < 0.6 * raw
    assert smooth < 0.6 * forward
    smooth_vel_err = np.linalg.norm([s.velocity for s in smoothed] - velocity, axis=1)
    assert smooth_vel_err.max() < 0.08  # the smoother's velocity is good from the first step (measured: 0.045)
    # Consistency: the errors are of the size the covariances claim (normalised error per axis near 1; measured
    # 0.59, a little conservative as the truth has no acceleration at all).
    nees = [
        (s.position - t) @ np.linalg.solve(s.covariance[:3, :3], s.position - t) / 3
        for s, t in zip(smoothed, truth, strict=True)
    ]
    assert 0.3 < np.mean(nees) < 1.5


# --- gating --------------------------------------------------------------------------------------------------


def smooth_trajectory(seed=1):
    rng = np.random.default_rng(seed)
    stamps = np.arange(60) * 0.1
    truth = np.array([0.0, 0.0, 0.3]) + stamps[:, None] * np.array([0.4, 0.2, 0.0])
    return stamps, truth, truth + rng.normal(0, 0.01, truth.shape)


def test_single_outlier_is_gated_out():
    stamps, truth, zs = smooth_trajectory()
    config = MotionConfig(accel_std=0.1)
    outlier = zs.copy()
    outlier[30] += [1.0, 0.0, 0.0]
    f_clean, clean = run_filter(stamps, zs, 0.01, config)
    f = MotionFilter(config)
    steps = []
    for k, (t, z) in enumerate(zip(stamps, outlier, strict=True)):
        if k == 30:
            predicted, _, _ = f.predict(t)
        steps.append(f.update(t, z, 0.01))
    assert [k for k, s in enumerate(steps) if not s.accepted] == [30]
    assert not any(s.restarted for s in steps[1:]) and steps[-1].segment == 0
    assert steps[30].distance2 > 100 * f.gate
    np.testing.assert_array_equal(steps[30].position, predicted)  # a gated step is the prediction

    # Gating it is exactly dropping the frame (exact discretisation: predicting 0.1 + 0.1 s = 0.2 s at once).
    f_drop, dropped = run_filter(np.delete(stamps, 30), np.delete(zs, 30, axis=0), 0.01, config)
    np.testing.assert_allclose(positions(steps[31:]), positions(dropped[30:]), rtol=0, atol=1e-12)
    # ... which costs at most a measurement's worth (1 cm noise; measured 4.6 mm) against the clean run.
    assert np.linalg.norm(positions(steps) - positions(clean), axis=1).max() < 0.01
    smoothed = f.smooth()
    assert not smoothed[30].accepted  # the gated step keeps its flag and gets a smoothed state
    # Measured: 1.9 mm at most between the smoothed trajectories with and without the outlier.
    assert np.linalg.norm(positions(smoothed) - positions(f_clean.smooth()), axis=1).max() < 0.004
    assert np.linalg.norm(smoothed[30].position - truth[30]) < 0.01


def test_real_jump_restarts_after_max_rejects():
    stamps = np.arange(40) * 0.1
    rng = np.random.default_rng(5)
    truth = np.zeros((40, 3))
    truth[20:] = [2.0, 0.0, 0.0]  # teleports at step 20 and stays
    zs = truth + rng.normal(0, 0.01, truth.shape)
    f, steps = run_filter(stamps, zs, 0.01)
    flags = [(s.accepted, s.restarted, s.segment) for s in steps]
    assert flags[:20] == [(True, k == 0, 0) for k in range(20)]
    assert flags[20:25] == [(False, False, 0)] * 5  # max_rejects = 5 gated out
    assert flags[25] == (True, True, 1)  # the next one restarts on itself
    assert flags[26:] == [(True, False, 1)] * 14
    np.testing.assert_array_equal(steps[25].position, zs[25])
    np.testing.assert_array_equal(steps[25].velocity, 0.0)
    assert np.linalg.norm(steps[-1].position - truth[-1]) < 0.02

    # The smoother does not pull segment 0 towards the jump: its gated steps are mere predictions, so segment 0
    # smooths exactly as if the filter had stopped at step 19.
    smoothed = f.smooth()
    f_before, _ = run_filter(stamps[:20], zs[:20], 0.01)
    np.testing.assert_allclose(positions(smoothed[:20]), positions(f_before.smooth()), rtol=0, atol=1e-12)
    last = smoothed[19]
    extrapolated = last.position + (stamps[20:25, None] - last.stamp) * last.velocity
    np.testing.assert_allclose(positions(smoothed[20:25]), extrapolated, rtol=0, atol=1e-12)
    assert np.linalg.norm(positions(smoothed[25:]) - truth[25:], axis=1).max() < 0.03  # noise: 0.017 (3-D)

    # max_rejects = 0: the first gate failure restarts.
    _, steps0 = run_filter(stamps, zs, 0.01, MotionConfig(max_rejects=0))
    assert (steps0[20].accepted, steps0[20].restarted, steps0[20].segment) == (True, True, 1)
    assert all(s.accepted for s in steps0)


# --- gaps and segments ---------------------------------------------------------------------------------------


def test_gap_starts_a_new_segment_and_the_smoother_does_not_mix():
    rng = np.random.default_rng(11)
    first = np.arange(11) * 0.1  # 0 .. 1.0 s
    second = 2.5 + np.arange(12) * 0.1  # 1.5 s gap > max_gap
    stamps = np.concatenate([first, second])
    truth = np.array([0.0, 1.0, 0.2]) + stamps[:, None] * np.array([0.5, 0.0, 0.0])
    truth[11:] += [0.0, 0.8, 0.0]  # carried elsewhere during the gap
    zs = truth + rng.normal(0, 0.02, truth.shape)
    f, steps = run_filter(stamps, zs, 0.02)
    assert [s.segment for s in steps] == [0] * 11 + [1] * 12
    assert [s.restarted for s in steps] == [True] + [False] * 10 + [True] + [False] * 11
    assert all(s.accepted for s in steps)

    smoothed = f.smooth()
    f0, _ = run_filter(first, zs[:11], 0.02)
    f1, _ = run_filter(second, zs[11:], 0.02)
    for part, alone in [(smoothed[:11], f0.smooth()), (smoothed[11:], f1.smooth())]:
        np.testing.assert_allclose(positions(part), positions(alone), rtol=0, atol=1e-12)
        np.testing.assert_allclose([s.covariance for s in part], [s.covariance for s in alone], rtol=0, atol=1e-12)

    # A gap of exactly max_gap is no gap; gated-out steps do not count as measurements for it.
    _, edge = run_filter([0.0, 1.0], [[0, 0, 0], [0.01, 0, 0]], 0.01, MotionConfig(max_gap=1.0))
    assert [s.segment for s in edge] == [0, 0]
    _, gated = run_filter([0.0, 0.1, 0.6, 1.2], [[0, 0, 0], [0, 0, 0], [3, 0, 0], [0, 0, 0]], 0.01,
                          MotionConfig(max_gap=1.0))
    assert [(s.accepted, s.segment) for s in gated] == [(True, 0), (True, 0), (False, 0), (True, 1)]


# --- property: smoothing only shrinks the covariance ---------------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.one_of(st.just(0.0), st.floats(0.01, 0.3), st.floats(1.01, 2.0)),  # equal stamps, frames, gaps
            st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
            st.floats(0.005, 0.5),
        ),
        min_size=1,
        max_size=10,
    ),
    st.floats(0.05, 3.0),
)
def test_smoothed_covariances_are_psd_and_not_larger(sequence, accel_std):
    f = MotionFilter(MotionConfig(accel_std=accel_std))
    t = 0.0
    for dt, z, std in sequence:
        t += dt
        f.update(t, z, std)
    forward, smoothed = f.history, f.smooth()
    assert [s.stamp for s in smoothed] == [s.stamp for s in forward]
    for fs, ss in zip(forward, smoothed, strict=True):
        P = ss.covariance
        np.testing.assert_array_equal(P, P.T)
        scale = np.trace(fs.covariance)
        assert np.linalg.eigvalsh(P).min() >= -1e-12 * scale
        assert np.trace(P) <= scale * (1 + 1e-9)
        # Loewner order, not just the trace: forward - smoothed is PSD.
        assert np.linalg.eigvalsh(fs.covariance - P).min() >= -1e-9 * scale


# --- yaw -----------------------------------------------------------------------------------------------------


def test_wrap_angle():
    np.testing.assert_allclose(wrap_angle([0.0, 3 * np.pi / 2, -3 * np.pi / 2, 7.0, -7.0]),
                               [0.0, -np.pi / 2, np.pi / 2, 7.0 - 2 * np.pi, -7.0 + 2 * np.pi], atol=1e-15)
    assert wrap_angle(np.pi) == np.pi  # (-pi, pi]: pi stays, -pi becomes pi
    assert wrap_angle(-np.pi) == np.pi


def test_yaw_wraps_through_pi_without_a_jump():
    rng = np.random.default_rng(2)
    stamps = np.arange(31) * 0.1
    truth = 2.5 + 1.0 * stamps  # through +pi at t = 0.64 s, ends at 5.5 rad (= -0.78)
    zs = wrap_angle(truth + rng.normal(0, 0.01, truth.shape))
    f = YawFilter(MotionConfig(yaw_accel_std=0.5))
    steps = [f.update(t, z, 0.01) for t, z in zip(stamps, zs, strict=True)]
    smoothed = f.smooth()
    for series in (steps, smoothed):
        yaws = np.array([s.yaw for s in series])
        assert np.all((yaws > -np.pi) & (yaws <= np.pi))
        assert np.abs(wrap_angle(yaws - truth)).max() < 0.03
        # No 2 pi jump: the output's steps are the truth's 0.1 rad (measured: 0.073 to 0.131), and wrapping
        # them back to a continuous heading is np.unwrap's job alone.
        np.testing.assert_allclose(wrap_angle(np.diff(yaws)), 0.1, atol=0.05)
        np.testing.assert_allclose(np.diff(np.unwrap(yaws)), 0.1, atol=0.05)
    rates = np.array([s.yaw_rate for s in steps])
    assert np.abs(rates[5:] - 1.0).max() < 0.3  # no spike at the wrap (measured: 0.18)
    assert np.abs(np.array([s.yaw_rate for s in smoothed]) - 1.0).max() < 0.25  # measured: 0.16
    assert all(s.measured for s in steps) and [s.segment for s in steps] == [0] * 31


def test_yaw_smoother_equals_batch_posterior():
    # Away from the wrap the yaw filter is the 1-D constant-velocity filter: same exactness check.
    rng = np.random.default_rng(4)
    stamps = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.2, 6))])
    zs = (0.3 + 0.5 * stamps + rng.normal(0, 0.05, stamps.shape))[:, None]
    stds = rng.uniform(0.03, 0.08, len(stamps))
    config = MotionConfig(yaw_accel_std=0.8, init_yaw_rate_std=0.6)
    f = YawFilter(config)
    for t, z, s in zip(stamps, zs, stds, strict=True):
        f.update(t, z[0], s)
    mean, cov = batch_posterior(stamps, zs, stds, [True] * len(stamps), 1, 0.8**2, 0.6**2)
    smoothed = f.smooth()
    np.testing.assert_allclose([[s.yaw, s.yaw_rate] for s in smoothed], mean, rtol=0, atol=1e-9)
    np.testing.assert_allclose([s.covariance for s in smoothed], cov, rtol=0, atol=1e-9)


def test_yaw_smoothing_reduces_noise():
    rng = np.random.default_rng(8)
    stamps = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.2, 150))])
    truth = 1.0 + 0.8 * np.sin(0.5 * stamps) + 0.6 * stamps  # turning, 1.8 turns: twice through +-pi
    noise = 0.05
    zs = wrap_angle(truth + rng.normal(0, noise, truth.shape))
    f = YawFilter(MotionConfig(yaw_accel_std=0.3))
    steps = [f.update(t, z, noise) for t, z in zip(stamps, zs, strict=True)]
    smoothed = f.smooth()

    def err(yaws):
        return float(np.sqrt(np.mean(wrap_angle(np.asarray(yaws) - truth) ** 2)))

    raw, forward, smooth = err(zs), err([s.yaw for s in steps]), err([s.yaw for s in smoothed])
    # Measured: raw 0.0520, forward 0.0341 (0.66 of raw), smoothed 0.0165 (0.48 of forward).
    assert raw == pytest.approx(noise, rel=0.15)
    assert forward < 0.75 * raw
    assert smooth < 0.6 * forward


def test_yaw_skip_steps_are_interpolated():
    rng = np.random.default_rng(6)
    measured_stamps = np.arange(16) * 0.2
    rate = 1.5
    f = YawFilter(MotionConfig(yaw_accel_std=0.2))
    with pytest.raises(RuntimeError):
        f.skip(0.0)
    for k, t in enumerate(measured_stamps):
        if k:
            mid = t - 0.1
            before = f.history[-1]
            step = f.skip(mid)
            # Forward: a skip is the prediction, yaw + rate dt, nothing measured.
            assert not step.measured and not step.restarted
            assert step.yaw == pytest.approx(wrap_angle(before.yaw + 0.1 * before.yaw_rate), abs=1e-12)
            assert step.covariance[0, 0] > before.covariance[0, 0]
        f.update(t, wrap_angle(2.8 + rate * t + rng.normal(0, 0.01)), 0.01)
    history, smoothed = f.history, f.smooth()
    assert len(smoothed) == 31 and [s.measured for s in smoothed] == [k % 2 == 0 for k in range(31)]
    stamps = np.array([s.stamp for s in smoothed])
    truth = 2.8 + rate * stamps  # through +pi at t = 0.23 s, and again through -pi/+pi at 4.4 rad later
    yaws = np.array([s.yaw for s in smoothed])
    skipped = ~np.array([s.measured for s in smoothed])
    assert np.abs(wrap_angle(yaws[skipped] - truth[skipped])).max() < 0.02  # measured: 0.012 (noise 0.01)
    # Interpolated: each skip lies between its smoothed neighbours (on the unwrapped heading) ...
    unwrapped = np.unwrap(yaws)
    idx = np.flatnonzero(skipped)
    assert np.all((unwrapped[idx - 1] < unwrapped[idx]) & (unwrapped[idx] < unwrapped[idx + 1]))
    np.testing.assert_allclose(unwrapped[idx], 0.5 * (unwrapped[idx - 1] + unwrapped[idx + 1]), atol=0.005)
    # ... and smoothing tightens what the forward prediction left open.
    for h, s in zip(history, smoothed, strict=True):
        if not h.measured:
            assert s.covariance[0, 0] < 0.5 * h.covariance[0, 0]


def test_yaw_gap_restarts_and_no_gate():
    f = YawFilter()
    f.update(0.0, 0.1, 0.01)
    f.update(0.1, 0.12, 0.01)
    jumped = f.update(0.2, 0.12 + np.pi / 2, 0.01)  # far outside any sensible gate: still used (no gate)
    assert jumped.measured and not jumped.restarted and jumped.segment == 0
    assert jumped.yaw > 1.0
    f.skip(0.5)
    after_gap = f.update(1.5, -3.0, 0.02)  # 1.3 s after the last measurement (skips do not count)
    assert after_gap.restarted and after_gap.segment == 1
    assert after_gap.yaw == pytest.approx(-3.0) and after_gap.yaw_rate == 0.0
    with pytest.raises(ValueError):
        f.skip(1.4)
    predicted_yaw, predicted_rate, cov = f.predict(1.6)
    assert predicted_yaw == pytest.approx(-3.0) and cov.shape == (2, 2)
    assert len(f.history) == 5
    smoothed = f.smooth()
    assert [s.segment for s in smoothed] == [0, 0, 0, 0, 1]
    assert smoothed[-1].yaw == pytest.approx(-3.0)


def test_chi2_quantile_matches_scipy():
    from scipy.stats import chi2

    from rptrack.tracking.motion import chi2_3dof_quantile

    for p in (1e-6, 0.01, 0.5, 0.9, 0.99, 0.999, 1 - 1e-9):
        assert chi2_3dof_quantile(p) == pytest.approx(chi2.ppf(p, 3), rel=1e-12)
    with pytest.raises(ValueError):
        chi2_3dof_quantile(1.0)


def test_the_yaw_filters_float_step_equals_the_generic_step():
    """The yaw filter's plain-float step (AngleCVFilter._update) against CVFilter's NumPy step on the same
    measurements: the same restarts and segments, states, covariances and smoothed yaws to rounding, through
    equal stamps, gaps past max_gap, skipped frames and wrap-arounds."""
    from rptrack.tracking import kalman

    rng = np.random.default_rng(3)
    for _ in range(50):
        fast, slow = YawFilter(MotionConfig()), YawFilter(MotionConfig())
        slow._kf._update = lambda *a, _f=slow._kf: kalman.CVFilter._update(_f, *a)
        t, yaw = 0.0, float(rng.uniform(-3, 3))
        for k in range(30):
            t += float(rng.choice([0.0, 0.1, 0.2, 1.5])) if k else 0.0
            yaw += float(rng.normal()) * 0.3
            std = float(rng.uniform(0.01, 0.5))
            a, b = fast.update(t, yaw, std), slow.update(t, yaw, std)
            assert (a.restarted, a.segment) == (b.restarted, b.segment)
            assert abs(kalman.wrap_angle(a.yaw - b.yaw)) < 1e-12 and abs(a.yaw_rate - b.yaw_rate) < 1e-12
            np.testing.assert_allclose(a.covariance, b.covariance, rtol=1e-12, atol=1e-15)
            if k % 7 == 3:
                t += 0.05
                fast.skip(t), slow.skip(t)
        for a, b in zip(fast.smooth(), slow.smooth(), strict=True):
            assert abs(kalman.wrap_angle(a.yaw - b.yaw)) < 1e-12
    with pytest.raises(ValueError, match="std"):
        fast.update(t + 1, 0.0, -1.0)
    with pytest.raises(ValueError, match="finite"):
        fast.update(t + 1, float("nan"), 0.1)
