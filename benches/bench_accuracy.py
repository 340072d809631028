"""Accuracy over a fixed set of simulated scenarios, for the `paper` and `default` profiles.

For each scenario and each robot in it, offline (the smoothed trajectory a recording run writes) and live
(the forward filter's poses as `Tracker.process` returns them) separately: the tracked fraction (visible
frames with a pose within half a frame period, over all visible frames from the first frame of the
recording; a robot is visible in a frame when the sensors return at least 20 points on it), RMSE, mean and
max position error against the true box centre at each pose's own stamp, heading error of ground robots,
identity swaps, and the first-pose delay (first pose stamp minus the first visible frame's stamp).
Writes a Markdown table (default docs/accuracy.md) with the command that regenerates it, followed by the
acceptance figures computed from the same run.

Rows named ``SCENARIO+raw`` (issue 13) are single-ToF scenarios whose camera returns raw flying pixels (a third
of its depth-edge pixels, as without the driver's filter, ``ToFCamera.raw``), each image read as `rptrack
track` reads an organised recording (the range gate and the flying-pixel filter of the run's configuration, on
the camera's pixel grid), with the default profile, the default with the filter off, and the paper profile;
their verdict lines compare them with the driver-filtered scenario's default row (whose clouds, as in every
other row, reach the tracker without that read-time filter). They are kept out of the other verdict lines.

    python benches/bench_accuracy.py [--out docs/accuracy.md] [--duration 40] [--scenarios NAME ...]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from accuracy_report import MOVED, RAW, UNSEEN, fit_verdict, raw_verdict, verdict
from rptrack import Tracker, TrackerConfig
from rptrack.io.frames import PixelGrid
from rptrack.pipeline.flying_pixels import RawFilter
from rptrack.sensors.integration import ScanIntegrator
from rptrack.sim import iter_frames, iter_scans
from rptrack.sim.camera import RAW_MIXED_PIXELS

DEFAULT_SET = ("tof_turtlebot_square", "tof_dual_turtlebot", "avia_tello_flight", "avia_x500_flight",
               "spinning_turtlebot_circle", "tof_person_distractor", "tof_stop_and_go", "tof_two_robots",
               "tof_pepper_person", "tof_cart_square", "tof_leave_reenter", "tof_slalom", "tof_turtlebot_pass",
               "tof_three_turtlebots_pass", "tof_standing_start", "tof_never_moves", "spinning_far_turtlebot",
               "avia_tello_flight_fast", "avia_tello_flight_dense", "tof_turtlebot_square+raw", "tof_cart_square+raw",
               "tof_slalom+raw", "avia_x500_flight+mesh", "avia_tello_flight+mesh", "tof_pepper_person+mesh",
               "tof_turtlebots_close_pass", "tof_turtlebots_cross", "tof_three_turtlebots_close", "avia_tello_pair")
MESH = "+mesh"  # a scenario whose robots are given as their meshes (issue 11)
MESH_SCENARIOS = ("avia_x500_flight", "avia_tello_flight", "tof_pepper_person")
RAW_RUNS = {"default": ("default", {}), "default, filter off": ("default", {"input": {"flying_pixels": "off"}}),
            "paper": ("paper", {})}  # row's profile name -> (profile, overrides)
SWAP_DISTANCE = 0.3  # m: a pose this much closer to another robot's truth than to its own is a swap
# --profiles names beyond paper and default: the default profile without the model fit (issue 11's baseline)
PROFILE_LABELS = {"nofit": "default, no fit"}
BASE_PROFILE = {"nofit": "default"}


def profile_overrides(name: str, overrides: dict) -> dict | None:
    """The configuration overrides of a --profiles entry: --set's for the default profile and its variants."""
    if name == "paper":
        return None
    if name == "nofit":
        return {**overrides, "refine": {**overrides.get("refine", {}), "centring": "model"}}
    return overrides


def scenario_set():
    """name -> (factory(duration, seed) -> Scenario, description)."""
    from rptrack.sim.scenarios import SCENARIOS, describe, make_scenario

    out = {name: ((lambda d, s, n=name: make_scenario(n, duration=d, seed=s)), describe(name)) for name in SCENARIOS}
    for name in ("tof_turtlebot_square", "tof_cart_square", "tof_slalom"):
        out[name + RAW] = (lambda d, s, n=name: raw_scenario(make_scenario(n, duration=d, seed=s)),
                           describe(name) + " [raw flying pixels]")
    for name in MESH_SCENARIOS:
        out[name + MESH] = (lambda d, s, n=name: mesh_scenario(make_scenario(n, duration=d, seed=s)),
                            describe(name) + " [the robots' own meshes as models]")
    return out


