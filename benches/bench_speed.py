"""Speed per sensor kind at its native point count, throughput from 25k to 1M points, and peak memory.

Part 1: simulated frames of each sensor kind (pico-Monstar-like ToF camera, Livox-Avia-like rosette with
`--integrate 0.2`, 32-beam spinning LiDAR) through the tracker (paper profile, single thread): per-stage
median times and frames per second, with the NumPy/SciPy baseline of the two per-point stages
(cKDTree background matching + cKDTree region growing) in the same run.
Part 2: throughput at 25k ... 1M points per frame (ToF frames at growing resolutions): time per frame and
points per second, which should stay roughly constant (linear scaling).
Part 3: peak memory (RSS) of the process.

    python benches/bench_speed.py [--frames 30] [--sizes 25000 100000 400000 1000000]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from bench_frame import baseline_two_stages  # noqa: E402
from rptrack import Tracker, TrackerConfig  # noqa: E402
from rptrack.sensors.integration import ScanIntegrator  # noqa: E402
from rptrack.sim import iter_frames, turtlebot_scenario  # noqa: E402
from rptrack.sim.scenarios import make_scenario  # noqa: E402
from rptrack.tracker import STAGES  # noqa: E402


def clouds_of(scenario, n_frames: int):
    window = getattr(scenario, "integrate", None)
    integ = ScanIntegrator(window) if window else None
    out = []
    for points, stamp in iter_frames(scenario):
        if integ is not None:
            merged = integ.push(points, stamp)
            if merged is None:
                continue  # the first message is held until the period is known
            points = merged[0]
        out.append((points, stamp))
        if len(out) >= n_frames:
            break
    return out


def time_tracker(clouds, model):
    tracker = Tracker([model], TrackerConfig(profile="paper"))
    total, stages = [], []
    for pts, st in clouds:
        t0 = time.perf_counter()
        tracker.process(pts, st)
        total.append(time.perf_counter() - t0)
        stages.append(tracker.timings)
    return np.array(total[2:]), stages[2:], tracker


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--sizes", type=int, nargs="+", default=[25_000, 100_000, 400_000, 1_000_000])
    args = ap.parse_args()

    print("1. per sensor kind, native point counts (paper profile, single thread)")
    kinds = [("ToF camera (pico Monstar-like, 5 Hz)", "tof_turtlebot_square"),
             ("rosette LiDAR (Avia-like, 10 Hz, --integrate 0.2)", "avia_x500_flight"),
             ("spinning 32-beam LiDAR (10 Hz)", "spinning_turtlebot_circle")]
    for label, name in kinds:
        sc = make_scenario(name, duration=args.frames / 5.0 + 2.0)
        clouds = clouds_of(sc, args.frames)
        total, stages, tracker = time_tracker(clouds, sc.robot.model)
        b = baseline_two_stages(clouds, tracker)
        ours_two = np.median([s["background"] + s["clusters"] for s in stages])
        med = 1000 * np.median(total)
        print(f"  {label}: {np.mean([len(p) for p, _ in clouds]):.0f} points/frame, median {med:.2f} ms "
              f"({1000 / med:.0f} frames/s)")
        print("    " + ", ".join(f"{s} {1000 * np.median([t[s] for t in stages]):.2f}" for s in STAGES) + " ms")
        print(f"    background + clusters: ours {1000 * ours_two:.2f} ms vs cKDTree baseline {1000 * b:.1f} ms "
              f"-> {b / ours_two:.1f}x")

    print("\n2. throughput against points per frame (ToF frames, paper profile)")
    print(f"  {'points':>9} {'ms/frame':>9} {'Mpoints/s':>10}")
    for n in args.sizes:
        scale = np.sqrt(n / 69_500)
        res = (int(round(352 * scale)), int(round(287 * scale)))
        sc = turtlebot_scenario("square", duration=3.0, resolution=res, seed=1)
        clouds = clouds_of(sc, 12)
        total, _, _ = time_tracker(clouds, sc.robot.model)
        pts = np.mean([len(p) for p, _ in clouds])
        med = np.median(total)
        print(f"  {pts:>9.0f} {1000 * med:>9.2f} {pts / med / 1e6:>10.1f}")
    print(f"\n3. peak RSS of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
