"""Threads: per-stage and per-kernel times with 1 thread and with N, in the same run, on simulated ToF frames.

The same frames go through the tracker once per thread count, the runs interleaved (1, N, 1, N, ...) so that
a noisy shared machine affects both alike; the table gives the medians of the per-frame medians and the
ratio 1-thread / N-thread. The poses of every run are compared: they must be identical.
Kernels are timed on one frame of the tracker's own data (its no-ground cloud and foreground), the same way.
For two robots the same frames are also tracked with only the first robot's model (``same_scene``): the cost
of tracking the second robot on identical frames, beside the ratio of the two scenes. The whole-cloud shape
search (clustering with every point foreground, run while a robot has no track) is timed against region
growing on the same voxels (``grow_regions`` is what it cost before: the all-foreground components kernel now
answers it), and its own clustering (the cluster stage's voxels, only the components that may be a missing
robot boxed: tracking.search.search_clusters) against the whole clustering it replaced.

    python benches/bench_threads.py [--points 79000] [--frames 30] [--threads 2] [--rounds 3] [--robots 1 2]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_frame import frames_with  # noqa: E402
from rptrack import RobotModel, Tracker, TrackerConfig, _core  # noqa: E402
from rptrack.pipeline.clusters import ClusterDetection  # noqa: E402
from rptrack.pipeline.lookahead import tracked  # noqa: E402
from rptrack.tracker import STAGES  # noqa: E402
from rptrack.tracking.search import search_clusters  # noqa: E402

TURTLEBOT = RobotModel("turtlebot", 0.36, 0.354, 0.354)


def two_robot_frames(n_frames: int, n_points: int):
    """Two identical Turtlebots passing on lanes 0.55 m apart (tof_turtlebot_pass), about ``n_points`` per frame."""
    from rptrack.sim import iter_frames
    from rptrack.sim.scenarios import make_scenario

    scale = np.sqrt(n_points / 69_500)
    sc = make_scenario("tof_turtlebot_pass", resolution=(int(round(352 * scale)), int(round(287 * scale))))
    out = []
    for f in iter_frames(sc):
        out.append(f)
        if len(out) >= n_frames:
            break
    return out, [RobotModel(f"turtlebot_{i}", 0.36, 0.354, 0.354) for i in (1, 2)]


def run_tracker(frames, models, profile, threads):
    tracker = Tracker(models, TrackerConfig(profile=profile, threads=threads))
    total, stages, poses = [], [], []
    for points, stamp in frames:
        t0 = time.perf_counter()
        poses += [(p.robot, p.stamp, tuple(p.position), p.yaw) for p in tracker.process(points, stamp)]
        total.append(time.perf_counter() - t0)
        stages.append(tracker.timings)
    warm = slice(3, None)
    med = {s: float(np.median([t[s] for t in stages[warm]])) for s in STAGES}
    med["frame"] = float(np.median(total[warm]))
    med["p99"] = float(np.percentile(total[warm], 99))
    return med, poses, tracker


def run_ahead(frames, models, profile, threads):
    """(wall seconds per frame after the first three, poses) of an offline run that prepares each frame while
    the one before is finished (pipeline.lookahead.tracked)."""
    tracker = Tracker(models, TrackerConfig(profile=profile, threads=threads))
    poses, stamps = [], []
    for _frame, out in tracked(tracker, frames, ahead=True):
        stamps.append(time.perf_counter())
        poses += [(p.robot, p.stamp, tuple(p.position), p.yaw) for p in out]
    return (stamps[-1] - stamps[2]) / (len(stamps) - 3), poses


def timed(f, repeat=7):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def kernel_table(tracker, frames, n, rounds, robots):
    """Each kernel on the tracker's last no-ground cloud and foreground, 1 thread against n, interleaved."""
    # Kernels on this frame set's last no-ground cloud and foreground.
    ng, fg = tracker.last_no_ground, tracker.last_foreground
    cfg = tracker.config
    vox, is_fg = _core.voxel_downsample_labeled(ng, fg, cfg.clusters.voxel)
    all_fg = np.ones(len(vox), bool)
    model_pts = tracker.background.model.points()

    def background():
        m = _core.BackgroundModel(matching=cfg.background.matching)
        m.process(model_pts, 0.0)
        m.process(ng, 0.2)

    first = frames[0][0]
    kernels = {
        "background (init + 1 frame)": background,
        "voxel_downsample_labeled": lambda: _core.voxel_downsample_labeled(ng, fg, cfg.clusters.voxel),
        "remove_ground": lambda: tracker.ground.process(first),
        "grow_clusters (frame fg)": lambda: _core.grow_clusters(vox, is_fg, cfg.clusters.radius,
                                                                cfg.clusters.min_fg_share, cfg.clusters.validity),
        "grow_clusters (all fg)": lambda: _core.grow_clusters(vox, all_fg, cfg.clusters.radius,
                                                              cfg.clusters.min_fg_share, cfg.clusters.validity),
        "shape search: whole clustering": lambda: ClusterDetection(cfg.clusters).process(ng, np.ones(len(ng), bool),
                                                                                          0.0),
        "shape search: its clustering": lambda: search_clusters(tracker.clusters.last.points, cfg.clusters,
                                                                cfg.tracking, tracker.models, 0.0),
    }
    print(f"\n  kernels, {robots} robot(s): {len(ng)} no-ground points, {len(vox)} voxels, "
          f"{len(model_pts)} background points")
    print(f"  {'kernel':<32}{'1 thread':>10}{f'{n} threads':>12}{'ratio':>8}   (ms, median)")
    for name, f in kernels.items():
        t1, tn = [], []
        for _ in range(rounds):
            _core.set_threads(1)
            t1.append(timed(f))
            _core.set_threads(n)
            tn.append(timed(f))
        a, b = statistics.median(t1) * 1000, statistics.median(tn) * 1000
        print(f"  {name:<32}{a:10.3f}{b:12.3f}{a / b:8.2f}")
    # The all-foreground clustering by growing regions, as it ran before the components kernel: the
    # same voxels with one stray background voxel far away (a cloud not all foreground grows).
    far = np.vstack([vox, vox[:1] + 1000.0]).astype(np.float32)
    far_fg = np.append(all_fg, False)
    _core.set_threads(1)
    g = timed(lambda: _core.grow_clusters(far, far_fg, cfg.clusters.radius, cfg.clusters.min_fg_share,
                                          cfg.clusters.validity), 3)
    c = timed(lambda: _core.grow_clusters(vox, all_fg, cfg.clusters.radius, cfg.clusters.min_fg_share,
                                          cfg.clusters.validity), 3)
    print(f"  all-foreground clustering: region growing {1000 * g:.2f} ms, components {1000 * c:.2f} ms "
          f"({g / c:.1f}x), 1 thread")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=79_000)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--threads", type=int, default=0, help="N (0: every core)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--robots", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)
    n = _core.resolve_threads(args.threads)
    print(f"threads: 1 against {n} ({_core.resolve_threads(0)} cores), {args.rounds} interleaved rounds")

    summary: dict = {}
    for robots in args.robots:
        if robots == 1:
            frames, _ = frames_with(args.points, args.frames)
            models = [TURTLEBOT]
        else:
            frames, models = two_robot_frames(args.frames, args.points)
        pts = np.mean([len(p) for p, _ in frames])
        for profile in ("paper", "default"):
            runs = {1: [], n: []}
            poses = {}
            for _ in range(args.rounds):
                for t in (1, n):
                    med, p, tracker = run_tracker(frames, models, profile, t)
                    runs[t].append(med)
                    if t in poses:
                        assert p == poses[t], "poses differ between runs"
                    poses[t] = p
            same = poses[1] == poses[n]
            print(f"\n{profile} profile, {robots} robot(s), {pts:.0f} points/frame, {len(frames)} frames, "
                  f"{len(poses[1])} poses, identical with 1 and {n} threads: {same}")
            print(f"  {'stage':<11}{'1 thread':>10}{f'{n} threads':>12}{'ratio':>8}   (ms, median)")
            for s in (*STAGES, "frame", "p99"):
                a = statistics.median(r[s] for r in runs[1]) * 1000
                b = statistics.median(r[s] for r in runs[n]) * 1000
                print(f"  {s:<11}{a:10.3f}{b:12.3f}{a / b if b else float('nan'):8.2f}")
            if not same:
                raise SystemExit("poses differ between thread counts")
            # Offline, the next frame's ground and background run while this one is finished (pipeline.lookahead).
            ahead = {}
            for _ in range(args.rounds):
                for t in (1, n):
                    per, p = run_ahead(frames, models, profile, t)
                    ahead.setdefault(t, []).append(per)
                    if p != poses[t]:
                        raise SystemExit("poses differ with the next frame prepared ahead")
            a, b = (statistics.median(ahead[t]) * 1000 for t in (1, n))
            print(f"  {'offline':<11}{a:10.3f}{b:12.3f}{a / b:8.2f}   (ms per frame, the next frame prepared "
                  f"ahead in a second thread; same poses)")
            for t in (1, n):
                summary[(profile, robots, t)] = (statistics.median(r["frame"] for r in runs[t]) * 1000,
                                                 statistics.median(ahead[t]) * 1000)

        if robots == 2:
            same_scene(frames, models, n, args.rounds, summary)
        kernel_table(tracker, frames, n, args.rounds, robots)
    _core.set_threads(0)
    verdicts(summary, n)


