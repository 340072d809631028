"""Accuracy over a fixed set of simulated scenarios, for the `paper` and `default` profiles.

For each scenario: tracked fraction (of the frames where the robot is visible, after the first 4 s that
a robot needs to move and be validated), RMSE, mean and max position error, and the delay of the first
pose after the robot starts to move. Writes a Markdown table (default docs/accuracy.md) with the command
that regenerates it.

    python benches/bench_accuracy.py [--out docs/accuracy.md] [--duration 40] [--scenarios NAME ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from rptrack import Tracker, TrackerConfig
from rptrack.sensors.integration import ScanIntegrator
from rptrack.sim import iter_frames

SETTLE = 4.0  # s after which every frame with the robot in view counts
DEFAULT_SET = ("tof_turtlebot_square", "tof_dual_turtlebot", "avia_tello_flight", "avia_x500_flight",
               "spinning_turtlebot_circle", "tof_person_distractor", "tof_stop_and_go")


def scenario_set():
    """name -> (factory(duration, seed) -> Scenario, description). The library when there is one."""
    try:
        from rptrack.sim.scenarios import SCENARIOS, describe, make_scenario
    except ImportError:
        from rptrack.sim import turtlebot_scenario

        return {
            "tof_turtlebot_square": (lambda d, s: turtlebot_scenario("square", duration=d, seed=s),
                                     "ToF camera, Turtlebot driving a square"),
            "tof_dual_turtlebot": (lambda d, s: turtlebot_scenario("square", duration=d, seed=s, n_cameras=2),
                                   "two ToF cameras, Turtlebot square"),
            "tof_stop_and_go": (lambda d, s: turtlebot_scenario("stop_and_go", duration=d, seed=s),
                                "ToF camera, Turtlebot stopping for 12 s"),
        }
    return {name: ((lambda d, s, n=name: make_scenario(n, duration=d, seed=s)), describe(name)) for name in SCENARIOS}


def model_of(scenario):
    robot = scenario.robot
    return robot.model


def run(scenario, profile: str):
    """Tracks one scenario; errors are taken against the truth at each pose's own stamp (for integrated
    LiDAR clouds, the mean measurement time of their points)."""
    from rptrack.sim import ground_truth

    model = model_of(scenario)
    tracker = Tracker([model], TrackerConfig(profile=profile))
    window = getattr(scenario, "integrate", None)
    integ = ScanIntegrator(window) if window else None
    poses, visible, stamps = {}, [], []
    t0 = time.perf_counter()
    for frame in iter_frames(scenario, info=True):
        pts, stamp = frame.points, frame.stamp
        if integ is not None:
            pts, stamp = integ.push(pts, stamp, frame.stamp + frame.times)
        for pose in tracker.process(pts, stamp):
            poses[frame.stamp] = pose
        visible.append(frame.visible)
        stamps.append(frame.stamp)
    seconds = time.perf_counter() - t0
    stamps = np.array(stamps)
    considered = np.array(visible) & (stamps >= stamps[0] + SETTLE)
    got = np.array([s in poses for s in stamps])
    tracked = (got & considered).sum() / max(considered.sum(), 1)
    keys = sorted(poses)
    if keys:
        at = np.array([poses[k].stamp for k in keys])
        truth = ground_truth(scenario, at)
        d = np.array([poses[k].position for k in keys]) - truth[:, 1:4]
    else:
        d = np.zeros((0, 3))
    e = np.linalg.norm(d, axis=1)
    moving = scenario.path.moving(stamps - scenario.start_stamp)
    start = stamps[np.argmax(moving)] if moving.any() else stamps[0]
    delay = (keys[0] - start) if keys else float("nan")

    def rms(x):
        return float(np.sqrt(np.mean(x**2))) if len(x) else float("nan")

    stats = {"tracked": tracked, "rmse": rms(e), "rmse_xy": rms(np.linalg.norm(d[:, :2], axis=1)),
             "mean": float(e.mean()) if len(e) else float("nan"), "max": float(e.max()) if len(e) else float("nan")}
    return stats, delay, seconds, len(stamps)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/accuracy.md"))
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", nargs="*")
    args = ap.parse_args()
    scenarios = scenario_set()
    names = args.scenarios or [n for n in DEFAULT_SET if n in scenarios] or list(scenarios)
    lines = [
        "# Accuracy on simulated recordings",
        "",
        f"Regenerate with `python benches/bench_accuracy.py --duration {args.duration:g} --seed {args.seed}`.",
        f"Tracked: share of the frames with the robot in view (after the first {SETTLE:g} s) that got a pose.",
        "Errors are 3-D distances between the published position and the robot's true geometric centre.",
        "",
        "| scenario | profile | tracked | RMSE (cm) | horizontal RMSE (cm) | mean (cm) | max (cm) | first pose after "
        "start (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    summary = {}
    for name in names:
        if name not in scenarios:
            sys.exit(f"unknown scenario {name!r}; choose from {', '.join(scenarios)}")
        factory, desc = scenarios[name]
        for profile in ("paper", "default"):
            st, delay, seconds, n = run(factory(args.duration, args.seed), profile)
            summary[(name, profile)] = st["rmse"]
            row = (f"| {name} | {profile} | {100 * st['tracked']:.1f}% | {100 * st['rmse']:.2f} | "
                   f"{100 * st['rmse_xy']:.2f} | {100 * st['mean']:.2f} | {100 * st['max']:.2f} | {delay:.1f} |")
            lines.append(row)
            print(row, f"  ({n} frames in {seconds:.1f} s; {desc})", flush=True)
    for profile in ("paper", "default"):
        vals = [v for (n, p), v in summary.items() if p == profile and np.isfinite(v)]
        lines.append(f"\nMean RMSE, {profile}: {100 * np.mean(vals):.2f} cm" if vals else "")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
