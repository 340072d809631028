"""Background-model memory over a long recording: it must settle, not grow with time.

Simulates a Turtlebot circling in the lab for ten minutes (ToF camera at 5 Hz) and prints, minute by
minute, the background model's point count and bytes (12 bytes of coordinates + 4 of probability per
point) and the process's peak RSS. The baseline in the same run is the first minute: the ratio of the
last minute's model size to it is what stays near 1 when memory is bounded.

    python benches/bench_memory.py [--minutes 10] [--resolution 176 144]
"""

from __future__ import annotations

import argparse
import resource

import numpy as np

from rptrack import RobotModel, Tracker, TrackerConfig
from rptrack.sim import iter_frames, turtlebot_scenario


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--resolution", type=int, nargs=2, default=[176, 144])
    ap.add_argument("--profile", default="paper")
    args = ap.parse_args()
    sc = turtlebot_scenario("circle", duration=60.0 * args.minutes, resolution=tuple(args.resolution), seed=2)
    tracker = Tracker([RobotModel("turtlebot", 0.36, 0.354, 0.354)], TrackerConfig(profile=args.profile))
    per_minute: dict[int, list[int]] = {}
    poses = frames = 0
    for points, stamp in iter_frames(sc):
        poses += len(tracker.process(points, stamp))
        frames += 1
        per_minute.setdefault(int(stamp // 60), []).append(len(tracker.background))
    print(f"{frames} frames ({args.resolution[0]}x{args.resolution[1]} ToF, 5 Hz, profile {args.profile}), "
          f"{poses} poses")
    print(f"{'minute':>6} {'model points (max)':>19} {'model KiB':>10} {'vs minute 1':>12}")
    first = max(per_minute[0])
    for m, sizes in sorted(per_minute.items()):
        print(f"{m + 1:>6} {max(sizes):>19} {max(sizes) * 16 / 1024:>10.1f} {max(sizes) / first:>12.2f}")
    last = max(per_minute[max(per_minute)])
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB; "
          f"last minute / first minute = {last / first:.2f} (bounded: stays near 1); "
          f"median model size {np.median([max(s) for s in per_minute.values()]):.0f} points")


if __name__ == "__main__":
    main()
