"""Input overhead: reading, decoding and integration per frame, against the core's per-frame time.

Writes simulated 100k-point ToF recordings (ROS 1 bag, ROS 2 sqlite3, ROS 2 mcap) to a temporary folder,
then times, in the same run: iterating the recording (read + deserialise + PointCloud2 decode), scan
integration (`--integrate 0.2`), and the tracker on the same clouds (paper profile). The target is that
input adds at most 20% to the core's time.

    python benches/bench_io.py [--points 100000] [--frames 40]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from rptrack import RobotModel, Tracker, TrackerConfig  # noqa: E402
from rptrack.io import open_recording  # noqa: E402
from rptrack.sensors.integration import ScanIntegrator  # noqa: E402
from rptrack.sim import turtlebot_scenario  # noqa: E402
from rptrack.sim.bag import write_bag  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--frames", type=int, default=40)
    args = ap.parse_args()
    scale = np.sqrt(args.points / 69_500)
    res = (int(round(352 * scale)), int(round(287 * scale)))
    sc = turtlebot_scenario("square", duration=args.frames / 5.0, resolution=res, seed=1)
    with tempfile.TemporaryDirectory() as tmp:
        print(f"{args.frames} frames of a {res[0]}x{res[1]} ToF camera")
        core_ms = None
        for fmt in ("ros1", "sqlite3", "mcap"):
            out = Path(tmp) / (f"rec_{fmt}.bag" if fmt == "ros1" else f"rec_{fmt}")
            write_bag(sc, out, fmt)
            read, integ_t, clouds = [], [], []
            integ = ScanIntegrator(0.2)
            with open_recording(out) as rec:
                it = iter(rec)
                while True:
                    t0 = time.perf_counter()
                    frame = next(it, None)
                    t1 = time.perf_counter()
                    if frame is None:
                        break
                    integ.push(frame.points, frame.stamp, frame.times)
                    t2 = time.perf_counter()
                    read.append(t1 - t0)
                    integ_t.append(t2 - t1)
                    clouds.append((frame.points, frame.stamp))
            if core_ms is None:
                tracker = Tracker([RobotModel("turtlebot", 0.36, 0.354, 0.354)], TrackerConfig(profile="paper"))
                core = []
                for pts, st in clouds:
                    t0 = time.perf_counter()
                    tracker.process(pts, st)
                    core.append(time.perf_counter() - t0)
                core_ms = 1000 * np.median(core[2:])
                print(f"  core (tracker, paper profile): {np.mean([len(p) for p, _ in clouds]):.0f} points, "
                      f"median {core_ms:.2f} ms per frame")
            r, g = 1000 * np.median(read[1:]), 1000 * np.median(integ_t[1:])
            print(f"  {fmt:<8} read+decode {r:6.2f} ms, integration {g:5.2f} ms  ->  +{100 * (r + g) / core_ms:5.1f}% "
                  f"of the core's time (+{100 * r / core_ms:.1f}% without integration)")


if __name__ == "__main__":
    main()
