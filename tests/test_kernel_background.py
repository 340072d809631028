"""The background model (Algorithm 1, Equation 1) against a slow reference.

The references (tests/kernel_refs.py) reproduce the kernels' float32 arithmetic where a decision depends on it,
so results are compared exactly, not only approximately.
"""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from kernel_refs import F32, SEEDS, SETTINGS, d2_to, f32, make_cloud, ref_voxel
from rptrack import _core

# ----------------------------------------------------------------------------------------------------------
# Background model (Algorithm 1, Equation 1)
# ----------------------------------------------------------------------------------------------------------


class RefBackground:
    """Algorithm 1 / Equation 1 with the semantics at the top of rust/background.rs, in plain NumPy, point by
    point: ``matching="reference"`` as the reference code's loop, ``"nearest"`` as Algorithm 1 reads."""

    def __init__(self, corr_dist, threshold, fade_in, fade_out, initial_probability, matching):
        self.corr_dist = F32(corr_dist)
        self.threshold = F32(threshold)
        self.fade_in = F32(fade_in)
        self.fade_out = F32(fade_out)
        self.initial = F32(initial_probability)
        self.reference = matching == "reference"
        self.points = np.zeros((0, 3), F32)
        self.prob = np.zeros(0, F32)
        self.last = None

    def process(self, cloud, stamp):
        cloud = f32(cloud)
        first = self.last is None or stamp < self.last
        if first:
            self.points, _ = ref_voxel(cloud, float(self.corr_dist))
            self.prob = np.full(len(self.points), self.initial, F32)
            self.last = stamp
            if not self.reference:
                return np.zeros(len(cloud), bool)
        dt = F32(stamp - self.last)
        r2 = self.corr_dist * self.corr_dist
        gain = self.fade_in * dt
        loss = self.fade_out * dt
        new_theta = self.initial if first else gain if self.reference else min(gain, F32(1.0))
        m0 = len(self.points)
        pts = np.concatenate([self.points, np.zeros((len(cloud), 3), F32)])
        prob = np.concatenate([self.prob, np.zeros(len(cloud), F32)])
        used = np.zeros(m0 + len(cloud), bool)
        m = m0
        fg = np.zeros(len(cloud), bool)
        for k, q in enumerate(cloud):
            best = -1
            # The reference looks at the old model first and takes what it finds there.
            n_look = m0 if self.reference else m
            if n_look:
                d2 = d2_to(q, pts[:n_look])
                ok = np.flatnonzero(d2 <= r2)
                if ok.size:
                    best = ok[np.argmin(d2[ok])]  # lowest index (insertion order) among equal distances
            if best >= 0:
                used[best] = True
                fg[k] = prob[best] <= self.threshold
                continue
            fg[k] = True
            if self.reference and m > m0 and np.any(d2_to(q, pts[m0:m]) <= r2):
                continue  # covered by a point added in this frame
            pts[m] = q
            prob[m] = new_theta
            m += 1
        pts, prob, used = pts[:m], prob[:m], used[:m]
        th = np.where(used, np.minimum(prob + gain, F32(1.0)), np.maximum(prob - loss, F32(0.0))).astype(F32)
        if self.reference:
            th[m0:] = prob[m0:]  # no Eq. 1 for the points added in this frame
        keep = th > 0
        self.points, self.prob = pts[keep], th[keep]
        self.last = stamp
        return fg


def scene_frame(rng, base, corr_dist, jitter, drop, n_new):
    keep = rng.random(len(base)) >= drop
    p = base[keep] + rng.normal(0.0, jitter * corr_dist, (int(keep.sum()), 3))
    new = rng.uniform(-0.5, 2.5, (n_new, 3))
    p = np.concatenate([p, new])
    return f32(p[rng.permutation(len(p))])