def same_scene(frames, models, n: int, rounds: int, summary: dict) -> None:
    """The two-robot frames tracked with the first robot's model only (the second Turtlebot then drives through
    the scene as an unknown object, clustered but not tracked), interleaved with the run tracking both: what the
    second robot's tracking costs on the same frames. The rows above compare different scenes (one Turtlebot on a
    square, two passing), so their ratio also holds the second robot's points in the ground, background and
    cluster stages."""
    runs: dict = {}
    for _ in range(rounds):
        for t in (1, n):
            for k in (1, 2):
                runs.setdefault((t, k), []).append(run_tracker(frames, models[:k], "default", t)[0])
    print("\n  the same two-robot frames, default profile, tracking one robot's model / both (ms, median):")
    print(f"  {'stage':<11}" + "".join(f"{f'{t} thr: one':>13}{'both':>8}" for t in (1, n)))
    for stage in (*STAGES, "frame"):
        row = "".join(f"{statistics.median(r[stage] for r in runs[(t, 1)]) * 1000:13.3f}"
                      f"{statistics.median(r[stage] for r in runs[(t, 2)]) * 1000:8.3f}" for t in (1, n))
        print(f"  {stage:<11}{row}")
    for t in (1, n):
        summary[("same scene", t)] = tuple(statistics.median(r["frame"] for r in runs[(t, k)]) * 1000 for k in (1, 2))