def mesh_scenario(scenario):
    """``scenario`` tracked with each robot's own surface as its model (``RobotModel.from_triangles`` of the
    simulator's mesh of it, sim/meshes.py) instead of its datasheet box."""
    scenario.mesh_models = True
    return scenario


def raw_scenario(scenario):
    """``scenario`` with its ToF cameras returning raw flying pixels (``ToFCamera.raw``)."""
    scenario.cameras = [c.raw(RAW_MIXED_PIXELS) for c in scenario.cameras]
    return scenario


def read_raw(scenario, frames, config):
    """``(frame, points)`` with each camera's image through :class:`RawFilter` (its position the origin, its
    pixel grid), as `rptrack track` reads an organised recording; the same draws as ``frames``."""
    raw = RawFilter(config)
    for frame, (_, _, scans) in zip(frames, iter_scans(scenario), strict=True):
        keep = np.concatenate([raw.mask(s.points, c.position, PixelGrid(c.height, c.width, s.index), sensor=str(i))
                               for i, (c, s) in enumerate(zip(scenario.cameras, scans, strict=True))])
        yield frame, frame.points[keep]


def actors_of(scenario):
    """The tracked robots of a scenario: (actor, model) pairs, robot 0 first (mesh models for ``+mesh``)."""
    if getattr(scenario, "mesh_models", False):
        from rptrack.sim.meshes import robot_mesh
        from rptrack.types import RobotModel

        return [(a, RobotModel.from_triangles(a.robot.model.name, *robot_mesh(a.robot))) for a in scenario.actors]
    return [(a, a.robot.model) for a in scenario.actors]


def aligned_rmse(est: np.ndarray, truth: np.ndarray) -> float:
    """RMSE after the rigid motion that best maps the estimate onto the truth (Umeyama, no scale): what is
    left when a constant offset and rotation are taken out, as evo's ``--align`` does."""
    if len(est) < 3:
        return float("nan")
    me, mt = est.mean(axis=0), truth.mean(axis=0)
    u, _, vt = np.linalg.svd((truth - mt).T @ (est - me))
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    r = u @ d @ vt
    return rms(np.linalg.norm((est - me) @ r.T + mt - truth, axis=1))


def toward_sensor(scenario, est: np.ndarray, truth: np.ndarray) -> float:
    """Mean horizontal error (m) along the direction from the robot's true position to its nearest sensor:
    > 0 is a pull toward the sensor."""
    if not len(est):
        return float("nan")
    sensors = np.array([c.position for c in scenario.cameras], float)[:, :2]
    ray = sensors[None, :, :] - truth[:, None, :2]
    nearest = ray[np.arange(len(truth)), np.argmin(np.linalg.norm(ray, axis=2), axis=1)]
    nearest /= np.linalg.norm(nearest, axis=1, keepdims=True)
    return float(np.mean(np.sum((est - truth)[:, :2] * nearest, axis=1)))


def yaw_symmetry(model) -> int:
    """Headings a model's box cannot tell apart: 4 for a square footprint, 2 for a rectangular one."""
    return 4 if max(model.length, model.width) / min(model.length, model.width) < 1.1 else 2


def yaw_error(yaw, truth, k: int) -> np.ndarray:
    """Heading error (rad) modulo the model's ``k``-fold symmetry."""
    return np.angle(np.exp(1j * k * (np.asarray(yaw) - np.asarray(truth)))) / k


def rms(x) -> float:
    x = np.asarray(x)
    return float(np.sqrt(np.mean(x**2))) if len(x) else float("nan")




def motion_start(scenario, i: int, stamps) -> float:
    """The first of ``stamps`` (robot i's visible frames) at which robot i stands more than ``MOVED`` from where
    it stood at the first of them, or NaN when it never does."""
    from rptrack.sim import ground_truth

    stamps = np.asarray(stamps, np.float64)
    if not len(stamps):
        return float("nan")
    truth = ground_truth(scenario, stamps, robot=i)[:, 1:4]
    moved = np.linalg.norm(truth - truth[0], axis=1) > MOVED
    return float(stamps[np.argmax(moved)]) if moved.any() else float("nan")