@SETTINGS
@given(
    seed=SEEDS,
    corr_dist=st.sampled_from([0.1, 0.2, 0.25]) | st.floats(0.05, 0.4),
    threshold=st.floats(0.0, 1.0),
    fade_in=st.sampled_from([0.0, 0.1, 0.2]) | st.floats(0.0, 1.0),
    fade_out=st.sampled_from([0.0, 0.1, 0.2]) | st.floats(0.0, 1.0),
    initial=st.sampled_from([0.6, 0.3]) | st.floats(0.01, 1.0),
    t0=st.floats(-10.0, 10.0),
    steps=st.lists(
        st.tuples(
            st.sampled_from([0.0, 0.1, 0.5, 1.0, 1.5, 3.0, 6.0, -0.5, -3.0]) | st.floats(-2.0, 6.0),
            st.floats(0.0, 1.0),  # jitter, in corr_dist
            st.floats(0.0, 0.6),  # share of the scene dropped
            st.integers(0, 30),  # new random points
        ),
        min_size=1,
        max_size=6,
    ),
    n_base=st.integers(0, 150),
    matching=st.sampled_from(["reference", "nearest"]),
)
def test_background_model_matches_reference(seed, corr_dist, threshold, fade_in, fade_out, initial, t0, steps, n_base,
                                            matching):
    rng = np.random.default_rng(seed)
    base = make_cloud(rng, n_base, "blobs", corr_dist) + F32(1.0)
    model = _core.BackgroundModel(corr_dist, threshold, fade_in, fade_out, initial, matching)
    ref = RefBackground(corr_dist, threshold, fade_in, fade_out, initial, matching)
    assert len(model) == 0 and model.last_stamp is None
    stamp = t0
    frames = [(stamp, scene_frame(rng, base, corr_dist, 0.2, 0.0, 0))]
    for dt, jitter, drop, n_new in steps:
        stamp = stamp + dt
        frames.append((stamp, scene_frame(rng, base, corr_dist, jitter, drop, n_new)))
    for stamp, cloud in frames:
        fg = model.process(cloud, stamp)
        want = ref.process(cloud, stamp)
        assert fg.dtype == bool and fg.shape == (len(cloud),)
        np.testing.assert_array_equal(fg, want)
        got_p, got_t = model.points(), model.probabilities()
        assert got_t.dtype == np.float32 and len(model) == len(ref.points)
        # Same stored points and probabilities, compared as sorted sets ...
        g = np.column_stack([got_p, got_t]).astype(np.float64)
        w = np.column_stack([ref.points, ref.prob]).astype(np.float64)
        np.testing.assert_allclose(np.unique(g, axis=0), np.unique(w, axis=0), rtol=0, atol=1e-5)
        # ... and even in the same (insertion) order.
        np.testing.assert_allclose(got_p, ref.points, rtol=0, atol=1e-6)
        np.testing.assert_allclose(got_t, ref.prob, rtol=0, atol=1e-6)
        # The reference code keeps a new point's fade_in·Δt as it is, above 1 after a long gap.
        assert np.all(got_t > 0) and (matching == "reference" or np.all(got_t <= 1))
        assert model.last_stamp == stamp


def test_background_model_hand_cases():
    m = _core.BackgroundModel(corr_dist=0.2, threshold=0.5, fade_in=0.2, fade_out=0.1, initial_probability=0.6,
                              matching="nearest")
    fg = m.process(f32([[0.05, 0.05, 0.05], [1.05, 0.05, 0.05]]), 0.0)
    assert not fg.any() and len(m) == 2
    # Matched (0.6 > 0.5: background), a new far point (foreground), a later point matching that new one.
    fg = m.process(f32([[0.06, 0.05, 0.05], [3.0, 0.0, 0.0], [3.1, 0.0, 0.0]]), 0.5)
    np.testing.assert_array_equal(fg, [False, True, True])
    order = np.argsort(m.points()[:, 0])
    np.testing.assert_allclose(m.points()[order, 0], [0.05, 1.05, 3.0], atol=1e-6)
    np.testing.assert_allclose(m.probabilities()[order], [0.7, 0.55, 0.2], atol=1e-6)
    # Faded to exactly 0: removed.  0.55 - 0.1*5.5 = 0, 0.7 - 0.55 = 0.15, 0.2 - 0.55 < 0.
    m.process(np.zeros((0, 3), F32), 6.0)
    assert len(m) == 1 and m.probabilities()[0] == pytest.approx(0.15, abs=1e-6)
    # Stamps going backwards reset the model from that frame, without foreground.
    fg = m.process(f32([[5, 5, 5], [5.01, 5, 5], [7, 7, 7]]), 1.0)
    assert not fg.any() and len(m) == 2 and m.last_stamp == 1.0
    m.reset()
    assert len(m) == 0 and m.last_stamp is None
    assert not m.process(f32([[0, 0, 0]]), 10.0).any()


def test_background_nearest_tie_goes_to_the_first_inserted_point():
    m = _core.BackgroundModel(corr_dist=0.5, threshold=0.5, fade_in=0.2, fade_out=0.1, initial_probability=0.4)
    m.process(f32([[0.125, 0.125, 0.125], [0.625, 0.125, 0.125]]), 0.0)  # two voxels, θ = 0.4 each
    # Exactly equidistant (0.25) from both stored points: the first stored one is used (gains), the other
    # loses.
    fg = m.process(f32([[0.375, 0.125, 0.125]]), 1.0)
    assert fg.tolist() == [True]
    np.testing.assert_allclose(m.probabilities(), [0.6, 0.3], atol=1e-6)
