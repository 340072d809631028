"""Accuracy over a fixed set of simulated scenarios, for the `paper` and `default` profiles.

For each scenario and each robot in it, offline (the smoothed trajectory a recording run writes) and live
(the forward filter's poses as `Tracker.process` returns them) separately: the tracked fraction (visible
frames with a pose within half a frame period, over all visible frames from the first frame of the
recording; a robot is visible in a frame when the sensors return more than 20 points on it), RMSE, mean and
max position error against the true box centre at each pose's own stamp, heading error of ground robots,
identity swaps, and the first-pose delay (first pose stamp minus the first visible frame's stamp).
Writes a Markdown table (default docs/accuracy.md) with the command that regenerates it, followed by the
acceptance figures computed from the same run.

    python benches/bench_accuracy.py [--out docs/accuracy.md] [--duration 40] [--scenarios NAME ...]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from rptrack import Tracker, TrackerConfig
from rptrack.sensors.integration import ScanIntegrator
from rptrack.sim import iter_frames

DEFAULT_SET = ("tof_turtlebot_square", "tof_dual_turtlebot", "avia_tello_flight", "avia_x500_flight",
               "spinning_turtlebot_circle", "tof_person_distractor", "tof_stop_and_go", "tof_two_robots",
               "tof_pepper_person", "tof_cart_square", "tof_leave_reenter", "tof_slalom", "tof_turtlebot_pass",
               "tof_three_turtlebots_pass", "tof_standing_start", "tof_never_moves", "spinning_far_turtlebot",
               "avia_tello_flight_fast", "avia_tello_flight_dense", "tof_turtlebots_close_pass", "tof_turtlebots_cross",
               "tof_three_turtlebots_close", "avia_tello_pair")
SWAP_DISTANCE = 0.3  # m: a pose this much closer to another robot's truth than to its own is a swap


def scenario_set():
    """name -> (factory(duration, seed) -> Scenario, description)."""
    from rptrack.sim.scenarios import SCENARIOS, describe, make_scenario

    return {name: ((lambda d, s, n=name: make_scenario(n, duration=d, seed=s)), describe(name)) for name in SCENARIOS}


def actors_of(scenario):
    """The tracked robots of a scenario: (actor, model) pairs, robot 0 first."""
    return [(a, a.robot.model) for a in scenario.actors]


def yaw_symmetry(model) -> int:
    """Headings a model's box cannot tell apart: 4 for a square footprint, 2 for a rectangular one."""
    return 4 if max(model.length, model.width) / min(model.length, model.width) < 1.1 else 2


def yaw_error(yaw, truth, k: int) -> np.ndarray:
    """Heading error (rad) modulo the model's ``k``-fold symmetry."""
    return np.angle(np.exp(1j * k * (np.asarray(yaw) - np.asarray(truth)))) / k


def rms(x) -> float:
    x = np.asarray(x)
    return float(np.sqrt(np.mean(x**2))) if len(x) else float("nan")


def pose_metrics(scenario, pairs, i: int, poses, flying: bool, model) -> dict:
    """Errors of one robot's ``poses`` against its truth at each pose's own stamp, heading errors and swaps."""
    from rptrack.sim import ground_truth

    at = np.array([p.stamp for p in poses])
    est = np.array([p.position for p in poses]).reshape(-1, 3)
    truth = ground_truth(scenario, at, robot=i)
    d = est - truth[:, 1:4]
    e = np.linalg.norm(d, axis=1)
    swaps = 0
    for j in range(len(pairs)):
        if j != i and len(at):
            other = ground_truth(scenario, at, robot=j)[:, 1:4]
            swaps += int(np.sum(np.linalg.norm(est - other, axis=1) + SWAP_DISTANCE < e))
    yaw_e = yaw_error([p.yaw for p in poses], truth[:, 4], yaw_symmetry(model)) if len(poses) else np.zeros(0)
    heading_known = np.isfinite(yaw_e)  # a heading not (yet) observed is not a heading error
    # While the robot drives (not standing or turning in place): a round robot's heading is visible only then.
    if len(at):
        h = 0.02
        ahead, behind = ground_truth(scenario, at + h, robot=i), ground_truth(scenario, at - h, robot=i)
        driving = np.linalg.norm((ahead - behind)[:, 1:3], axis=1) / (2 * h) > 0.05
    else:
        driving = np.zeros(0, bool)
    # Identity switches: the robot a pose is clearly nearest (by SWAP_DISTANCE) changes along the trajectory.
    # Unlike swaps, this does not depend on which name a tracker gave which of several identical robots.
    switches = 0
    if len(pairs) > 1 and len(at):
        dist = np.stack([np.linalg.norm(est - ground_truth(scenario, at, robot=j)[:, 1:4], axis=1)
                         for j in range(len(pairs))])
        current = int(np.argmin(dist[:, 0]))
        for k in range(1, len(at)):
            nearest = int(np.argmin(dist[:, k]))
            if dist[nearest, k] + SWAP_DISTANCE < dist[current, k]:
                switches += 1
                current = nearest
    return {
        "switches": switches,
        "rmse": rms(e), "rmse_xy": rms(np.linalg.norm(d[:, :2], axis=1)),
        "mean": float(e.mean()) if len(e) else float("nan"), "max": float(e.max()) if len(e) else float("nan"),
        "yaw": float(np.degrees(rms(yaw_e[heading_known]))) if not flying else float("nan"),
        "yaw_driving": float(np.degrees(rms(yaw_e[driving & heading_known]))) if not flying else float("nan"),
        "swaps": swaps,
    }


