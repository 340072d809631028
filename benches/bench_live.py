"""Live replay: latency and dropped frames for each sensor kind at 1x, 5x and 20x, and the fastest rate
without drops.

Writes simulated recordings (a Livox-Avia-like rosette at 10 Hz tracked with `--integrate 0.2`, two
pico-Monstar-like ToF cameras at 5 Hz, a 32-beam spinning LiDAR at 10 Hz) and replays each through the
live path as `rptrack live` runs it (reader thread, drop-oldest queue of 2, default profile, the sensors as
viewpoints, no history for an offline fill), and one ToF camera at about 79k points
(the frames bench_threads and bench_recording use). The target on the 2-core machine: no frame dropped at
1x and p99 latency below one sensor period; issue 12's: p99 at 1x at most 30 ms.

    python benches/bench_live.py [--duration 10] [--rates 1 5 20]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from rptrack import Tracker, TrackerConfig
from rptrack.live import LiveTracker, ReplaySource
from rptrack.sim.bag import write_bag
from rptrack.sim.scenarios import make_scenario

KINDS = [("rosette LiDAR 10 Hz, --integrate 0.2", "avia_x500_flight", 0.2, {}),
         ("dual ToF 5 Hz", "tof_dual_turtlebot", None, {}),
         ("ToF 5 Hz, about 79k points", "tof_turtlebot_square", None, {"resolution": (375, 306)}),
         ("spinning LiDAR 10 Hz", "spinning_turtlebot_circle", None, {})]
TARGET_P99 = 0.030  # s: issue 12's live target at 1x for 5 Hz ToF and 10 Hz LiDAR


def replay(bag: Path, model, rate: float, integrate):
    src, topics, poses, _ = ReplaySource.open(bag, rate=rate, all_topics=True)
    # As `rptrack live` makes it: the sensors as viewpoints, no history kept for an offline fill.
    tracker = Tracker([model], TrackerConfig(), viewpoints=[p[:3, 3] for p in poses.values()] or None, history=False)
    runner = LiveTracker(tracker, src, topics, poses, integrate=integrate)
    return runner.run()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[1.0, 5.0, 20.0])
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for label, name, integrate, kwargs in KINDS:
            sc = make_scenario(name, duration=args.duration, **kwargs)
            bag = Path(tmp) / name
            write_bag(sc, bag, "mcap")
            period = 1.0 / sc.rate_hz
            print(f"{label} ({name}, {sc.n_frames} messages, period {1000 * period:.0f} ms)")
            fastest = None
            for rate in sorted(set(args.rates) | {2.0, 10.0, 40.0}):
                st = replay(bag, sc.robot.model, rate, integrate)
                ok = st.dropped == 0
                if ok:
                    fastest = rate
                if rate in args.rates:
                    budget = period / rate
                    print(f"  {rate:>5g}x: {st.processed:4d} processed, {st.dropped:3d} dropped, latency p50 "
                          f"{1000 * st.percentile(50):6.1f} ms, p99 {1000 * st.percentile(99):6.1f} ms, max "
                          f"{1000 * max(st.latencies, default=np.nan):6.1f} ms; p99 / period "
                          f"{st.percentile(99) / budget:.2f}")
                if rate == 1.0:
                    p99 = st.percentile(99)
                    print(f"         p99 at 1x {1000 * p99:.1f} ms against the target of {1000 * TARGET_P99:.0f} ms: "
                          f"{'met' if p99 <= TARGET_P99 else 'missed'}")
            print(f"  fastest rate without drops (of 1, 2, 5, 10, 20, 40x): {fastest:g}x" if fastest else
                  "  drops even at the slowest rate tried")


if __name__ == "__main__":
    main()
