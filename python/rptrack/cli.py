"""The ``rptrack`` command line."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from rptrack import __version__

app = typer.Typer(
    help="Marker-free ground-truth trajectories of robots and drones from LiDAR / ToF point clouds.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain click help: typer's rich panels label every flag (and --help) "<bool>"
)


def fail(message: str, code: int = 2):
    """A user mistake: one line on stderr and a non-zero exit, no traceback."""
    typer.echo(f"rptrack: error: {message}", err=True)
    raise typer.Exit(code)


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Folder for the trajectory, ground truth and plot.")] = Path("rptrack-demo"),
    profile: Annotated[str, typer.Option(help="Configuration profile: paper or default.")] = "default",
    duration: Annotated[float, typer.Option(help="Seconds of simulated recording.")] = 24.0,
    seed: Annotated[int, typer.Option(help="Random seed of the simulation.")] = 0,
    view: Annotated[bool, typer.Option("--view", help="Show clouds, boxes and tracks live (needs rerun-sdk).")] = False,
    save_view: Annotated[Path | None, typer.Option(help="Write the 3-D view to this .rrd file instead.")] = None,
):
    """Simulate a Turtlebot in a ToF-camera lab, track it and compare with the ground truth."""
    from rptrack import RobotModel, Tracker, TrackerConfig
    from rptrack.diagnostics import RunDiagnostics
    from rptrack.eval import evaluate
    from rptrack.io.tum import TumWriter, write_tum
    from rptrack.offline import FORWARD_NOTE, write_smoothed
    from rptrack.plot import plot_trajectory
    from rptrack.sim import ground_truth, iter_frames, turtlebot_scenario

    if profile not in ("paper", "default"):
        fail(f"--profile must be 'paper' or 'default', got {profile!r}")
    if not (math.isfinite(duration) and duration > 0):
        fail(f"--duration must be a positive number of seconds, got {duration:g}")
    scenario = turtlebot_scenario("square", duration=duration, resolution=(352, 287), seed=seed)
    viewer = None
    if view or save_view is not None:
        from rptrack.viz import RerunView, ViewUnavailable

        try:
            viewer = RerunView("rptrack demo", save=save_view)
        except ViewUnavailable as e:
            fail(str(e))
    model = RobotModel("turtlebot", 0.36, 0.354, 0.354)
    cfg = TrackerConfig(profile=profile)
    tracker = Tracker([model], cfg, viewpoints=[c.position for c in scenario.cameras])
    diag = RunDiagnostics([model], cfg)
    typer.echo(f"rptrack {__version__} demo: a Turtlebot driving a square, seen by a 352x287 ToF camera at 5 Hz "
               f"for {duration:g} s (profile {profile})")
    times, n_points = [], []
    t_start = time.perf_counter()
    writer = TumWriter(out / "estimate.tum", title=f"rptrack {__version__} demo: robot turtlebot, frame world")
    try:
        for frame in iter_frames(scenario, info=True):
            points, stamp = frame.points, frame.stamp
            t0 = time.perf_counter()
            poses = tracker.process(points, stamp)
            times.append(time.perf_counter() - t0)
            n_points.append(len(points))
            diag(stamp, tracker, poses)
            if viewer is not None:
                viewer.frame(stamp, tracker, poses, truth=frame.pose)
            for pose in poses:
                writer.write(pose)
    except KeyboardInterrupt:
        kept = writer.close(note=f"interrupted (Ctrl-C): {FORWARD_NOTE} up to here")
        where = f"{writer.path} keeps the {writer.count} {FORWARD_NOTE}" if kept else "nothing written"
        typer.echo(f"rptrack: interrupted; {where}", err=True)
        raise typer.Exit(130) from None
    typer.echo(f"frames: {len(times)} ({np.mean(n_points):.0f} points each), tracking {1000 * np.median(times):.1f} ms "
               f"per frame (median), {time.perf_counter() - t_start:.1f} s in all with the simulation")
    if not writer.count:
        writer.discard()
        typer.echo("accuracy: no pose to compare (nothing written)")
        for line in diag.reasons(model.name, 0):
            typer.echo(f"  why: {line}")
        return
    smoothed = tracker.smoothed(model.name)  # the forward filter's poses, smoothed (default profile)
    written = [writer.path]
    if cfg.motion.filter and cfg.motion.smooth:
        write_smoothed(writer, model.name, smoothed, out / "estimate.velocity.csv", "csv", "world")
        written.append(out / "estimate.velocity.csv")
    else:
        writer.close()
    est = np.array([[p.stamp, *p.position, p.yaw] for p in smoothed]).reshape(-1, 5)
    gt = ground_truth(scenario)
    write_tum(out / "ground_truth.tum", gt)
    acc = evaluate(est, gt, tolerance=1e-3)
    figures = f"RMSE {100 * acc.rmse:.2f} cm, tracked {100 * acc.tracked_fraction:.0f}%"
    plot_trajectory(est, gt, acc.stamps, acc.errors, out / "trajectory.png", title="rptrack demo: Turtlebot, square",
                    robot="turtlebot", summary=figures)
    written += [out / "ground_truth.tum", out / "trajectory.png"]
    typer.echo(f"accuracy: {acc.summary()}")
    typer.echo(f"first pose {est[0, 0] - gt[0, 0]:.1f} s into the recording (the robot must move, then be "
               f"seen for {cfg.tracking.validation_time:g} s)")
    for line in diag.reasons(model.name, len(est)):
        typer.echo(f"  why: {line}")
    typer.echo(f"wrote {', '.join(map(str, written))}")


@app.command()
def track(
    input: Annotated[Path, typer.Argument(help="A ROS 1 .bag, ROS 2 bag folder, .mcap, or a folder of "
                                          ".pcd/.ply/.npy frames.", show_default=False, metavar="INPUT")],
    model: Annotated[list[str], typer.Option("--model", "-m", metavar="MODEL", help="Robot to track: a name "
                                             "from `rptrack models`, or L,W,H in metres (NAME=L,W,H to name "
                                             "it). Repeat for several robots.", show_default=False)],
    out: Annotated[Path, typer.Option("--out", "-o", help="TUM trajectory to write (one file per robot "
                                      "when several: OUT_name.tum).")] = Path("trajectory.tum"),
    topic: Annotated[list[str] | None, typer.Option("--topic", "-t", metavar="TOPIC", help="PointCloud2 topic; "
                                                    "repeat for several sensors (the first is the main one).")] = None,
    all_topics: Annotated[bool, typer.Option("--all-topics", help="Use every PointCloud2 topic.")] = False,
    integrate: Annotated[float | None, typer.Option(help="Merge each message with the last S seconds of "
                                                    "messages (partial-scan LiDARs, e.g. 0.2 for a "
                                                    "Livox).")] = None,
    extrinsics: Annotated[Path | None, typer.Option(help="YAML file with a pose per sensor frame_id.")] = None,
    save_extrinsics: Annotated[Path | None, typer.Option(help="Write the (refined) sensor poses here.")] = None,
    up: Annotated[str | None, typer.Option(help="The main sensor's up axis, x, y, z, -x, -y or -z, where its "
                                           "floor is found (no --extrinsics, no /tf_static world): replaces the "
                                           "search, e.g. -y for a camera's optical frame, -z for a sensor "
                                           "hung upside down.")] = None,
    config: Annotated[Path | None, typer.Option(help="TOML configuration file.")] = None,
    profile: Annotated[str | None, typer.Option(help="paper (the reference) or default.")] = None,
    start: Annotated[float | None, typer.Option(help="Skip the first S seconds.")] = None,
    duration: Annotated[float | None, typer.Option(help="Track only S seconds.")] = None,
    tolerance: Annotated[float, typer.Option(help="Stamp tolerance for matching sensors (s).")] = 0.05,
    progress: Annotated[bool, typer.Option(help="Show a progress bar.")] = True,
    velocity: Annotated[str, typer.Option(help="Velocity side output beside each TUM file (OUT.velocity.csv): "
                                          "csv, json or none. Needs the motion filter (default profile).")] = "csv",
):
    """Track robots through a recording and write their trajectories as TUM files (for evo)."""
    from pydantic import ValidationError

    from rptrack import TrackerConfig
    from rptrack.io import RecordingError
    from rptrack.models import parse_model
    from rptrack.offline import SetupError, TrackSummary, track_recording
    from rptrack.sensors.extrinsics import ExtrinsicsError

    if profile is not None and profile not in ("paper", "default"):
        fail(f"--profile must be 'paper' or 'default', got {profile!r}")
    check_tolerance(tolerance, "between the sensors' stamps")
    check_up(up, extrinsics)
    for name, value in (("--start", start), ("--duration", duration)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            fail(f"{name} must be 0 or more seconds, got {value}")
    if integrate is not None and not integrate > 0:
        fail(f"--integrate must be a positive number of seconds, got {integrate}")
    if velocity not in ("csv", "json", "none"):
        fail(f"--velocity must be csv, json or none, got {velocity!r}")
    try:
        models = [parse_model(m) for m in model]
    except ValueError as e:
        fail(str(e))
    if len({m.name for m in models}) != len(models):
        fail("each --model needs its own name: use NAME=L,W,H for custom dimensions")
    try:
        if config is not None:
            if not config.is_file():
                fail(f"{config}: no such configuration file")
            cfg = TrackerConfig.from_toml(config, profile=profile)
        else:
            cfg = TrackerConfig(profile=profile or "default")
    except ValidationError as e:
        first = e.errors()[0]
        fail(f"{config}: {'.'.join(str(p) for p in first['loc'])}: {first['msg']}")
    except (OSError, ValueError) as e:
        fail(f"{config}: {e}")
    summary = TrackSummary()
    try:
        track_recording(input, models, out, topics=topic, all_topics=all_topics, integrate=integrate,
                        extrinsics=extrinsics, save_extrinsics=save_extrinsics, config=cfg, start=start,
                        duration=duration, tolerance=tolerance, progress=progress and sys.stderr.isatty(),
                        velocity=None if velocity == "none" else velocity, summary=summary, up=up)
    except KeyboardInterrupt:
        typer.echo("rptrack: interrupted; " + "; ".join(summary.kept_lines()), err=True)
        raise typer.Exit(130) from None
    except (RecordingError, SetupError, ExtrinsicsError) as e:
        for line in summary.kept_lines() if any(summary.written.values()) else []:
            typer.echo(line)  # stdout: the error stays the one line on stderr
        fail(str(e))
    for line in summary.lines():
        typer.echo(line)


@app.command()
def live(
    source: Annotated[str, typer.Argument(help="A recording to replay in real time (any `track` input), or "
                                          "ros2:/TOPIC for a live ROS 2 PointCloud2 topic.", show_default=False,
                                          metavar="SOURCE")],
    model: Annotated[list[str], typer.Option("--model", "-m", metavar="MODEL", help="Robot(s) to track, as for "
                                             "`track`.", show_default=False)],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="TUM file(s) written as poses come, with the "
                                             "forward filter's velocities beside them (OUT.velocity.csv).")] = None,
    rate: Annotated[float, typer.Option(help="Replay speed: 1.0 is real time, 5 five times faster.")] = 1.0,
    topic: Annotated[list[str] | None, typer.Option("--topic", "-t", metavar="TOPIC", help="PointCloud2 topic(s) "
                                                    "of the recording.")] = None,
    all_topics: Annotated[bool, typer.Option("--all-topics", help="Use every PointCloud2 topic.")] = False,
    integrate: Annotated[float | None, typer.Option(help="Scan integration window (s).")] = None,
    extrinsics: Annotated[Path | None, typer.Option(help="YAML file with a pose per sensor frame_id.")] = None,
    up: Annotated[str | None, typer.Option(help="The main sensor's up axis, x, y, z, -x, -y or -z, where its "
                                           "floor is found (no --extrinsics, no /tf_static world): replaces the "
                                           "search, e.g. -y for a camera's optical frame, -z for a sensor "
                                           "hung upside down.")] = None,
    profile: Annotated[str | None, typer.Option(help="paper or default.")] = None,
    max_pending: Annotated[int, typer.Option(help="Frames allowed to wait for the tracker; older ones are "
                                             "dropped.")] = 2,
    view: Annotated[bool, typer.Option("--view", help="Live 3-D view (needs rerun-sdk).")] = False,
    ros2_publish: Annotated[bool, typer.Option("--ros2-publish", help="Publish PoseStamped and a box Marker "
                                               "per robot (needs rclpy).")] = False,
    foxglove: Annotated[int | None, typer.Option(help="Serve the view to Foxglove on this WebSocket port "
                                                 "(needs foxglove-sdk), e.g. 8765.")] = None,
):
    """Track a live stream (or a recording replayed in real time), reporting latency and dropped frames."""
    from rptrack import Tracker, TrackerConfig
    from rptrack.io import RecordingError
    from rptrack.io.velocity import velocity_path
    from rptrack.live import LiveTracker, ReplaySource
    from rptrack.live.sinks import FoxgloveSink, RerunSink, Ros2PoseSink, TumSink, VelocitySink
    from rptrack.models import parse_model
    from rptrack.offline import SetupError, output_paths
    from rptrack.sensors.extrinsics import Extrinsics, ExtrinsicsError

    if profile is not None and profile not in ("paper", "default"):
        fail(f"--profile must be 'paper' or 'default', got {profile!r}")
    if not rate > 0:
        fail(f"--rate must be positive, got {rate}")
    check_up(up, extrinsics)
    if up is not None and source.startswith("ros2:"):
        fail("--up is for finding the floor in a recording; a ros2: stream needs --extrinsics for a z-up frame")
    try:
        models = [parse_model(m) for m in model]
        ext = Extrinsics.load(extrinsics) if extrinsics is not None else None
    except (ValueError, ExtrinsicsError) as e:
        fail(str(e))
    if len({m.name for m in models}) != len(models):
        fail("each --model needs its own name: use NAME=L,W,H for custom dimensions")
    sinks = []
    try:
        if source.startswith("ros2:"):
            from rptrack.live.sources import Ros2Source

            name = source[len("ros2:"):]
            src = Ros2Source(name)
            topics = [name]
            poses = {}
            frame = ext.frame if ext is not None else "the sensor's frame"
            if ext is not None:
                poses = {name: next(iter(ext.poses.values()))}
        else:
            src, topics, poses, frame = ReplaySource.open(source, rate, topic, all_topics, ext, up=up,
                                                          report=typer.echo)
        if out is not None:
            tum_paths = output_paths(out, models)
            sinks.append(TumSink(tum_paths, header=f"rptrack {__version__} live", frame=frame))
            if TrackerConfig(profile=profile or "default").motion.filter:
                sinks.append(VelocitySink({n: velocity_path(p, "csv") for n, p in tum_paths.items()}, frame))
        if view:
            sinks.append(RerunSink())
        if ros2_publish:
            sinks.append(Ros2PoseSink(frame.split(" ")[0], [m.name for m in models]))
        if foxglove is not None:
            fox = FoxgloveSink(frame.split(" ")[0], port=foxglove)
            sinks.append(fox)
            typer.echo(f"Foxglove: connect to ws://127.0.0.1:{fox.port}")
    except (RecordingError, SetupError, ExtrinsicsError, RuntimeError, ImportError) as e:
        for sink in sinks:  # outputs opened before the failure leave nothing behind
            getattr(sink, "discard", lambda: None)()
        fail(f"{e}: install rerun-sdk for --view" if isinstance(e, ImportError) else str(e))
    viewpoints = [p[:3, 3] for p in poses.values()] or None
    tracker = Tracker(models, TrackerConfig(profile=profile or "default"), viewpoints=viewpoints, history=False)
    from rptrack.diagnostics import RunDiagnostics, plural

    diag = RunDiagnostics(models, tracker.config)
    sinks.append(diag)
    how = "live" if source.startswith("ros2:") else f"replay at {rate:g}x"
    typer.echo(f"tracking {', '.join(topics)} ({how}), poses in frame {frame}; Ctrl-C to stop")

    def status(stats):
        typer.echo("  " + stats.line(), err=True)

    runner = LiveTracker(tracker, src, topics, poses, integrate=integrate, sinks=sinks, max_pending=max_pending,
                         on_status=status)
    try:
        stats = runner.run()
    except KeyboardInterrupt:
        stats = runner.stats
        typer.echo("stopped (Ctrl-C); the files below are complete", err=True)
    except RecordingError as e:
        fail(str(e))
    typer.echo("summary: " + stats.line())
    files = {s.__class__.__name__: s for s in sinks if isinstance(s, (TumSink, VelocitySink))}
    tum, vel = files.get("TumSink"), files.get("VelocitySink")
    for m in models:
        n = diag.poses[m.name]
        line = f"{m.name}: {plural(n, 'pose')}"
        if tum is not None:
            path = tum.writers[m.name].path
            line += f" -> {path}" if tum.writers[m.name].count else f" -> nothing written ({path} is left as it was)"
            if vel is not None and vel.writers[m.name].count:
                line += f" (velocities: {vel.writers[m.name].path})"
        typer.echo(line)
        for why in diag.reasons(m.name, n):
            typer.echo(f"  why: {why}")


@app.command()
def simulate(
    scenario: Annotated[str | None, typer.Argument(help="Scenario name (see --list).", show_default=False,
                                                   metavar="SCENARIO")] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder to write into.")] = Path("rptrack-sim"),
    format: Annotated[str, typer.Option("--format", help="mcap or sqlite3 (ROS 2), or ros1 (.bag).")] = "mcap",
    duration: Annotated[float | None, typer.Option(help="Seconds to simulate (default: the scenario's).")] = None,
    seed: Annotated[int, typer.Option(help="Random seed (noise, random paths).")] = 0,
    realdata: Annotated[Path | None, typer.Option(help="Folder with the motion-capture flights (tiers_mocap_gt/"
                                                  "*.csv) that the avia_*_flight scenarios replay; default "
                                                  "$RPTRACK_REALDATA, else shared/realdata beside the checkout "
                                                  "or the working directory.", metavar="DIR")] = None,
    list_: Annotated[bool, typer.Option("--list", help="List the scenarios and exit.")] = False,
):
    """Write a simulated recording (PointCloud2 per sensor, /tf_static, ground truth as TUM)."""
    import json

    from rptrack.sim.bag import FORMATS, ground_truth_names, write_bag
    from rptrack.sim.scenarios import MOCAP_ABSENT, SCENARIOS, describe, make_scenario

    if list_ or scenario is None:
        for name in SCENARIOS:
            typer.echo(f"{name:<28}{describe(name)}")
        if scenario is None and not list_:
            fail("give a scenario name (listed above)")
        return
    if scenario not in SCENARIOS:
        fail(f"unknown scenario {scenario!r}; `rptrack simulate --list` shows them")
    if format not in FORMATS:
        fail(f"--format must be one of {', '.join(FORMATS)}, got {format!r}")
    if duration is not None and not duration > 0:
        fail(f"--duration must be positive, got {duration}")
    flights = scenario.endswith("_flight") and scenario != "avia_random_flight"
    if realdata is not None:
        if not flights:
            fail(f"--realdata is for the scenarios that replay a motion-capture flight, not {scenario}")
        if not realdata.is_dir():
            fail(f"--realdata {realdata}: no such folder")
    sc = make_scenario(scenario, duration=duration, seed=seed, **({"root": realdata} if realdata else {}))
    if MOCAP_ABSENT in sc.description:
        typer.echo(f"rptrack: warning: {sc.description.split('[', 1)[1].rstrip(']')}; give --realdata DIR",
                   err=True)
    out.mkdir(parents=True, exist_ok=True)
    bag = out / ("recording.bag" if format == "ros1" else "recording")
    if bag.exists():
        fail(f"{bag} exists already; choose another --out")
    t0 = time.perf_counter()
    info = write_bag(sc, bag, format)
    # Beside the bag: ground_truth.tum for one robot, ground_truth_<name>.tum per robot for several.
    gts = [out / f"{stem}.tum" for stem in ground_truth_names(sc)]
    for src, gt in zip(info["ground_truths"].values(), gts, strict=True):
        src.replace(gt)
    models = sc.models
    robots = [{"name": m.name, "length": m.length, "width": m.width, "height": m.height, "ground_truth": str(gt)}
              for m, gt in zip(models, gts, strict=True)]
    integrate = getattr(sc, "integrate", None)
    if len(models) == 1:
        model_args = f"--model {models[0].length:g},{models[0].width:g},{models[0].height:g}"
    else:  # one named model per robot; track then writes OUT_<name>.tum for each
        model_args = " ".join(f"--model {m.name}={m.length:g},{m.width:g},{m.height:g}" for m in models)
    cmd = (f"rptrack track {bag} --all-topics {model_args}"
           + (f" --integrate {integrate:g}" if integrate else "") + f" --out {out / 'estimate.tum'}")
    desc = {
        "scenario": scenario, "description": sc.description, "seed": seed, "duration_s": sc.duration,
        "frames": int(sc.n_frames), "rate_hz": sc.rate_hz, "format": format, "recording": str(bag),
        "ground_truth": str(gts[0]), "robot": {k: v for k, v in robots[0].items() if k != "ground_truth"},
        "robots": robots, "integrate_s": integrate, "world_frame": info["world_frame"],
        "sensors": [{"topic": t, "frame_id": f, "kind": type(c).__name__,
                     "world_T_sensor": np.round(p, 9).tolist()}
                    for t, f, c, p in zip(info["topics"], info["frame_ids"], sc.cameras, info["true_poses"],
                                          strict=True)],
        "track_with": cmd,
    }
    (out / "scenario.json").write_text(json.dumps(desc, indent=2) + "\n", encoding="utf-8")
    typer.echo(f"{scenario}: {sc.description}")
    typer.echo(f"wrote {bag} ({sc.n_frames} frames, {len(sc.cameras)} sensor(s)) in {time.perf_counter() - t0:.1f} s,"
               f" {', '.join(map(str, gts))} and {out / 'scenario.json'}")
    typer.echo(f"track it with: {cmd}")


@app.command()
def models():
    """List the built-in robot models with their datasheet dimensions."""
    from rptrack.models import describe, library

    typer.echo(f"{'name':<20}{'length':>8}{'width':>8}{'height':>8}  description")
    for name, m in library().items():
        typer.echo(f"{name:<20}{m.length:>8.3f}{m.width:>8.3f}{m.height:>8.3f}  {describe(name)}")
    typer.echo("\nUse --model NAME, or --model L,W,H (metres) for any other robot.")


def check_up(up: str | None, extrinsics):
    """--up names one of the six axes, and only where the floor is searched (not with --extrinsics)."""
    from rptrack.sensors.floor import parse_up

    try:
        parse_up(up)
    except ValueError as e:
        fail(f"--up: {e}")
    if up is not None and extrinsics is not None:
        fail("--up is for finding the floor under a sensor without a pose; --extrinsics gives the poses: use one")


def check_tolerance(tolerance: float, what: str):
    """A stamp tolerance must be a finite number of seconds, zero (exact stamps) or more."""
    if not (math.isfinite(tolerance) and tolerance >= 0):
        fail(f"--tolerance must be 0 or more seconds ({what}), got {tolerance}")


def check_plot_path(plot: Path):
    """The plot's suffix picks its format: refuse one matplotlib cannot write before any work is done."""
    if plot.suffix.lower().lstrip(".") not in PLOT_FORMATS:
        fail(f"--plot {plot}: give a file ending in {', '.join('.' + f for f in PLOT_FORMATS)}")


