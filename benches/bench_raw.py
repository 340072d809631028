"""Raw ToF data end to end: flying pixels as an unfiltered camera returns them, through a real recording.

For each ToF scenario, writes two organised ROS 2 bags (mcap) as a pico-class camera driver publishes them
(the whole image, NaN for no return): one driver-filtered (5 % of the depth-edge pixels mixed, the library's
cameras) and one raw (a third of them, ``ToFCamera.raw``). Each is tracked with ``track_recording``, as
``rptrack track`` does, in the default profile (flying-pixel filter on), the default profile with the filter
off, and the paper profile. Printed per run: poses, the share of frames with a pose (of the frames in which
the robot is visible), position RMSE of the written (smoothed) trajectory against the truth at each pose's
stamp, and the run's raw-data line (what the range gate and the filter removed). The verdict compares the
raw recording with the filter against the driver-filtered one: at least 95 % of the visible frames tracked
and an RMSE within 1.3 times.

    python benches/bench_raw.py [--scenarios tof_turtlebot_square tof_cart_square] [--duration 20]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from rptrack import TrackerConfig
from rptrack.io import RecordingWarning
from rptrack.io.tum import read_tum
from rptrack.offline import track_recording
from rptrack.sim import ground_truth, iter_frames
from rptrack.sim.bag import write_bag
from rptrack.sim.camera import RAW_MIXED_PIXELS, ToFCamera
from rptrack.sim.scenarios import TOF_MIXED_PIXELS, make_scenario

RUNS = {  # name -> TrackerConfig keyword arguments
    "default": {"profile": "default"},
    "default, filter off": {"profile": "default", "input": {"flying_pixels": "off"}},
    "paper": {"profile": "paper"},
}


def scenario_with(name: str, duration: float | None, mixed: float):
    sc = make_scenario(name, duration=duration)
    sc.cameras = [c.raw(mixed) if isinstance(c, ToFCamera) else c for c in sc.cameras]
    return sc


def measure(sc, bag: Path, run: dict, visible: np.ndarray, stamps: np.ndarray) -> dict:
    out = bag.parent / f"{bag.name}_{len(list(bag.parent.iterdir()))}.tum"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RecordingWarning)
        t0 = time.perf_counter()
        summary = track_recording(bag, [sc.robot.model], out, config=TrackerConfig(**run), velocity=None)
        seconds = time.perf_counter() - t0
    name = sc.robot.model.name
    rows = read_tum(out) if summary.written.get(name) else np.zeros((0, 8))
    if len(rows):
        truth = ground_truth(sc, rows[:, 0])[:, 1:4]
        rmse = float(np.sqrt(np.mean(np.sum((rows[:, 1:4] - truth) ** 2, axis=1))))
    else:
        rmse = float("nan")
    half = 0.5 / sc.rate_hz
    seen = stamps[visible]
    posed = np.zeros(len(seen), bool)
    if len(rows) and len(seen):
        pos = np.clip(np.searchsorted(rows[:, 0], seen), 1, max(len(rows) - 1, 1))
        near = np.minimum(np.abs(rows[np.minimum(pos, len(rows) - 1), 0] - seen), np.abs(rows[pos - 1, 0] - seen))
        posed = near <= half
    return {"poses": len(rows), "tracked": float(posed.mean()) if len(seen) else float("nan"), "rmse": rmse,
            "raw": summary.raw, "seconds": seconds}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", default=["tof_turtlebot_square", "tof_cart_square"])
    ap.add_argument("--duration", type=float, default=None, help="seconds (default: each scenario's own)")
    args = ap.parse_args()
    verdict = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenarios:
            results = {}
            for level, mixed in (("driver-filtered", TOF_MIXED_PIXELS), ("raw", RAW_MIXED_PIXELS)):
                sc = scenario_with(name, args.duration, mixed)
                bag = Path(tmp) / f"{name}_{level}"
                write_bag(sc, bag, "mcap", organised=True)
                frames = [(f.stamp, f.visible) for f in iter_frames(sc, info=True)]
                stamps = np.array([s for s, _ in frames])
                visible = np.array([v for _, v in frames])
                for run_name, run in RUNS.items():
                    r = measure(sc, bag, run, visible, stamps)
                    results[(level, run_name)] = r
                    print(f"{name:<22} {level:<16} {run_name:<20} {r['poses']:4d} poses, tracked "
                          f"{100 * r['tracked']:5.1f}% of {visible.sum()} visible frames, RMSE "
                          f"{100 * r['rmse']:6.2f} cm, {r['seconds']:5.1f} s; {r['raw']}", flush=True)
            base, raw = results[("driver-filtered", "default")], results[("raw", "default")]
            ok = raw["tracked"] >= 0.95 and raw["rmse"] <= 1.3 * base["rmse"]
            verdict.append(f"{name}: raw with the filter tracked {100 * raw['tracked']:.1f}% (>= 95%), RMSE "
                           f"{100 * raw['rmse']:.2f} cm = {raw['rmse'] / base['rmse']:.2f} x the driver-filtered "
                           f"{100 * base['rmse']:.2f} cm (<= 1.3): {'PASS' if ok else 'FAIL'}")
    print("\n".join(verdict))


if __name__ == "__main__":
    main()