def reacquisition(seen_at, returns_at, pose_at, half_period: float) -> tuple[float, int]:
    """Issue 10 items 5 and 6 for one robot: the longest delay from its reappearance (a visible frame after
    more than ``UNSEEN`` s without one) to its next pose (NaN when it never reappears; inf when no pose
    follows), and the number of poses more than ``UNSEEN`` s from every frame in which it returned any point
    (out of view: a robot a sparse LiDAR returns a few points of in each message is in view, if not visible)."""
    seen_at, pose_at = np.asarray(seen_at, np.float64), np.sort(np.asarray(pose_at, np.float64))
    returns_at = np.asarray(returns_at, np.float64)
    delays = []
    for g in np.flatnonzero(np.diff(seen_at) > UNSEEN) + 1:
        k = np.searchsorted(pose_at, seen_at[g] - half_period - 1e-9)
        delays.append(float(max(pose_at[k] - seen_at[g], 0.0)) if k < len(pose_at) else float("inf"))
    if not len(pose_at):
        invented = 0
    elif not len(returns_at):
        invented = len(pose_at)
    else:
        invented = int(np.sum(np.abs(pose_at[:, None] - returns_at[None, :]).min(axis=1) > UNSEEN + 1e-9))
    return (max(delays) if delays else float("nan")), invented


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
    # Per frame, the box's axis as the minimum-area rectangle and as the fit give it (before the heading is
    # resolved), modulo the model's symmetry: what the fit's yaw adds (issue 11).
    box_axis = [p.extra.get("box_yaw", np.nan) for p in poses]
    fit_axis = [p.extra["fit"]["yaw"] if "fit" in p.extra else np.nan for p in poses]
    k = yaw_symmetry(model)
    axes = not flying and model.shape != "cylinder"  # a round robot's box has no axes to speak of
    axis_box = yaw_error(box_axis, truth[:, 4], k) if len(poses) else np.zeros(0)
    axis_fit = yaw_error(fit_axis, truth[:, 4], k) if len(poses) else np.zeros(0)
    return {
        "switches": switches,
        "aligned": aligned_rmse(est, truth[:, 1:4]), "toward": toward_sensor(scenario, est, truth[:, 1:4]),
        "axis_box": float(np.degrees(rms(axis_box[np.isfinite(axis_box)]))) if axes else float("nan"),
        "axis_fit": float(np.degrees(rms(axis_fit[np.isfinite(axis_fit)]))) if axes else float("nan"),
        "rmse": rms(e), "rmse_xy": rms(np.linalg.norm(d[:, :2], axis=1)),
        "mean": float(e.mean()) if len(e) else float("nan"), "max": float(e.max()) if len(e) else float("nan"),
        "yaw": float(np.degrees(rms(yaw_e[heading_known]))) if not flying else float("nan"),
        "yaw_driving": float(np.degrees(rms(yaw_e[driving & heading_known]))) if not flying else float("nan"),
        "swaps": swaps,
    }


def name_truths(scenario, pairs, trajectories: dict) -> dict[str, int]:
    """Which robot of the scenario each tracked name is measured against: its own, except among identical
    robots, whose names the tracker gives in the order it finds them (``--start-at`` fixes them; the bench
    gives none): there each name takes the truth its whole trajectory lies nearest, one name per truth (the
    least summed mean distance). Identity switches along a trajectory are counted all the same."""
    from rptrack import _core
    from rptrack.sim import ground_truth

    out = {m.name: i for i, (_, m) in enumerate(pairs)}
    groups: dict = {}
    for i, (_, m) in enumerate(pairs):
        groups.setdefault((tuple(np.round(m.dims, 6)), m.shape), []).append(i)
    for members in groups.values():
        if len(members) < 2:
            continue
        cost = np.full((len(members), len(members)), 1e9)
        for a, i in enumerate(members):
            poses = trajectories[pairs[i][1].name]
            if not poses:
                continue
            at = np.array([p.stamp for p in poses])
            est = np.array([p.position for p in poses])
            for b, j in enumerate(members):
                cost[a, b] = float(np.mean(np.linalg.norm(est - ground_truth(scenario, at, robot=j)[:, 1:4], axis=1)))
        rows, cols = _core.linear_sum_assignment(cost)
        for a, b in zip(rows, cols, strict=True):
            out[pairs[members[a]][1].name] = members[b]
    return out


