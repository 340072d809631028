"""Where the paper profile follows the reference code's background model and region growing, and where the
default profile departs from them (issue 15, items 5 and 6).

The reference (RP_Tracking's background_removal.cpp and region_growing.h) differs from a literal reading
of the paper's Algorithm 1 in its matching order, and its region growing stops early; each case is small
enough to work out by hand.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rptrack import TrackerConfig, _core
from rptrack.pipeline.background import BackgroundRemoval
from rptrack.pipeline.clusters import ClusterDetection

F32 = np.float32


def background(profile: str, **over) -> BackgroundRemoval:
    cfg = TrackerConfig(profile=profile).background
    return BackgroundRemoval(cfg.model_copy(update=over) if over else cfg)


def thetas(bg: BackgroundRemoval) -> dict[float, float]:
    """θ of each background point, keyed by its x (the cases below lie on the x axis)."""
    x = bg.model.points()[:, 0].astype(np.float64).round(3)
    return dict(zip(x.tolist(), bg.model.probabilities().tolist(), strict=True))


def test_profiles_pick_their_rules():
    paper, default = TrackerConfig(profile="paper"), TrackerConfig(profile="default")
    assert paper.background.matching == "reference" and paper.clusters.validity == "early_stop"
    # The default profile keeps Algorithm 1's literal matching (measured as good; see config.PROFILES) and
    # judges whole components.
    assert default.background.matching == "nearest" and default.clusters.validity == "component"


# ----------------------------------------------------------------------------------------------------------
# Background: the model at the frame's start first
# ----------------------------------------------------------------------------------------------------------


def test_reference_takes_the_old_point_although_a_new_one_is_nearer():
    # corr_dist 0.2, fade in 0.2/s, fade out 0.1/s, θ0 0.6. Frame 1: one background point at x=0.
    # Frame 2, Δt = 0.1 s: x=0.35 is 0.35 from it: a new point, θ = 0.2*0.1 = 0.02, foreground.
    # x=0.18 is 0.18 from the old point and 0.17 from the new one.
    bg = background("default", matching="reference")
    bg.process(np.zeros((1, 3), F32), 0.0)
    fg = bg.process(np.array([[0.35, 0, 0], [0.18, 0, 0]], F32), 0.1)
    # Reference: the old point is within corr_dist, so it is taken: θ 0.6 > 0.5, background; it gains
    # 0.02 (0.62); the new point gets no update in its own frame (0.02).
    assert fg.tolist() == [True, False]
    assert thetas(bg) == pytest.approx({0.0: 0.62, 0.35: 0.02}, abs=1e-6)
    # Algorithm 1 read literally: the nearer new point wins (foreground, it gains 0.02 -> 0.04) and the old
    # point, unused, loses 0.01 (0.59).
    bg = background("default", matching="nearest")
    bg.process(np.zeros((1, 3), F32), 0.0)
    fg = bg.process(np.array([[0.35, 0, 0], [0.18, 0, 0]], F32), 0.1)
    assert fg.tolist() == [True, True]
    assert thetas(bg) == pytest.approx({0.0: 0.59, 0.35: 0.04}, abs=1e-6)


def test_reference_new_points_of_a_frame_cover_later_ones_without_being_updated():
    # Frame 2 (Δt 0.5): 3.0 is new (θ = 0.1); 3.1 finds only it: foreground, adds nothing, and the new
    # point neither gains (matched) nor loses (unmatched) at the end of the frame. 5.0 is new too.
    bg = background("paper")
    bg.process(np.array([[0.05, 0.05, 0.05]], F32), 0.0)
    fg = bg.process(np.array([[3.0, 0, 0], [3.1, 0, 0], [0.06, 0.05, 0.05], [5.0, 0, 0]], F32), 0.5)
    assert fg.tolist() == [True, True, False, True]
    assert thetas(bg) == pytest.approx({0.05: 0.7, 3.0: 0.1, 5.0: 0.1}, abs=1e-6)
    # Frame 3 (Δt 0.5): now 3.0 is part of the model at the frame's start: 3.1 matches it (θ 0.1 <= 0.5,
    # foreground) and it gains 0.1; 5.0 is unseen and loses 0.05.
    fg = bg.process(np.array([[3.1, 0, 0]], F32), 1.0)
    assert fg.tolist() == [True]
    assert thetas(bg) == pytest.approx({0.05: 0.65, 3.0: 0.2, 5.0: 0.05}, abs=1e-6)


def test_reference_matches_the_first_frame_against_its_own_voxels():
    # Nine returns at a voxel's corner and one at its far corner: the voxel's centroid (0.028 on each axis)
    # is 0.28 from the far return, which the reference adds as a point of its own (θ0) and passes on as
    # foreground; the literal reading calls the whole first frame background.
    cloud = np.array([[0.01, 0.01, 0.01]] * 9 + [[0.19, 0.19, 0.19]], F32)
    ref = background("paper")
    assert ref.process(cloud, 0.0).tolist() == [False] * 9 + [True]
    assert len(ref) == 2 and np.all(ref.model.probabilities() == F32(0.6))
    nearest = background("paper", matching="nearest")
    assert not nearest.process(cloud, 0.0).any() and len(nearest) == 1


# ----------------------------------------------------------------------------------------------------------
# Region growing: early stop against the whole component
# ----------------------------------------------------------------------------------------------------------

VOXEL = 0.05


def robot_touching_a_panel():
    """A 50 x 30 x 30 cm foreground body (360 voxels) with a 4-voxel arm whose tip touches a 35 x 35 cm
    background panel (49 voxels): 364 of 413 voxels, 88%, are foreground. Voxel centres, half a voxel off
    the grid so that each lands in a voxel of its own."""
    def block(xs, ys, zs):
        return (np.array([[i, j, k] for i in xs for j in ys for k in zs], float) + 0.5) * VOXEL

    robot = np.vstack([block(range(10), range(6), range(6)), block(range(10, 14), [3], [3])])
    panel = block([14], range(7), range(7))
    return robot, panel


def clusters_config(profile: str, **over):
    """The profile's cluster section, growing over the six face neighbours of a voxel (radius 6 cm instead
    of 20) so that the counts below can be followed by hand."""
    return TrackerConfig(profile=profile).clusters.model_copy(update={"radius": 0.06, **over})


def detect(profile: str, tip_first: bool):
    robot, panel = robot_touching_a_panel()
    if tip_first:  # the arm's tip, next to the panel, comes first in the scan and seeds the growing
        robot = np.roll(robot, 1, axis=0)
    points = np.vstack([robot, panel]).astype(F32)
    fg = np.r_[np.ones(len(robot), bool), np.zeros(len(panel), bool)]
    det = ClusterDetection(clusters_config(profile))
    clusters = det.process(points, fg, 0.0)
    return clusters, det.last


def test_early_stop_makes_validity_depend_on_the_seed():
    clusters, _ = detect("paper", tip_first=False)
    assert [c.n_points for c in clusters] == [413]
    # Seeded at the tip: 3 foreground voxels of the first 8 grown (the arm, then the panel) is below
    # half: invalid, growing stops, and those voxels stay taken; the body becomes a cluster of its own.
    clusters, last = detect("paper", tip_first=True)
    assert len(last.valid) == 2 and not last.valid[0] and np.count_nonzero(last.labels == 0) == 8
    assert [c.n_points for c in clusters] == [361]


@pytest.mark.parametrize("tip_first", [False, True])
def test_default_profile_judges_the_whole_component(tip_first):
    clusters, last = detect("default", tip_first)
    assert last.valid.tolist() == [True] and [c.n_points for c in clusters] == [413]
    assert np.all(last.labels == 0)


def test_whole_component_below_the_share_is_invalid_for_any_seed():
    # A panel of 160 background voxels: 364 / 524 = 69% with min_fg_share 0.75 is invalid whatever the seed.
    # (Growing would find that before 524 voxels, rust/cluster_tests.rs; with most of the cloud foreground
    # the cluster kernel takes the connected components instead, the whole component then.)
    robot, _ = robot_touching_a_panel()
    panel = (np.array([[14, j, k] for j in range(-4, 12) for k in range(10)], float) + 0.5) * VOXEL
    cfg = clusters_config("default", min_fg_share=0.75)
    for shift in (0, 1, 200):
        points = np.vstack([np.roll(robot, shift, axis=0), panel]).astype(F32)
        fg = np.r_[np.ones(len(robot), bool), np.zeros(len(panel), bool)]
        det = ClusterDetection(cfg)
        assert det.process(points, fg, 0.0) == []
        assert not det.last.valid.any() and 0 < np.count_nonzero(det.last.labels >= 0) <= 524


def components(points, radius):
    """Connected components of points closer than ``radius`` (inclusive), by breadth-first search on the
    full distance matrix: a component label per point."""
    d = points[:, None, :] - points[None, :, :]
    adj = ((d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]) <= F32(radius) * F32(radius)
    comp = np.full(len(points), -1)
    for s in range(len(points)):
        if comp[s] >= 0:
            continue
        comp[s], frontier = s, [s]
        while frontier:
            nxt = np.flatnonzero(adj[frontier].any(axis=0) & (comp < 0))
            comp[nxt] = s
            frontier = list(nxt)
    return comp


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), share=st.sampled_from([0.0, 0.3, 0.5, 0.8, 1.0]))
def test_component_rule_validity_is_the_components_share_for_any_order(seed, share):
    rng = np.random.default_rng(seed)
    blobs = [rng.uniform(0, 3, 3) + rng.uniform(0, 0.4, (int(rng.integers(5, 40)), 3)) for _ in range(6)]
    points = np.vstack(blobs).astype(F32)
    fg = rng.random(len(points)) < np.repeat(rng.uniform(0, 1, 6), [len(b) for b in blobs])
    comp = components(points, 0.1)
    n_fg, n_all = (np.bincount(comp, weights=w, minlength=len(points)) for w in (fg, np.ones(len(points))))
    want = (n_fg[comp] > 0) & (F32(n_fg[comp]) >= F32(share) * F32(n_all[comp]))
    for order in (np.arange(len(points)), rng.permutation(len(points))):
        labels, valid, cl_fg, cl_all = _core.grow_clusters(points[order], fg[order], 0.1, share, validity="component")
        got = np.zeros(len(points), bool)
        got[order] = (labels >= 0) & valid[np.maximum(labels, 0)]
        np.testing.assert_array_equal(got, want)
        for k in np.flatnonzero(valid):  # a valid cluster is its whole component
            members = order[labels == k]
            assert len(np.unique(comp[members])) == 1 and len(members) == n_all[comp[members[0]]]
            assert (cl_fg[k], cl_all[k]) == (n_fg[comp[members[0]]], len(members))