def run(scenario, profile: str, overrides: dict | None = None) -> tuple[list[dict], float, int]:
    """Tracks one scenario with every robot in it; one stats dict per robot.

    Errors are taken against each robot's truth at the pose's own stamp (for integrated LiDAR clouds, the
    mean measurement time of their points). Offline, the smoothed trajectory is what a user gets; live, the
    forward filter's poses. Each frame counts at the stamp its cloud was tracked at (merged, for integration).
    """
    pairs = actors_of(scenario)
    models = [m for _, m in pairs]
    viewpoints = [np.asarray(c.position, np.float64) for c in scenario.cameras]
    overrides = dict(overrides or {})
    if profile == "default":  # the sensor kind a user states, for the model fit's noise model
        kinds = [c.kind for c in scenario.cameras]
        overrides["refine"] = {"sensor": max(set(kinds), key=kinds.count), **overrides.get("refine", {})}
    tracker = Tracker(models, TrackerConfig(profile=profile, **overrides), viewpoints=viewpoints)
    window = getattr(scenario, "integrate", None)
    integ = ScanIntegrator(window) if window else None
    live = {m.name: [] for m in models}  # the forward filter's poses, as a live run publishes them
    visible, stamps = [], []  # per frame: which robots it shows, and the stamp its cloud was tracked at
    t0 = time.perf_counter()
    for frame in iter_frames(scenario, info=True):
        pts, stamp = frame.points, frame.stamp
        if integ is not None:
            pts, stamp = integ.push(pts, stamp, frame.stamp + frame.times)
        for pose in tracker.process(pts, stamp):
            live[pose.robot].append(pose)
        visible.append(frame.visible_robots)
        stamps.append(stamp)
    seconds = time.perf_counter() - t0
    stamps, visible = np.array(stamps), np.array(visible).reshape(len(stamps), -1)
    half_period = 0.5 * float(np.median(np.diff(stamps))) if len(stamps) > 1 else 0.0
    results = []
    for i, (actor, model) in enumerate(pairs):
        flying = bool(getattr(actor.robot, "flying", False))
        seen = visible[:, i]
        first_seen = stamps[np.argmax(seen)] if seen.any() else float("nan")
        st = {"robot": model.name, "flying": flying}
        for kind, poses in (("offline", tracker.smoothed(model.name)), ("live", live[model.name])):
            m = pose_metrics(scenario, pairs, i, poses, flying, model)
            at = np.array([p.stamp for p in poses])
            if len(at):
                nearest = np.min(np.abs(stamps[:, None] - at[None, :]), axis=1)
                covered = nearest <= half_period + 1e-9
            else:
                covered = np.zeros(len(stamps), bool)
            m["tracked"] = float((covered & seen).sum() / max(seen.sum(), 1))
            m["delay"] = float(at.min() - first_seen) if len(at) and seen.any() else float("nan")
            st.update({f"{k}_{kind}": v for k, v in m.items()})
        results.append(st)
    return results, seconds, len(stamps)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/accuracy.md"))
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", nargs="*")
    ap.add_argument("--profiles", nargs="*", default=["paper", "default"])
    ap.add_argument("--set", nargs="*", default=[], metavar="SECTION.KEY=VALUE",
                    help="override the default profile, e.g. tracking.validation_time=1.0 (for experiments)")
    args = ap.parse_args()
    overrides: dict = {}
    for item in args.set:
        key, value = item.split("=", 1)
        section, field_ = key.split(".", 1)
        if value.lower() in ("none", "null"):
            parsed = None
        else:
            try:
                parsed = json.loads(value)
            except json.JSONDecodeError:
                parsed = value  # a bare string, e.g. clusters.box_method=pca
        overrides.setdefault(section, {})[field_] = parsed
    scenarios = scenario_set()
    names = args.scenarios or [n for n in DEFAULT_SET if n in scenarios] or list(scenarios)
    lines = [
        "# Accuracy on simulated recordings",
        "",
        f"Regenerate with `python benches/bench_accuracy.py --duration {args.duration:g} --seed {args.seed}`.",
        "Tracked: share of the frames in which the robot is visible (more than 20 sensor returns on it), from the "
        "first frame of the recording, that have a pose within half a frame period; offline is the smoothed "
        "trajectory a recording run writes, live the forward filter's poses. "
        "Errors are 3-D distances between the published position and the robot's true geometric centre at the "
        "pose's stamp. Yaw (offline): RMS heading error of ground robots modulo the "
        "model's symmetry (90 degrees for a square footprint, 180 for a rectangular one), over all poses and "
        "over those where the robot drives (a round robot's heading cannot be seen while it stands or turns in "
        "place). Swaps (offline): poses nearer "
        f"another robot's truth than their own by more than {100 * SWAP_DISTANCE:.0f} cm; identity switches: "
        "times the robot a pose is clearly nearest changes along the trajectory (for identical robots, whose "
        "names a tracker gives in the order it finds them). First pose: seconds "
        "from the first frame in which the robot is visible to its first pose.",
        "",
        "| scenario | robot | profile | tracked offline / live | RMSE offline / live (cm) | horizontal RMSE (cm) "
        "| mean (cm) | max (cm) | yaw RMS (deg): all / driving | swaps / identity switches "
        "| first pose after first visible (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    results = {}
    for name in names:
        if name not in scenarios:
            sys.exit(f"unknown scenario {name!r}; choose from {', '.join(scenarios)}")
        factory, desc = scenarios[name]
        for profile in args.profiles:
            per_robot, seconds, n = run(factory(args.duration, args.seed), profile,
                                        overrides if profile == "default" else None)
            for st in per_robot:
                results[(name, st["robot"], profile)] = st
                yaw = "-" if st["flying"] else f"{st['yaw_offline']:.1f} / {st['yaw_driving_offline']:.1f}"
                row = (f"| {name} | {st['robot']} | {profile} | {100 * st['tracked_offline']:.1f}% / "
                       f"{100 * st['tracked_live']:.1f}% | {100 * st['rmse_offline']:.2f} / "
                       f"{100 * st['rmse_live']:.2f} "
                       f"| {100 * st['rmse_xy_offline']:.2f} | {100 * st['mean_offline']:.2f} "
                       f"| {100 * st['max_offline']:.2f} | {yaw} | {st['swaps_offline']} / {st['switches_offline']} "
                       f"| {st['delay_offline']:.2f} |")
                lines.append(row)
                print(row, f"  ({n} frames in {seconds:.1f} s; {desc})", flush=True)
    lines += ["", *verdict(results)]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(verdict(results)))
    print(f"wrote {args.out}")