def replay(scenario, tracker, integ=None, raw: bool = False):
    """Every frame of ``scenario`` through ``tracker`` (merged by ``integ`` where given, read as a raw recording
    with ``raw``): the forward filter's poses per robot, which robots each frame shows, the stamp each frame
    was tracked at, and the seconds it all took."""
    live = {name: [] for name in tracker.estimators}  # the forward filter's poses, as a live run publishes them
    visible, stamps = [], []  # per frame: which robots it shows, and the stamp its cloud was tracked at
    counts = []  # per frame: how many returns each robot gave (0: out of view)
    t0 = time.perf_counter()
    frames = iter_frames(scenario, info=True)
    for frame, pts in read_raw(scenario, frames, tracker.config.input) if raw else ((f, f.points) for f in frames):
        stamp, times = frame.stamp, None if raw else frame.times  # each point's time after the stamp
        if integ is not None:
            merged = integ.push(pts, stamp, frame.stamp + frame.times)
            pts, stamp, times = merged.points, merged.stamp, merged.times
        for pose in tracker.process(pts, stamp, times):
            live[pose.robot].append(pose)
        visible.append(frame.visible_robots)
        counts.append(frame.robot_masks.sum(axis=1))
        stamps.append(stamp)
    seconds = time.perf_counter() - t0
    return (live, np.array(visible).reshape(len(stamps), -1), np.array(stamps), seconds,
            np.array(counts).reshape(len(stamps), -1))


