"""The fleet tracks' per-axis centre filter against the six-state position filter it stands in for."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rptrack.tracking import motion
from rptrack.tracking.centre_filter import CentreFilter
from rptrack.tracking.kalman import chi2_3dof_quantile

ACCEL, STD, REJECTS, GAP = 1.0, 0.04, 2, 1.0


def _pair():
    cfg = motion.MotionConfig(accel_std=ACCEL, base_std=STD, max_rejects=REJECTS, max_gap=GAP)
    return (motion.MotionFilter(cfg, keep_history=False),
            CentreFilter(ACCEL, STD, chi2_3dof_quantile(cfg.gate_probability), REJECTS, GAP, cfg.init_velocity_std))


steps = st.lists(st.tuples(st.sampled_from([0.0, 0.1, 0.2, 0.2, 0.5, 1.5]),
                           st.tuples(*[st.floats(-3, 3) for _ in range(3)]),
                           st.booleans()), min_size=1, max_size=30)


@settings(max_examples=200, deadline=None)
@given(steps)
def test_same_decisions_and_states_as_the_position_filter(seq):
    """Accepted, rejected and restarted alike; the same prediction and covariance to rounding, whatever the
    intervals (equal stamps, gaps past max_gap) and jumps (gated, then restarts after max_rejects)."""
    full, axes = _pair()
    t, p = 0.0, np.zeros(3)
    for k, (dt, jump, far) in enumerate(seq):
        t += dt if k else 0.0
        p = p + 0.05 * np.asarray(jump) + (np.asarray(jump) if far else 0.0)
        step = full.update(t, p, STD)
        assert axes.update(t, p) == step.accepted
        a, _v, cov = full.predict(t + 0.2)
        b, c = axes.predict(t + 0.2)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)
        np.testing.assert_allclose(c, cov[:3, :3], rtol=0, atol=1e-12)


def test_one_step_by_hand():
    """Start at z0 (variance r, velocity variance 1), predict 0.5 s, update with z1 on x: the textbook values."""
    f = CentreFilter(accel_std=2.0, std=0.1, gate=1e9, max_rejects=0, max_gap=10.0, init_velocity_std=1.0)
    f.update(0.0, (0.0, 0.0, 0.0))
    dt, q, r = 0.5, 4.0, 0.01
    pp = r + dt * dt * 1.0 + q * dt**3 / 3  # F P F^T + Q
    pv = dt * 1.0 + q * dt**2 / 2
    pos, cov = f.predict(dt)
    assert cov[0, 0] == pytest.approx(pp) and cov[0, 1] == 0.0
    f.update(dt, (1.0, 0.0, 0.0))
    k0, k1 = pp / (pp + r), pv / (pp + r)
    pos, cov = f.predict(dt)
    assert pos[0] == pytest.approx(k0 * 1.0) and pos[1] == 0.0
    assert cov[0, 0] == pytest.approx((1 - k0) * pp)  # the Joseph form equals (I - KH) P at the optimal gain
    pos2, _ = f.predict(dt + 1.0)
    assert pos2[0] == pytest.approx(k0 + k1 * 1.0)  # the velocity the update gave, one second on


def test_gate_rejects_then_restarts():
    f = CentreFilter(1.0, 0.04, gate=16.3, max_rejects=2, max_gap=1.0, init_velocity_std=1.0)
    assert f.update(0.0, (0, 0, 0)) and f.update(0.2, (0, 0, 0))
    assert not f.update(0.4, (5, 0, 0)) and not f.update(0.6, (5, 0, 0))
    assert f.update(0.8, (5, 0, 0))  # the third in a row: a restart on it
    assert f.predict(0.8)[0][0] == 5.0
    assert f.update(2.5, (9, 9, 9))  # past max_gap: a restart whatever the distance
    with pytest.raises(ValueError, match="non-decreasing"):
        f.update(2.0, (0, 0, 0))
    with pytest.raises(ValueError, match="finite"):
        f.update(3.0, (np.nan, 0, 0))
