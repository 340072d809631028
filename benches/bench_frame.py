"""Whole-frame benchmark: simulated ToF frames through the full pipeline, with per-stage times.

Paper profile, no input downsampling, single thread. Frames come from the built-in simulator (a Turtlebot
driving a square in a furnished room) at a resolution chosen for the requested point count. The baseline in
the same run is the same pipeline with its two per-point stages (background matching and region growing)
done the usual Python way, with scipy's cKDTree (the reference C++/PCL code takes about 60 ms median on such
frames; it cannot run here).

    python benches/bench_frame.py [--points 100000] [--frames 40] [--baseline-frames 5]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from rptrack import RobotModel, Tracker, TrackerConfig  # noqa: E402
from rptrack.sim import iter_frames, turtlebot_scenario  # noqa: E402
from rptrack.tracker import STAGES  # noqa: E402


def frames_with(n_points: int, n_frames: int):
    """Simulated frames of about ``n_points`` points (the room fills ~70% of a 352x287 camera's pixels)."""
    scale = np.sqrt(n_points / 69_500)
    res = (int(round(352 * scale)), int(round(287 * scale)))
    sc = turtlebot_scenario("square", duration=n_frames / 5.0, resolution=res, seed=1)
    return list(iter_frames(sc)), res


def background_baseline(bg_pts, bg_prob, cloud, dt, corr=0.2, thr=0.5, fin=0.2, fout=0.1):
    """Algorithm 1 with a cKDTree rebuilt per frame, as a Python implementation would do it: all points
    queried at once against the model, the unmatched ones then handled in order against the points added
    so far (a second tree rebuilt whenever it is stale)."""
    tree = cKDTree(bg_pts)
    d, j = tree.query(cloud, distance_upper_bound=corr)
    matched = d < corr
    fg = np.ones(len(cloud), bool)
    fg[matched] = bg_prob[j[matched]] <= thr
    used = np.zeros(len(bg_pts), bool)
    used[j[matched]] = True
    new = []
    for p in cloud[~matched]:
        if new:
            dn = np.linalg.norm(np.asarray(new) - p, axis=1)
            if dn.min() < corr:
                continue
        new.append(p)
    prob = np.where(used, np.minimum(bg_prob + fin * dt, 1), np.maximum(bg_prob - fout * dt, 0))
    points = np.concatenate([bg_pts, np.asarray(new).reshape(-1, 3)])
    return fg, points, np.concatenate([prob, np.full(len(new), min(fin * dt, 1.0))])


def grow_baseline(vox, is_fg, radius=0.2):
    tree = cKDTree(vox)
    labels = np.full(len(vox), -1)
    k = 0
    for seed in np.flatnonzero(is_fg):
        if labels[seed] >= 0:
            continue
        labels[seed] = k
        queue = [seed]
        while queue:
            i = queue.pop()
            for j in tree.query_ball_point(vox[i], radius):
                if labels[j] < 0:
                    labels[j] = k
                    queue.append(j)
        k += 1
    return labels


def baseline_two_stages(frames, tracker, n: int = 3) -> float:
    """Median time of the two per-point stages done with cKDTree on the first ``n`` frames after the first
    (whose voxelised no-ground cloud starts the background), on the tracker's own no-ground clouds."""
    from rptrack import _core

    ng = tracker.ground
    bg = _core.voxel_downsample(ng.process(frames[0][0]), 0.2)
    prob = np.full(len(bg), 0.6)
    last = frames[0][1]
    times = []
    for points, stamp in frames[1:1 + n]:
        cloud = ng.process(points)
        t0 = time.perf_counter()
        fg, bg, prob = background_baseline(bg, prob, cloud, stamp - last)
        keep = prob > 0
        bg, prob = bg[keep], prob[keep]
        vox, is_fg = _core.voxel_downsample_labeled(cloud, fg, 0.05)
        grow_baseline(vox, is_fg)
        times.append(time.perf_counter() - t0)
        last = stamp
    return float(np.median(times))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, nargs="+", default=[100_000])
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--baseline-frames", type=int, default=4)
    args = ap.parse_args()

    for n in args.points:
        frames, res = frames_with(n, args.frames)
        tracker = Tracker([RobotModel("turtlebot", 0.36, 0.354, 0.354)], TrackerConfig(profile="paper"))
        total, stages, poses = [], [], 0
        for points, stamp in frames:
            t0 = time.perf_counter()
            poses += len(tracker.process(points, stamp))
            total.append(time.perf_counter() - t0)
            stages.append(tracker.timings)
        warm = slice(2, None)  # the first frames initialise the floor plane and the background
        med = 1000 * np.median(total[warm])
        mean_pts = np.mean([len(p) for p, _ in frames])
        print(f"\nwhole frame, paper profile, {mean_pts:.0f} points per frame ({res[0]}x{res[1]} ToF), "
              f"{len(frames)} frames, {poses} poses")
        print(f"  ours:     median {med:7.2f} ms   mean {1000 * np.mean(total[warm]):7.2f} ms   "
              f"p95 {1000 * np.percentile(total[warm], 95):7.2f} ms   ({1000 / med:.0f} frames/s)")
        for s in STAGES:
            print(f"    {s:<11}{1000 * np.median([t[s] for t in stages[warm]]):7.3f} ms")

        # Baseline: the two per-point stages with cKDTree, on the same no-ground clouds.
        b = baseline_two_stages(frames, tracker, args.baseline_frames)
        ours_two = np.median([t["background"] + t["clusters"] for t in stages[warm]])
        print(f"  baseline (cKDTree background + region growing only): median {1000 * b:7.1f} ms;  "
              f"ours for the same two stages {1000 * ours_two:6.2f} ms  ->  {b / ours_two:5.1f}x, "
              f"whole frame {b / np.median(total[warm]):5.1f}x faster than the baseline's two stages")


if __name__ == "__main__":
    main()