def run(scenario, profile: str, overrides: dict | None = None, raw: bool = False) -> tuple[list[dict], float, int]:
    """Tracks one scenario with every robot in it; one stats dict per robot.

    Errors are taken against each robot's truth at the pose's own stamp (for integrated LiDAR clouds, the
    mean measurement time of their points). Offline, the smoothed trajectory is what a user gets; live, the
    forward filter's poses. Each frame counts at the stamp its cloud was tracked at (merged, for integration).
    ``raw``: the frames go through the run's range gate and flying-pixel filter first (:func:`read_raw`).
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
    live, visible, stamps, seconds, counts = replay(scenario, tracker, integ, raw)
    half_period = 0.5 * float(np.median(np.diff(stamps))) if len(stamps) > 1 else 0.0
    results = []
    truth_of = name_truths(scenario, pairs, {m.name: tracker.smoothed(m.name) for m in models})
    for actor, model in pairs:
        i = truth_of[model.name]
        flying = bool(getattr(actor.robot, "flying", False))
        seen = visible[:, i]
        first_seen = stamps[np.argmax(seen)] if seen.any() else float("nan")
        moves_at = motion_start(scenario, i, stamps[seen]) if seen.any() else float("nan")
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
            # From the first visible frame at which the robot has moved (issue 10's live target): the poses
            # before it count as no delay; a robot that never moves has none.
            m["motion_delay"] = (float(max(at.min() - moves_at, 0.0)) if len(at) else float("inf")) \
                if np.isfinite(moves_at) else float("nan")
            m["reacquire"], m["invented"] = reacquisition(stamps[seen], stamps[counts[:, i] > 0], at, half_period)
            st.update({f"{k}_{kind}": v for k, v in m.items()})
        results.append(st)
    return results, seconds, len(stamps)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/accuracy.md"))
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", nargs="*")
    ap.add_argument("--profiles", nargs="*", default=["paper", "default", "nofit"],
                    help="paper, default, nofit (the default profile without the model fit)")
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
    for name in [n for n in names if n.endswith(RAW)]:  # a raw row is compared with its driver-filtered one
        if name[:-len(RAW)] not in names:
            names.insert(names.index(name), name[:-len(RAW)])
    lines = [
        "# Accuracy on simulated recordings",
        "",
        f"Regenerate with `python benches/bench_accuracy.py --duration {args.duration:g} --seed {args.seed}`.",
        "Tracked: share of the frames in which the robot is visible (at least 20 sensor returns on it), from the "
        "first frame of the recording, that have a pose within half a frame period; offline is the smoothed "
        "trajectory a recording run writes, live the forward filter's poses. "
        "Errors are 3-D distances between the published position and the robot's true geometric centre at the "
        "pose's stamp. Yaw (offline): RMS heading error of ground robots modulo the "
        "model's symmetry (90 degrees for a square footprint, 180 for a rectangular one), over all poses and "
        "over those where the robot drives (a round robot's heading cannot be seen while it stands or turns in "
        "place). Swaps (offline): poses nearer "
        f"another robot's truth than their own by more than {100 * SWAP_DISTANCE:.0f} cm; identity switches: "
        "times the robot a pose is clearly nearest changes along the trajectory. Identical robots are named "
        "in the order the tracker finds them (no --start-at here): each name is measured against the robot "
        "its whole trajectory lies nearest, one name per robot. Aligned RMSE: after the rigid motion that "
        "best maps the trajectory onto the truth (evo's --align). Toward the sensor: the mean horizontal "
        "error along the direction to the nearest sensor (> 0: pulled toward it). Box axis: the per-frame "
        "axis of the minimum-area rectangle and of the model fit against the true heading, modulo the "
        "model's symmetry (box robots). 'default, no fit' is the default profile with refine.centring = "
        "'model' (the model-aware box without the model fit). Rows SCENARIO+raw: raw flying pixels; "
        "SCENARIO+mesh: the robots' own meshes as their models. First pose: seconds "
        "from the first frame in which the robot is visible to its first pose; the live one is also counted from "
        "the first visible frame at which the robot has moved (a verdict line below).",
        "",
        "| scenario | robot | profile | tracked offline / live | RMSE offline / live (cm) | aligned RMSE (cm) "
        "| toward the sensor (mm) | horizontal RMSE (cm) "
        "| mean (cm) | max (cm) | yaw RMS (deg): all / driving | box axis RMS (deg): min-area / fit "
        "| swaps / identity switches | first pose after first visible (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    results, raw_results = {}, {}
    for name in names:
        if name not in scenarios:
            sys.exit(f"unknown scenario {name!r}; choose from {', '.join(scenarios)}")
        factory, desc = scenarios[name]
        raw = name.endswith(RAW)
        runs = {PROFILE_LABELS.get(p, p): (BASE_PROFILE.get(p, p), profile_overrides(p, overrides))
                for p in args.profiles}
        if raw:  # --set overrides the default profile here too, section by section
            runs = {k: (p, {sec: {**overrides.get(sec, {}), **o.get(sec, {})} for sec in {*overrides, *o}}
                        if p == "default" else o) for k, (p, o) in RAW_RUNS.items() if p in args.profiles}
        for profile, (base_profile, settings) in runs.items():
            per_robot, seconds, n = run(factory(args.duration, args.seed), base_profile, settings, raw=raw)
            for st in per_robot:
                (raw_results if raw else results)[(name, st["robot"], profile)] = st
                yaw = "-" if st["flying"] else f"{st['yaw_offline']:.1f} / {st['yaw_driving_offline']:.1f}"
                axis = "-" if not np.isfinite(st["axis_box_live"]) else \
                    f"{st['axis_box_live']:.1f} / {st['axis_fit_live']:.1f}"
                row = (f"| {name} | {st['robot']} | {profile} | {100 * st['tracked_offline']:.1f}% / "
                       f"{100 * st['tracked_live']:.1f}% | {100 * st['rmse_offline']:.2f} / "
                       f"{100 * st['rmse_live']:.2f} | {100 * st['aligned_offline']:.2f} "
                       f"| {1000 * st['toward_offline']:+.1f} "
                       f"| {100 * st['rmse_xy_offline']:.2f} | {100 * st['mean_offline']:.2f} "
                       f"| {100 * st['max_offline']:.2f} | {yaw} | {axis} "
                       f"| {st['swaps_offline']} / {st['switches_offline']} | {st['delay_offline']:.2f} |")
                lines.append(row)
                print(row, f"  ({n} frames in {seconds:.1f} s; {desc})", flush=True)
    verdicts = [*verdict(results), *fit_verdict(results, scenarios), *raw_verdict(results, raw_results)]
    lines += ["", *verdicts]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(verdicts))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
