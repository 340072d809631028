"""Preparing the next frame ahead (pipeline.lookahead): the same poses as Tracker.process, frame by frame."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from rptrack import Tracker, TrackerConfig
from rptrack.pipeline.lookahead import Lookahead, split_threads, tracked
from rptrack.sim import iter_frames
from rptrack.sim.recording import iter_scans
from rptrack.sim.scenarios import make_scenario


def poses_of(results):
    return [[(p.robot, p.stamp, tuple(p.position), p.yaw, p.extra.get("split")) for p in poses] for _, poses in results]


def by_process(models, frames, **cfg):
    tr = Tracker(models, TrackerConfig(**cfg))
    return [(f, tr.process(*f)) for f in frames], tr


class CountingTracker(Tracker):
    """Notes the thread each frame was prepared in."""

    def prepare(self, points, stamp, times=None, threads=None):
        self.prepared_in = getattr(self, "prepared_in", []) + [threading.current_thread().name]
        self.prepare_threads = getattr(self, "prepare_threads", []) + [threads]
        return super().prepare(points, stamp, times, threads)

    def finish(self, prepared, threads=None):
        self.finish_threads = getattr(self, "finish_threads", []) + [threads]
        return super().finish(prepared, threads)


@pytest.fixture(scope="module")
def tof_frames():
    sc = make_scenario("tof_two_robots", duration=6.0)
    return [a.robot.model for a in sc.actors], list(iter_frames(sc))


def test_the_same_poses_as_process_and_prepared_in_the_worker(tof_frames):
    models, frames = tof_frames
    want, ref = by_process(models, frames)
    tr = CountingTracker(models, TrackerConfig())
    got = list(tracked(tr, frames, ahead=True))
    assert [f[1] for f, _ in got] == [f[1] for f in frames]
    assert poses_of(got) == poses_of(want)
    assert sum(len(p) for _, p in got) > 40
    # All but the first frame (the floor is fitted in it) were prepared in the worker thread.
    workers = [name.startswith("rptrack-prepare") for name in tr.prepared_in]
    assert not workers[0] and all(workers[1:])
    assert tr.timings.keys() == ref.timings.keys()
    # While a frame is prepared in the worker, the caller's thread finishes the one before: the two share the
    # configured threads. The frame finished last, with nothing prepared meanwhile, has them all.
    from rptrack import _core

    share = split_threads(_core.resolve_threads(0))
    assert tr.prepare_threads[0] is None
    assert set(tr.prepare_threads[1:]) == {share[0]}
    assert set(tr.finish_threads[:-1]) == {share[1]} and tr.finish_threads[-1] is None


def test_the_threads_are_shared_between_preparing_and_finishing():
    assert [split_threads(n) for n in (1, 2, 3, 4, 5, 16)] == [(1, 1), (1, 1), (2, 1), (2, 2), (3, 2), (8, 8)]


def test_each_finished_frame_keeps_its_own_clusters(tof_frames):
    """Prepared ahead, a frame's clusters are made as it is finished (in the caller's thread), and the tracker's
    cluster frame (the fleet splitter's, the shape search's, the viewer's) is that frame's, whatever the worker
    prepares meanwhile."""
    from rptrack.pipeline.clusters import ClusterDetection

    models, frames = tof_frames
    tr = Tracker(models, TrackerConfig())
    process, threads = tr.clusters.process, []

    def noted(*args, **kwargs):
        threads.append(threading.current_thread().name)
        return process(*args, **kwargs)

    tr.clusters.process = noted
    fresh = ClusterDetection(tr.config.clusters)
    checked = 0
    for _frame, _poses in tracked(tr, frames, ahead=True):
        own = fresh.process(tr.last_no_ground, tr.last_foreground, 0.0)
        np.testing.assert_array_equal(tr.clusters.last.points, fresh.last.points)
        assert [c.center.tolist() for c in tr.last_clusters] == [c.center.tolist() for c in own]
        checked += 1
    assert checked == len(frames) and set(threads) == {threading.current_thread().name}


def test_without_ahead_everything_runs_in_the_callers_thread(tof_frames):
    models, frames = tof_frames
    tr = CountingTracker(models, TrackerConfig())
    got = list(tracked(tr, frames[:8], ahead=False))
    assert set(tr.prepared_in) == {threading.current_thread().name}
    assert poses_of(got) == poses_of(by_process(models, frames[:8])[0])


def test_stamps_going_back_are_prepared_in_order(tof_frames):
    """A small step back (taken as simultaneous) and a restart (the tracker starts anew) change what finishing the
    frames before reads: such frames wait, and the poses stay those of process()."""
    models, frames = tof_frames
    frames = frames[:12]
    stamps = [f[1] for f in frames]
    jumbled = [(p, s) for p, s in zip([f[0] for f in frames], stamps[:6] + [stamps[5] - 0.05] + stamps[:5],
                                      strict=True)]
    want, ref = by_process(models, jumbled)
    tr = CountingTracker(models, TrackerConfig())
    got = list(tracked(tr, jumbled, ahead=True))
    assert poses_of(got) == poses_of(want)
    assert tr.restarts == ref.restarts == 1 and tr.stamps_back == ref.stamps_back == 1
    # The frame stepping back and the one restarting were prepared in the caller's thread.
    assert not tr.prepared_in[6].startswith("rptrack-prepare") and not tr.prepared_in[7].startswith("rptrack-prepare")


def test_scanned_clouds_the_tracks_compensate_are_not_prepared_ahead():
    sc = make_scenario("spinning_turtlebot_circle", duration=4.0)
    frames = [(np.concatenate([s.points for s in scans]), stamp, np.concatenate([s.times for s in scans]))
              for _, stamp, scans in iter_scans(sc)]
    models = [sc.robot.model]
    want, _ = by_process(models, frames)
    tr = CountingTracker(models, TrackerConfig())
    got = list(tracked(tr, frames, ahead=True))
    assert poses_of(got) == poses_of(want) and sum(len(p) for _, p in got) > 10
    assert not any(name.startswith("rptrack-prepare") for name in tr.prepared_in)


def test_an_error_is_raised_at_its_frame(tof_frames):
    models, frames = tof_frames
    bad = frames[:5] + [(np.zeros((10, 2), np.float32), frames[5][1])] + frames[6:8]
    tr = Tracker(models, TrackerConfig())
    done = []
    with Lookahead(tr, ahead=True) as la, pytest.raises(ValueError, match="shape"):
        for f in bad:
            done += la.push(*f, item=f[1])
    # Every frame before the bad one was finished, none after it.
    assert [s for s, _ in done] == [f[1] for f in frames[:5]]


def test_a_recording_run_writes_the_same_files_with_and_without_preparing_ahead(tmp_path, monkeypatch):
    """`rptrack track`'s run (offline.track_recording) prepares frames ahead by default; with
    RPTRACK_TRACK_AHEAD=0 it does not: the same trajectory and velocity files either way, and the same summary."""
    from rptrack.offline import track_recording
    from rptrack.sim.bag import write_bag

    sc = make_scenario("tof_dual_turtlebot", duration=8.0)
    write_bag(sc, tmp_path / "rec", "mcap")
    outs = {}
    for flag in ("1", "0"):
        monkeypatch.setenv("RPTRACK_TRACK_AHEAD", flag)
        out = tmp_path / f"ahead{flag}" / "est.tum"
        out.parent.mkdir()
        summary = track_recording(tmp_path / "rec", [sc.robot.model], out, all_topics=True)
        outs[flag] = ([p.read_text().splitlines() for p in sorted(out.parent.iterdir())], summary.poses,
                      summary.merged_frames)
    assert outs["1"] == outs["0"]
    files, poses, frames = outs["1"]
    assert len(files) == 2 and frames == 40 and poses["turtlebot"] > 30
