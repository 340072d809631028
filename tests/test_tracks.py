"""Continuous clusters, Algorithm 2 with displacement, validation, robot selection and re-find."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rptrack.config import TrackingConfig
from rptrack.tracking.errors import continuous_error, static_error
from rptrack.tracking.tracks import Track, TrackManager
from rptrack.types import Cluster, RobotModel

CUBE = (0.3, 0.3, 0.3)
CUBE_MODEL = RobotModel("cube", *CUBE)
TURTLEBOT = RobotModel("turtlebot", 0.36, 0.354, 0.354)
TELLO = RobotModel("tello", 0.176, 0.17, 0.043)
# Validation frames: exact binary stamps, so stamp - first_seen >= 2.0 is exact.
STAMPS = [0.0, 0.5, 1.0, 1.5, 2.0]


def C(x, y=0.0, z=0.0, dims=CUBE, n=50):
    center = np.array([x, y, z], dtype=float)
    return Cluster(center=center, dims=np.array(dims, dtype=float), yaw=0.0, n_points=n)


def by_x(manager):
    return {round(float(t.center[0]), 6): t for t in manager.tracks}


def test_errors_used_in_the_scenarios():
    # Same dims: E = 3 * d / 7, so clusters join a track closer than 7/6 m (max 0.5).
    assert continuous_error(CUBE, [0.3, 0, 0], CUBE, [0, 0, 0]) == pytest.approx(3 * 0.3 / 7)
    assert continuous_error(CUBE, [2.0, 0, 0], CUBE, [0, 0, 0]) > TrackingConfig().max_continuous_error


# --- Algorithm 2 -----------------------------------------------------------------------------------------


def _two_tracks(x2):
    m = TrackManager(TrackingConfig())
    m.update([C(0.0), C(x2)], 0.0, [])
    t = by_x(m)
    return m, t[0.0], t[x2]


@pytest.mark.parametrize("reverse", [False, True])
def test_displacement_moves_worse_cluster_to_second_track(reverse):
    m, t1, t2 = _two_tracks(1.0)
    c_bad = C(0.3)  # errors: T1 3*0.3/7 = 0.129, T2 3*0.7/7 = 0.3
    c_good = C(0.05)  # errors: T1 3*0.05/7 = 0.021, T2 3*0.95/7 = 0.407
    frame = [c_bad, c_good]
    if reverse:
        frame.reverse()
    m.update(frame, 0.1, [])
    assert t1.assigned is c_good
    assert t1.assigned_error == pytest.approx(3 * 0.05 / 7)
    assert t2.assigned is c_bad  # displaced from T1, continued to T2
    assert t2.assigned_error == pytest.approx(3 * 0.7 / 7)
    assert len(m.tracks) == 2
    np.testing.assert_allclose(t1.center, [0.05, 0, 0])
    np.testing.assert_allclose(t2.center, [0.3, 0, 0])


@pytest.mark.parametrize("reverse", [False, True])
def test_displaced_cluster_without_another_track_starts_one(reverse):
    m, t1, t2 = _two_tracks(2.0)
    c_bad, c_good = C(0.3), C(0.05)  # c_bad vs T2: 3*1.7/7 = 0.73 > 0.5
    frame = [c_bad, c_good] if not reverse else [c_good, c_bad]
    m.update(frame, 0.1, [])
    assert t1.assigned is c_good
    assert not t2.updated
    new = [t for t in m.tracks if t.first_seen == 0.1]
    assert len(new) == 1 and new[0].cluster is c_bad and new[0].id == 2
    assert len(m.tracks) == 3


def test_naive_first_come_would_differ():
    # Guard that the scenario above discriminates: first-come would give T1 to c_bad and c_good to T2.
    assert continuous_error(CUBE, [0.05, 0, 0], CUBE, [1.0, 0, 0]) < TrackingConfig().max_continuous_error


def test_displacement_cascade_is_order_independent():
    # Three tracks on a line; each cluster prefers the track to its left over the one to its right,
    # and the chain of displacements must settle at the same matching for every input order.
    xs = [0.0, 0.6, 1.2]
    frame = [C(0.1), C(0.25), C(0.7), C(0.95)]
    results = []
    for perm in itertools.permutations(range(len(frame))):
        m = TrackManager(TrackingConfig())
        m.update([C(x) for x in xs], 0.0, [])
        m.update([frame[i] for i in perm], 0.5, [])
        results.append(sorted((t.id, tuple(t.center)) for t in m.tracks))
    assert all(r == results[0] for r in results)
    # Expected (cluster-optimal stable matching): 0.1 -> T0, 0.7 -> T1, 0.95 -> T2 (0.25 -> T1 loses
    # to 0.7 (0.043 vs 0.15), 0.25 -> T2 loses to 0.95), so 0.25 starts track 3.
    expected = [(0, (0.1, 0.0, 0.0)), (1, (0.7, 0.0, 0.0)), (2, (0.95, 0.0, 0.0)), (3, (0.25, 0.0, 0.0))]
    assert results[0] == expected


def test_cluster_beyond_max_error_starts_new_track():
    m = TrackManager(TrackingConfig())
    m.update([C(0.0)], 0.0, [])
    m.update([C(3.0)], 0.5, [])
    assert sorted(t.id for t in m.tracks) == [0, 1]
    assert not by_x(m)[0.0].updated


def test_shape_change_is_an_error_too():
    # Same centre, very different box: volume/aspect errors keep it from joining.
    m = TrackManager(TrackingConfig())
    m.update([C(0.0)], 0.0, [])
    m.update([C(0.0, dims=(1.5, 1.0, 0.6))], 0.5, [])
    assert len(m.tracks) == 2


def test_track_history_and_state_follow_assignments():
    cfg = TrackingConfig(model_error_history=3)
    m = TrackManager(cfg)
    for i, stamp in enumerate(STAMPS):
        m.update([C(0.1 * i, dims=(0.3 + 0.01 * i, 0.3, 0.3))], stamp, [])
    (t,) = m.tracks
    assert t.id == 0 and t.first_seen == 0.0 and t.last_update == 2.0
    assert len(t.dims_history) == 3  # maxlen
    np.testing.assert_allclose(np.stack(t.dims_history)[:, 0], [0.32, 0.33, 0.34])
    np.testing.assert_allclose(t.center, [0.4, 0, 0])
    expected = np.mean([static_error(d, TURTLEBOT.dims) for d in t.dims_history])
    assert t.mean_model_error(TURTLEBOT) == pytest.approx(expected)


@pytest.mark.parametrize("weighted", [False, True])
def test_the_mean_model_error_weighs_clusters_by_their_points_where_asked(weighted):
    """Two whole views of 60 points and two scan lines of 10 (point_weighted_error): the weighted mean is
    (60 e1 + 60 e2 + 10 e3 + 10 e4) / 140, the plain one the reference's mean of the four."""
    views = [((0.36, 0.35, 0.35), 60), ((0.35, 0.35, 0.34), 60), ((0.36, 0.05, 0.02), 10), ((0.30, 0.04, 0.03), 10)]
    t = Track.start(0, C(0.0, dims=views[0][0], n=views[0][1]), 0.0, 64)
    t.weighted = weighted
    for k, (dims, n) in enumerate(views[1:], start=1):
        t.apply(C(0.01 * k, dims=dims, n=n), 0.1 * k)
    errs = np.array([static_error(np.array(d), TURTLEBOT.dims) for d, _ in views])
    w = np.array([n for _, n in views], float)
    expected = float(errs @ w / w.sum()) if weighted else float(errs.mean())
    assert t.mean_model_error(TURTLEBOT) == pytest.approx(expected)
    assert (t.mean_model_error(TURTLEBOT) < 0.5) == weighted  # the scan lines no longer unmake the robot


