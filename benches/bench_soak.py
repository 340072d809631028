"""Soak: an hour of live tracking, faster than real time, must keep its memory flat (issue 13 item 5).

A simulated ToF lab (the corner pico Monstar at 5 Hz, with a quarter of its pixels, 176 x 144, by default so
that the hour takes minutes) with robots coming and going for the whole recording: a Turtlebot that leaves
through the door, stays away and comes back, a cart on a square with a 12 s stop (long enough to fade into
the background model), a Pepper-like humanoid that drives out of the camera's view and back, and a person
walking in and out. The frames are simulated in a separate process (its memory is not in the numbers) while
this one tracks them as `rptrack live` does: the default profile, ``history=False``, the sensor's position as
viewpoint, the run diagnostics and latency statistics as sinks.

Every frame goes to ``Tracker.process`` as soon as it is simulated (``--rate 0``, the default) or when a
replay at ``--rate`` times real time makes it due; a frame the tracker is too late for is dropped, as the live
queue drops it. Printed for the first and the last ``--window`` seconds of the recording (ten minutes; a
third of a shorter run): the process's RSS (VmRSS), the background model's size (its points, 16 bytes each),
the tracks kept and each robot's tracked share of its visible frames, and the verdict: both RSS and the
model flat within 10% between the two windows (their means).

    python benches/bench_soak.py [--duration 3600] [--rate 0] [--window 600] [--resolution 176 144]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import time

import numpy as np

FLAT = 0.10  # the largest allowed change between the first and the last window (issue 13)


def lab(duration: float, resolution, hz: float):
    """The soak scenario: three tracked robots and a person, each leaving the view and coming back."""
    from rptrack import sim
    from rptrack.sim.scenarios import tof_corner

    cart = sim.Actor(sim.Robot.box((0.7, 0.4, 0.3), "cart"), sim.stop_and_go_path(center=(1.5, 2.9), side=0.8))
    away = sim.waypoint_path([(2.7, 2.4), (3.3, 5.5)], pauses={1: 15.0}, initial_wait=4.0)  # out past the wall
    return sim.Scenario(room=sim.Room(), cameras=[tof_corner(tuple(resolution), rate_hz=hz)],
                        robot=sim.Robot.turtlebot(), path=sim.leave_reenter_path(),
                        others=(cart, sim.Actor(sim.pepper(), away)),
                        distractors=(sim.WalkingPerson(sim.person_path()),), rate_hz=hz, duration=duration, name="soak")


def simulate(queue, duration: float, resolution, hz: float):
    """The worker process: every frame of the scenario, then None."""
    from rptrack.sim import iter_frames

    for f in iter_frames(lab(duration, resolution, hz), info=True):
        queue.put((f.points, f.stamp, f.visible_robots))
    queue.put(None)


def rss_mib() -> float:
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=3600.0, help="seconds of recording")
    ap.add_argument("--rate", type=float, default=0.0, help="replay speed, times real time (0: as fast as it goes)")
    ap.add_argument("--window", type=float, default=600.0, help="seconds compared at the start and the end")
    ap.add_argument("--hz", type=float, default=5.0, help="the camera's frame rate")
    ap.add_argument("--resolution", type=int, nargs=2, default=[176, 144])
    args = ap.parse_args()
    window = min(args.window, args.duration / 3)

    from rptrack import Tracker, TrackerConfig
    from rptrack.diagnostics import RunDiagnostics
    from rptrack.live.runner import LiveStats

    sc = lab(args.duration, args.resolution, args.hz)
    models = sc.models
    queue = mp.get_context("spawn").Queue(maxsize=16)
    worker = mp.get_context("spawn").Process(target=simulate, args=(queue, args.duration, args.resolution, args.hz),
                                             daemon=True)
    worker.start()
    tracker = Tracker(models, TrackerConfig(), viewpoints=[c.position for c in sc.cameras], history=False)
    diag, stats = RunDiagnostics(models, tracker.config), LiveStats()
    # Per frame: stamp, RSS, model points, tracks, then per robot visible and posed; allocated and written up
    # front (np.zeros' pages would only count once touched), so that the bench's own bookkeeping does not
    # grow the RSS it measures.
    r = np.full((sc.n_frames, 4 + 2 * len(models)), np.nan)
    k = 0
    t_wall = t0 = None
    tracking = 0.0
    try:
        while (item := queue.get()) is not None:
            points, stamp, visible = item
            if t_wall is None:
                t_wall, t0 = time.monotonic(), stamp
            stats.received += 1
            if args.rate > 0:
                due = t_wall + (stamp - t0) / args.rate
                if time.monotonic() > due + 1.0 / (args.hz * args.rate):
                    stats.dropped += 1  # too late: a live run would have dropped it
                    continue
                time.sleep(max(0.0, due - time.monotonic()))
            start = time.perf_counter()
            poses = tracker.process(points, stamp)
            diag(stamp, tracker, poses)
            tracking += time.perf_counter() - start
            stats.processed += 1
            stats.poses += len(poses)
            stats.add_latency(time.perf_counter() - start)
            posed = {p.robot for p in poses}
            r[k, :4] = stamp - t0, rss_mib(), len(tracker.background), len(tracker.tracks.tracks)
            r[k, 4:] = [*visible, *(m.name in posed for m in models)]
            k += 1
            if k % int(round(window * args.hz)) == 0:  # progress, one line a window
                print(f"  {r[k - 1, 0] / 60:.1f} min: RSS {r[k - 1, 1]:.1f} MiB, model {r[k - 1, 2]:.0f} points",
                      file=sys.stderr, flush=True)
    finally:
        worker.terminate()  # stopped early (Ctrl-C): the worker would wait on the full queue for ever
    r = r[:k]
    wall = time.monotonic() - t_wall
    n = len(models)
    span = r[-1, 0] if len(r) else 0.0
    print(f"{args.duration:.0f} s of recording at {args.hz:g} Hz ({args.resolution[0]}x{args.resolution[1]} ToF, "
          f"{n} robots and a person) in {wall:.0f} s ({span / wall:.1f}x real time; tracking {tracking:.0f} s, "
          f"{1000 * tracking / max(stats.processed, 1):.1f} ms a frame); {stats.line()}")
    slot = np.minimum((r[:, 0] // window).astype(int), max(int(span // window) - 1, 0))
    print("RSS (MiB) / model points by window: " + ", ".join(
        f"{r[slot == j, 1].mean():.1f} / {r[slot == j, 2].mean():.0f}" for j in np.unique(slot)))
    windows = {"first": r[:, 0] < window, "last": r[:, 0] >= span - window}
    means = {}
    for label, sel in windows.items():
        w = r[sel]
        vis, posed = w[:, 4:4 + n].astype(bool), w[:, 4 + n:].astype(bool)
        share = ", ".join(f"{m.name} {100 * (vis[:, i] & posed[:, i]).sum() / max(vis[:, i].sum(), 1):.1f}% of "
                          f"{int(vis[:, i].sum())}" for i, m in enumerate(models))
        means[label] = (w[:, 1].mean(), w[:, 2].mean())
        print(f"{label} {window / 60:.3g} min: RSS mean {w[:, 1].mean():.1f} MiB (max {w[:, 1].max():.1f}), "
              f"background model mean {w[:, 2].mean():.0f} points = {w[:, 2].mean() * 16 / 1024:.1f} KiB "
              f"(max {w[:, 2].max():.0f}), tracks at most {w[:, 3].max():.0f}; tracked: {share}")
    (rss0, bg0), (rss1, bg1) = means["first"], means["last"]
    ok = abs(rss1 / rss0 - 1) <= FLAT and abs(bg1 / bg0 - 1) <= FLAT
    print(f"verdict: RSS last/first {rss1 / rss0:.3f} ({rss1 - rss0:+.1f} MiB), background model last/first "
          f"{bg1 / bg0:.3f}: {'flat within 10%: PASS' if ok else 'not flat within 10%: FAIL'}")


if __name__ == "__main__":
    main()
