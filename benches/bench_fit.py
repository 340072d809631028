"""The model fit against the model-aware box, by range (1-6 m) and by range noise, in the same run.

A ToF camera 1 m high looks along a corridor at a robot driving 0.4 m circles whose centre is RANGE metres
away: a Turtlebot (a cylinder) and a 0.7 x 0.4 x 0.3 m cart (a box). Each is tracked with the default
profile twice, with ``refine.centring="model"`` (the model's box laid against the seen faces) and ``"fit"``
(the model's surface fitted to the points). Printed per run: offline (smoothed) and live (forward filter)
RMSE against the true centre at each pose's stamp, the mean horizontal offset toward the camera (> 0: the
pull toward the sensor), and for the cart the per-frame yaw error of the minimum-area rectangle and of the
fit (modulo 180 degrees: the box's axis, before the heading is resolved). Then the same at 3 m with the
camera's range noise scaled by 0.5 to 4.

    python benches/bench_fit.py [--duration 12] [--ranges 1 2 3 4 5 6] [--noise 0.5 1 2 4] [--out docs/fit.md]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_accuracy import rms, toward_sensor, yaw_error  # noqa: E402  (the accuracy bench's metrics)
from rptrack import Tracker, TrackerConfig  # noqa: E402
from rptrack.sim import ground_truth, iter_frames  # noqa: E402
from rptrack.sim.camera import ToFCamera  # noqa: E402
from rptrack.sim.paths import PATHS  # noqa: E402
from rptrack.sim.recording import Scenario  # noqa: E402
from rptrack.sim.scene import Robot, Room  # noqa: E402

CAMERA = (0.2, 3.0, 1.0)
ROBOTS = {"turtlebot": Robot.turtlebot(), "cart": Robot.box((0.7, 0.4, 0.3), "cart")}


def scenario(robot: Robot, distance: float, noise_scale: float, duration: float) -> Scenario:
    centre = (CAMERA[0] + distance, CAMERA[1])
    cam = ToFCamera.pico_monstar(CAMERA, (centre[0], centre[1], 0.15), (352, 287), max_range=distance + 2.0)
    cam = dataclasses.replace(cam, noise_rel=cam.noise_rel * noise_scale, noise_abs=cam.noise_abs * noise_scale)
    room = Room(size=(distance + 2.0, 6.0, 2.8), door=None, furniture=())
    return Scenario(room=room, cameras=[cam], robot=robot, path=PATHS["circle"](center=centre, radius=0.4,
                    initial_wait=0.5), rate_hz=5.0, duration=duration, seed=1, name=f"{robot.name}_{distance:g}m")


def metrics(sc: Scenario, poses) -> dict:
    at = np.array([p.stamp for p in poses])
    if not len(at):
        return {"rmse": math.nan, "toward": math.nan, "n": 0}
    gt = ground_truth(sc, at)
    est = np.array([p.position for p in poses])
    return {"rmse": rms(np.linalg.norm(est - gt[:, 1:4], axis=1)), "toward": toward_sensor(sc, est, gt[:, 1:4]),
            "n": len(at), "gt": gt}


def axis_error(yaw, truth) -> np.ndarray:
    """Yaw error (deg) modulo 180 degrees: a rectangle's axis."""
    return np.degrees(yaw_error(yaw, truth, 2))


def run(robot_name: str, distance: float, noise_scale: float, duration: float) -> dict:
    out = {}
    for centring in ("model", "fit"):
        sc = scenario(ROBOTS[robot_name], distance, noise_scale, duration)
        tracker = Tracker([sc.robot.model], TrackerConfig(refine={"centring": centring, "sensor": "tof"}),
                          viewpoints=[c.position for c in sc.cameras])
        live = []
        for points, stamp in iter_frames(sc):
            live += tracker.process(points, stamp)
        off = metrics(sc, tracker.smoothed(sc.robot.name))
        on = metrics(sc, live)
        row = {"offline": off["rmse"], "live": on["rmse"], "toward": off["toward"], "poses": off["n"]}
        if robot_name == "cart" and on["n"]:
            box = axis_error([p.extra["box_yaw"] for p in live], on["gt"][:, 4])
            fitted = [p.extra["fit"]["yaw"] if "fit" in p.extra else np.nan for p in live]
            fit = axis_error(fitted, on["gt"][:, 4])
            row["yaw_box"] = float(np.sqrt(np.mean(box**2)))
            row["yaw_fit"] = float(np.sqrt(np.nanmean(fit**2))) if np.isfinite(fit).any() else math.nan
        out[centring] = row
    return out


def line(label: str, res: dict) -> str:
    m, f = res["model"], res["fit"]
    text = (f"| {label} | {100 * m['offline']:.2f} / {100 * m['live']:.2f} | {100 * f['offline']:.2f} / "
            f"{100 * f['live']:.2f} | {1000 * m['toward']:+.1f} | {1000 * f['toward']:+.1f} | {f['poses']} |")
    if "yaw_box" in f:
        text += f" {f['yaw_box']:.2f} / {f['yaw_fit']:.2f} |"
    else:
        text += " - |"
    return text


HEADER = ("| run | model-aware box: RMSE offline / live (cm) | fit: RMSE offline / live (cm) "
          "| offset toward the camera, box (mm) | offset, fit (mm) | poses "
          "| cart axis yaw RMS, min-area / fit (deg) |\n"
          "|---|---|---|---|---|---|---|")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=12.0)
    ap.add_argument("--ranges", type=float, nargs="*", default=[1, 2, 3, 4, 5, 6])
    ap.add_argument("--noise", type=float, nargs="*", default=[0.5, 1, 2, 4])
    ap.add_argument("--out", type=Path, default=None, help="also write the table here (Markdown)")
    args = ap.parse_args()
    lines = ["# Model fit by range and range noise", "",
             f"Regenerate with `python benches/bench_fit.py --duration {args.duration:g} --out {args.out}` "
             "(see its docstring).", "",
             *HEADER.split("\n")]
    print(HEADER)
    worst = {}
    for robot in ROBOTS:
        for d in args.ranges:
            res = run(robot, d, 1.0, args.duration)
            lines.append(line(f"{robot} at {d:g} m", res))
            print(lines[-1], flush=True)
            worst[(robot, d)] = res
        for k in args.noise:
            res = run(robot, 3.0, k, args.duration)
            lines.append(line(f"{robot} at 3 m, noise x{k:g}", res))
            print(lines[-1], flush=True)
    ratios = [r["fit"]["offline"] / r["model"]["offline"] for r in worst.values()]
    lines += ["", f"Fit / model-aware box offline RMSE over the range runs: median {np.median(ratios):.2f}, "
              f"worst {max(ratios):.2f}."]
    print(lines[-1])
    if args.out is not None:
        args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