coord = st.floats(min_value=-1.5, max_value=1.5, allow_nan=False).map(lambda v: round(v, 3))
size = st.floats(min_value=0.1, max_value=0.6, allow_nan=False).map(lambda v: round(v, 3))
box = st.tuples(coord, coord, size, size, size, st.integers(min_value=0, max_value=20))


def _mk(b):
    return C(b[0], b[1], 0.0, dims=b[2:5], n=b[5])


@settings(max_examples=150, deadline=None)
@given(st.lists(box, min_size=0, max_size=6, unique_by=lambda b: b[:2]),
       st.lists(box, min_size=0, max_size=7), st.randoms(use_true_random=False))
def test_assignment_is_order_independent_and_stable(first, second, rnd):
    cfg = TrackingConfig()
    old = [_mk(b) for b in first if b[5] >= cfg.sparse_points]

    def run(frame):
        m = TrackManager(cfg)
        m.update(old, 0.0, [])
        start = [(t.id, t.dims.copy(), t.center.copy()) for t in m.tracks]
        m.update(frame, 0.5, [])
        return m, start

    frame = [_mk(b) for b in second]
    shuffled = list(frame)
    rnd.shuffle(shuffled)
    m1, start = run(frame)
    m2, _ = run(shuffled)
    key = lambda m: sorted((t.id, tuple(t.center), tuple(t.dims), t.n_points) for t in m.tracks)  # noqa: E731
    assert key(m1) == key(m2)

    # Stability: no cluster and track that both prefer each other to what they got.
    got = {}  # cluster index -> (track id, error)
    holder_err = {}  # track id -> error of its cluster
    for t in m1.tracks:
        if t.assigned is not None and t.assigned_error is not None:
            ci = next(i for i, c in enumerate(frame) if c is t.assigned)
            got[ci] = (t.id, t.assigned_error)
            holder_err[t.id] = t.assigned_error
    for ci, c in enumerate(frame):
        if c.n_points < cfg.sparse_points:
            assert ci not in got  # no robot selected, so sparse clusters update nothing
            continue
        for tid, dims, center in start:
            e = float(continuous_error(c.dims, c.center, dims, center))
            if e >= cfg.max_continuous_error:
                continue
            cluster_prefers = ci not in got or e < got[ci][1]
            track_prefers = tid not in holder_err or e < holder_err[tid]
            assert not (cluster_prefers and track_prefers)
    # Every non-sparse cluster is either matched or started a track; sparse ones never start one.
    started = {id(t.cluster) for t in m1.tracks if t.first_seen == 0.5}
    for ci, c in enumerate(frame):
        if c.n_points >= cfg.sparse_points:
            assert (ci in got) != (id(c) in started)
        else:
            assert id(c) not in started