REFERENCE_MS = 45.0  # issue 12: the reference C++/PCL code's median on such frames, 40-50 ms


def verdicts(summary: dict, n: int) -> None:
    """Issue 12's per-frame targets against this run's medians (ms): the default profile at least 30 times the
    reference's frame with every thread (about 1.5 ms, the better of a `process` call and offline), 15 times
    with one (a `process` call); two robots at most 1.3 times one."""
    print("\nissue 12 targets (default profile; the reference's frame taken as 45 ms):")
    for t, times in ((n, 30), (1, 15)):
        got = summary.get(("default", 1, t))
        if got is not None:
            # Single-threaded is a `process` call with one thread: offline, the next frame is prepared in a
            # second Python thread (two cores busy) even with one kernel thread, so it counts for all threads only.
            best = got[0] if t == 1 else min(got)
            print(f"  {t} thread(s): {got[0]:.2f} ms a `process` call, {got[1]:.2f} ms offline -> "
                  f"{REFERENCE_MS / best:.1f}x the reference (target {times}x, {REFERENCE_MS / times:.1f} ms"
                  f"{', a `process` call' if t == 1 else ''}): {'met' if REFERENCE_MS / best >= times else 'missed'}")
    for t in (1, n):
        one, two = summary.get(("default", 1, t)), summary.get(("default", 2, t))
        if one and two:
            print(f"  two robots / one, {t} thread(s): `process` {two[0] / one[0]:.2f}, offline "
                  f"{two[1] / one[1]:.2f} (target at most 1.3)")
    for t in (1, n):
        got = summary.get(("same scene", t))
        if got:
            print(f"  the same two-robot frames, both tracked / one, {t} thread(s): `process` {got[1] / got[0]:.2f} "
                  f"(the second robot's tracking alone; the scenes above differ in more than the robots tracked)")


if __name__ == "__main__":
    main()