PLOT_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg")


@app.command("eval")
def eval_cmd(
    estimate: Annotated[Path, typer.Argument(help="Estimated trajectory (TUM).", metavar="ESTIMATE")],
    ground_truth: Annotated[Path, typer.Argument(help="Ground-truth trajectory (TUM).", metavar="GROUND_TRUTH")],
    tolerance: Annotated[float, typer.Option(help="Largest stamp difference for a match (s).")] = 0.02,
    align: Annotated[bool, typer.Option("--align", "-a", help="Fit the estimate to the ground truth by a rigid "
                                        "transform first (as evo_ape -a).")] = False,
    symmetry: Annotated[float, typer.Option(help="Heading errors modulo this many degrees: 360 (default) "
                                            "compares full headings, 180 forgives a box's front/back, 90 a "
                                            "square's sides.", metavar="DEG")] = 360.0,
    plot: Annotated[Path | None, typer.Option(help="Write a plot here (.png, .pdf, .svg).")] = None,
):
    """Compare an estimated trajectory with ground truth: RMSE, mean, max, heading, tracked fraction.

    The tracked fraction is over the time the ground truth covers (an estimate stands for its own frame),
    so 100 Hz motion capture against a 5 Hz estimate is fair; poses are matched to ground-truth stamps
    within --tolerance for the errors, as evo_ape does.
    """
    from rptrack.eval import evaluate, identity_rotations
    from rptrack.io.tum import read_comments, read_tum

    check_tolerance(tolerance, "between an estimate and a ground-truth stamp")
    if not (math.isfinite(symmetry) and 0 < symmetry <= 360):
        fail(f"--symmetry must be in (0, 360] degrees, got {symmetry}")
    if plot is not None:
        check_plot_path(plot)
    for p in (estimate, ground_truth):
        if not p.is_file():
            fail(f"{p}: no such file")
    try:
        est, gt = read_tum(estimate), read_tum(ground_truth)
    except (ValueError, UnicodeDecodeError) as e:
        fail(str(e))
    for path, rows in ((estimate, est), (ground_truth, gt)):
        if len(rows) == 0:
            fail(f"{path}: the file has no poses (only comments or nothing)")
    comments = read_comments(estimate)
    # rptrack marks a heading it did not observe with the identity quaternion, and says so in the header.
    marked = any(c.startswith("quaternion: the heading") for c in comments)
    observed = ~identity_rotations(est) if marked else None
    acc = evaluate(est, gt, tolerance=tolerance, align=align, heading_symmetry=symmetry, heading_mask=observed)
    if acc.n_matched == 0:
        span = f"{est[:, 0].min():.3f}-{est[:, 0].max():.3f} s vs {gt[:, 0].min():.3f}-{gt[:, 0].max():.3f} s"
        fail(f"no estimate within {tolerance:g} s of a ground-truth stamp ({span}): are both in the same time base?")
    typer.echo(acc.summary())
    if not acc.heading_n and observed is not None and not observed.any():
        typer.echo(f"heading: not observed in {estimate} (identity quaternions; see its header)")
    if plot is not None:
        from rptrack.plot import plot_trajectory

        robot = next((c.split("robot ", 1)[1].split(",")[0] for c in comments if "robot " in c), "")
        rmse = f"RMSE {100 * acc.rmse:.2f} cm, tracked {100 * acc.tracked_fraction:.0f}%"
        if acc.heading_n:
            rmse += f", heading RMSE {math.degrees(acc.heading_rmse):.1f} deg"
        plot_trajectory(est, gt, acc.stamps, acc.errors, plot, title=f"{estimate.name} vs {ground_truth.name}",
                        robot=robot, summary=rmse)
        typer.echo(f"wrote {plot}")


@app.callback(invoke_without_command=True)
def _root(version: Annotated[bool, typer.Option("--version", help="Print the version and exit.")] = False):
    if version:
        typer.echo(__version__)
        raise typer.Exit()


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings as one line each ("rptrack: warning: ..."), without the source line Python adds."""
    print(f"rptrack: warning: {message}", file=file or sys.stderr)


def main():
    import warnings

    warnings.showwarning = _one_line_warning
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("rptrack: interrupted", err=True)  # track, live and demo say which files they kept
        sys.exit(130)
    except OSError as e:  # an output path that cannot be written, a disk that is full, ...
        where = f"{e.filename}: " if e.filename else ""
        typer.echo(f"rptrack: error: {where}{e.strerror or e}", err=True)
        sys.exit(1)


if __name__ == "__main__":
    main()