# --- sparse clusters ------------------------------------------------------------------------------------


def _validated(models, others=(), cfg=None):
    """A cube-shaped track near x=0 seen in every validation frame (plus fixed other boxes)."""
    m = TrackManager(cfg or TrackingConfig())
    out = None
    for i, stamp in enumerate(STAMPS):
        out = m.update([C(0.02 * i)] + [C(x, dims=d) for x, d in others], stamp, models)
    return m, out


def test_sparse_clusters_never_start_tracks():
    m = TrackManager(TrackingConfig())
    assert m.update([C(0.0, n=7), C(5.0, n=0)], 0.0, [CUBE_MODEL]) == {}
    assert m.tracks == []
    m.update([C(0.0, n=8)], 0.5, [])  # 8 points is not sparse
    assert len(m.tracks) == 1


def test_sparse_cluster_updates_only_the_robot_track():
    flat = (1.0, 0.5, 0.2)
    assert static_error(flat, CUBE) > TrackingConfig().max_model_error
    m, out = _validated([CUBE_MODEL], others=[(3.0, flat)])
    robot, other = by_x(m)[0.08], by_x(m)[3.0]
    assert out["cube"][0] is robot and robot.valid and other.valid
    n_hist = len(robot.dims_history)

    s_robot, s_other = C(0.1, n=3), C(3.05, dims=flat, n=3)
    out = m.update([s_robot, s_other], 2.5, [CUBE_MODEL])
    assert out == {"cube": (robot, s_robot)}
    assert robot.last_update == 2.5 and len(robot.dims_history) == n_hist + 1
    assert not other.updated and other.last_update == 2.0
    assert len(m.tracks) == 2


def test_sparse_cluster_cannot_update_a_track_not_yet_selected():
    m = TrackManager(TrackingConfig())
    m.update([C(0.0)], 0.0, [CUBE_MODEL])
    m.update([C(0.02, n=3)], 0.5, [CUBE_MODEL])  # track not valid, so not the robot
    (t,) = m.tracks
    assert not t.updated and t.missed == 1 and t.last_update == 0.0


def test_sparse_cluster_needs_selection_in_the_previous_frame():
    # At 2.0 the track becomes valid and selected during the frame; a sparse cluster in that same frame
    # cannot use it yet (the robot of the previous frame is what counts).
    m = TrackManager(TrackingConfig())
    for stamp in STAMPS[:-1]:
        m.update([C(0.0)], stamp, [CUBE_MODEL])
    calls = []
    out = m.update([C(0.01, n=3)], 2.0, [CUBE_MODEL], refind=lambda t: calls.append(t) or None)
    (t,) = m.tracks
    assert out == {} and not t.updated
    assert m.selected == {"cube": t} and calls == [t]
    sparse = C(0.01, n=3)
    assert m.update([sparse], 2.5, [CUBE_MODEL]) == {"cube": (t, sparse)}


# --- validation and removal -----------------------------------------------------------------------------