def verdict(results: dict) -> list[str]:
    """The acceptance figures, computed from this run's rows (offline unless said)."""
    def of(profile):
        return {(n, r): st for (n, r, p), st in results.items() if p == profile}

    paper, default = of("paper"), of("default")
    out = []
    common = [k for k in default if k in paper and np.isfinite(paper[k]["rmse_offline"])
              and np.isfinite(default[k]["rmse_offline"])]
    if common:
        pm, dm = (np.mean([prof[k]["rmse_offline"] for k in common]) for prof in (paper, default))
        out.append(f"- Mean RMSE over the {len(common)} rows both profiles track: paper {100 * pm:.2f} cm, default "
                   f"{100 * dm:.2f} cm ({100 * (1 - dm / pm):.0f}% lower).")
    lost = [k for k in default if k in paper and not np.isfinite(paper[k]["rmse_offline"])
            and np.isfinite(default[k]["rmse_offline"])]
    for name, robot in lost:
        out.append(f"- {name}, {robot}: the paper profile never tracks it; default RMSE "
                   f"{100 * default[(name, robot)]['rmse_offline']:.2f} cm.")
    for field, what in (("yaw_offline", "all poses"), ("yaw_driving_offline", "while driving")):
        yaws = [(st[field], key) for key, st in default.items() if not st["flying"] and np.isfinite(st[field])]
        if yaws:
            worst, key = max(yaws)
            within = sum(y <= 5.0 for y, _ in yaws)
            out.append(f"- Yaw RMS of ground robots, default, {what}: {within}/{len(yaws)} within 5 deg, at most "
                       f"{worst:.1f} deg ({key[0]}, {key[1]}), mean {np.mean([y for y, _ in yaws]):.1f} deg.")
    for kind in ("offline", "live"):
        tracked = [(st[f"tracked_{kind}"], key) for key, st in default.items()]
        if tracked:
            worst, key = min(tracked)
            within = sum(t >= 0.97 for t, _ in tracked)
            out.append(f"- Tracked fraction of visible frames, default, {kind}: {within}/{len(tracked)} robots at "
                       f"97% or more, lowest {100 * worst:.1f}% ({key[0]}, {key[1]}), mean "
                       f"{100 * np.mean([t for t, _ in tracked]):.1f}%.")
        delays = [(st[f"delay_{kind}"], key) for key, st in default.items() if np.isfinite(st[f"delay_{kind}"])]
        if delays:
            worst, key = max(delays)
            within = sum(d <= 0.3 for d, _ in delays)
            out.append(f"- First pose after first visibility, default, {kind}: {within}/{len(delays)} robots within "
                       f"0.3 s, worst {worst:.2f} s ({key[0]}, {key[1]}).")
    swaps = sum(st["swaps_offline"] for st in default.values())
    switches = sum(st["switches_offline"] for st in default.values())
    out.append(f"- Swapped poses, default, offline: {swaps} over all scenarios; identity switches: {switches}.")
    return out


if __name__ == "__main__":
    main()