def test_valid_after_validation_time_with_one_missed_frame():
    m = TrackManager(TrackingConfig())
    # Track A (x=0) misses the 1.0 frame only; B (x=5) misses 1.0 and 1.5; C (x=10) misses 0.5 and 1.5.
    seen = {0.0: [0, 5, 10], 0.5: [0, 5], 1.0: [10], 1.5: [0], 2.0: [0, 5, 10]}
    state = {}
    for stamp in STAMPS:
        m.update([C(x) for x in seen[stamp]], stamp, [])
        state[stamp] = {x: (t.valid, t.missed) for x, t in by_x(m).items()}
    assert state[1.0] == {0.0: (False, 1), 5.0: (False, 1), 10.0: (False, 1)}
    assert state[1.5] == {0.0: (False, 1)}  # B and C missed a second frame: removed
    assert state[2.0][0.0] == (True, 1)  # A valid once stamp - first_seen >= 2 s
    assert {x for x in state[2.0]} == {0.0, 5.0, 10.0}  # B and C came back as new tracks
    assert not by_x(m)[5.0].valid and by_x(m)[5.0].first_seen == 2.0


def test_not_valid_before_validation_time():
    m = TrackManager(TrackingConfig())
    for stamp in STAMPS[:-1]:
        m.update([C(0.0)], stamp, [])
    assert not m.tracks[0].valid
    m.update([C(0.0)], 1.999, [])
    assert not m.tracks[0].valid


def test_removed_when_more_frames_missed():
    m = TrackManager(TrackingConfig(max_missed_frames=2))
    m.update([C(0.0)], 0.0, [])
    m.update([], 0.5, [])
    m.update([], 1.0, [])
    assert len(m.tracks) == 1 and m.tracks[0].missed == 2
    m.update([], 1.5, [])
    assert m.tracks == []


def test_valid_track_dropped_after_drop_after():
    m, _ = _validated([])
    (t,) = m.tracks
    assert t.valid and t.last_update == 2.0
    for stamp in [2.5, 4.0, 7.0]:  # 7.0 - 2.0 = 5.0, not more than drop_after
        m.update([], stamp, [])
        assert m.tracks == [t] and t.missed == 0
    m.update([], 7.25, [])
    assert m.tracks == []


# --- robot selection ------------------------------------------------------------------------------------


def test_selection_picks_lowest_mean_model_error_and_refuses_above_max():
    near = (0.38, 0.35, 0.33)
    long_box = (0.6, 0.3, 0.3)
    e_near = static_error(near, TURTLEBOT.dims)
    e_long = static_error(long_box, TURTLEBOT.dims)
    assert e_near < 0.5 < e_long  # about 0.08 and 0.56

    m = TrackManager(TrackingConfig())
    twin = RobotModel("twin", 0.36, 0.354, 0.354)
    for stamp in STAMPS:
        out = m.update([C(0.0, dims=TURTLEBOT.dims), C(2.0, dims=near), C(4.0, dims=long_box)], stamp,
                       [TURTLEBOT, twin, TELLO])
    exact, second = by_x(m)[0.0], by_x(m)[2.0]
    assert exact.mean_model_error(TURTLEBOT) == pytest.approx(0)
    assert second.mean_model_error(twin) == pytest.approx(e_near)
    # One track is only one robot: twin gets the second best; the flat tello matches nothing below 0.5.
    assert set(out) == {"turtlebot", "twin"}
    assert out["turtlebot"][0] is exact and out["twin"][0] is second
    assert all(t.mean_model_error(TELLO) > 0.5 for t in m.tracks)
    # Order of the models decides who gets the better track.
    m2 = TrackManager(TrackingConfig())
    for stamp in STAMPS:
        out = m2.update([C(0.0, dims=TURTLEBOT.dims), C(2.0, dims=near)], stamp, [twin, TURTLEBOT])
    assert out["twin"][0].center[0] == 0.0 and out["turtlebot"][0].center[0] == 2.0


def test_selection_uses_the_mean_over_the_history():
    # Track A's boxes alternate between exact and poor; B is always moderately good: B has the lower mean.
    poor = (0.6, 0.3, 0.3)
    good = (0.38, 0.35, 0.33)
    m = TrackManager(TrackingConfig())
    for i, stamp in enumerate(STAMPS):
        a_dims = TURTLEBOT.dims if i % 2 == 0 else poor
        out = m.update([C(0.0, dims=a_dims), C(2.0, dims=good)], stamp, [TURTLEBOT])
    a, b = by_x(m)[0.0], by_x(m)[2.0]
    mean_a = (3 * 0.0 + 2 * static_error(poor, TURTLEBOT.dims)) / 5
    assert a.mean_model_error(TURTLEBOT) == pytest.approx(mean_a)
    assert static_error(a.dims, TURTLEBOT.dims) == pytest.approx(0)  # the latest box is perfect
    assert b.mean_model_error(TURTLEBOT) < mean_a
    assert out["turtlebot"][0] is b


def test_only_valid_tracks_are_selected():
    m = TrackManager(TrackingConfig())
    for stamp in STAMPS[:-1]:
        assert m.update([C(0.0)], stamp, [CUBE_MODEL]) == {}
    assert m.selected == {}


def test_duplicate_model_names_rejected():
    with pytest.raises(ValueError):
        TrackManager(TrackingConfig()).update([], 0.0, [CUBE_MODEL, RobotModel("cube", 1, 1, 1)])


# --- re-find --------------------------------------------------------------------------------------------


def test_refind_only_when_robot_track_got_nothing():
    m, _ = _validated([CUBE_MODEL], others=[(3.0, (1.0, 0.5, 0.2))])
    robot = by_x(m)[0.08]
    calls = []
    refound = C(0.09)

    def refind(track):
        calls.append(track)
        return refound

    c = C(0.1)
    out = m.update([c, C(3.0, dims=(1.0, 0.5, 0.2))], 2.5, [CUBE_MODEL], refind=refind)
    assert calls == [] and out == {"cube": (robot, c)} and not robot.refound

    n_hist = len(robot.dims_history)
    out = m.update([C(3.0, dims=(1.0, 0.5, 0.2))], 3.0, [CUBE_MODEL], refind=refind)
    assert calls == [robot]  # not called for the other track
    assert out == {"cube": (robot, refound)}
    assert robot.refound and robot.updated and robot.last_update == 3.0
    assert robot.cluster is refound and len(robot.dims_history) == n_hist + 1
    assert robot.assigned_error == pytest.approx(3 * 0.01 / 7)

    out = m.update([], 3.5, [CUBE_MODEL], refind=lambda t: calls.append(t))  # returns None
    assert out == {} and calls == [robot, robot]
    assert robot.last_update == 3.0 and robot in m.tracks


def test_robot_without_refind_has_no_pose():
    m, _ = _validated([CUBE_MODEL])
    assert m.update([], 2.5, [CUBE_MODEL]) == {}
    assert m.selected["cube"] is m.tracks[0]  # still selected, just not updated


# --- reset ----------------------------------------------------------------------------------------------


def test_reset_forgets_everything():
    m, _ = _validated([CUBE_MODEL], others=[(3.0, CUBE)])
    assert len(m.tracks) == 2 and m.selected
    m.reset()
    assert m.tracks == [] and m.selected == {} and m.selected_ids == set()
    m.update([C(0.0, n=3)], 0.0, [CUBE_MODEL])  # the old robot is forgotten: sparse cannot update it
    assert m.tracks == []
    m.update([C(0.0)], 0.5, [CUBE_MODEL])
    assert [t.id for t in m.tracks] == [0] and not m.tracks[0].valid


def test_new_track_ids_do_not_depend_on_input_order():
    frame = [C(0.0), C(3.0), C(-3.0, dims=(0.5, 0.4, 0.3))]
    ids = set()
    for perm in itertools.permutations(frame):
        m = TrackManager(TrackingConfig())
        m.update(list(perm), 0.0, [])
        ids.add(tuple(sorted((t.id, tuple(t.center)) for t in m.tracks)))
    assert len(ids) == 1


def test_non_finite_clusters_are_ignored():
    m = TrackManager(TrackingConfig())
    bad = Cluster(center=np.array([np.nan, 0, 0]), dims=np.array(CUBE), yaw=0.0, n_points=50)
    m.update([bad, C(0.0)], 0.0, [])
    assert len(m.tracks) == 1 and np.isfinite(m.tracks[0].center).all()


def test_distinct_models_share_one_row_per_shape():
    """The selection's error rows are computed once per distinct model: the robots of a fleet (same dims and
    surface) share one, a model differing in any dimension or in its surface gets its own."""
    from rptrack.tracking.tracks import _distinct

    a, b = RobotModel("a", 0.36, 0.354, 0.354), RobotModel("b", 0.36, 0.354, 0.354)
    wide, round_ = RobotModel("wide", 0.36, 0.36, 0.354), RobotModel("round", 0.36, 0.354, 0.354, shape="cylinder")
    distinct, of = _distinct([a, wide, b, round_, a])
    assert [m.name for m in distinct] == ["a", "wide", "round"]
    assert of == [0, 1, 0, 2, 0]
