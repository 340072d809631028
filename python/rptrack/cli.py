"""The ``rptrack`` command line."""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from rptrack import __version__
from rptrack.cli_common import (  # noqa: F401  (PLOT_FORMATS: rptrack.cli's before the split)
    PLOT_FORMATS,
    PlainHelp,
    Quiet,
    Verbose,
    check_plot_path,
    check_tolerance,
    check_up,
    fail,
    note,
    result,
    set_output,
    warn,
)
from rptrack.cli_common import quiet as quiet_now
from rptrack.cli_demo import demo
from rptrack.cli_eval import eval_cmd
from rptrack.cli_simulate import simulate

app = typer.Typer(
    help="Marker-free ground-truth trajectories of robots and drones from LiDAR / ToF point clouds.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain click help: typer's rich panels label every flag (and --help) "<bool>"
)
app.command("demo", cls=PlainHelp)(demo)


@app.command(cls=PlainHelp)
def track(
    inputs: Annotated[list[str], typer.Argument(
        help="Recordings: ROS 1 .bag, ROS 2 bag folders, .mcap/.db3, folders of .pcd/.ply/.npy frames; folders "
             "of recordings (searched recursively), quoted patterns ('data/**/*.bag') and @LIST (a file naming one "
             "per line) track a whole dataset: "
             "one results folder per recording under --out, and a table over them.", show_default=False,
        metavar="INPUT")],
    model: Annotated[list[str], typer.Option("--model", "-m", metavar="MODEL", help="Robot to track: a name "
                                             "from `rptrack models`, L,W,H in metres (NAME=L,W,H to name it; "
                                             "D,H for a round robot), "
                                             "or the robot's mesh (NAME=robot.stl, .obj, .ply; robot.stl@mm "
                                             "in millimetres). Repeat for several robots; NAME:3 for three of "
                                             "one model (NAME_1..NAME_3).", show_default=False)],
    out: Annotated[Path | None, typer.Option("--out", "-o", metavar="PATH", show_default=False, help=(
        "One recording: the TUM trajectory to write, one file per robot when several (OUT_name.tum) "
        "[default: trajectory.tum]. A dataset: the results folder, OUT/RECORDING/ROBOT.tum, "
        "summary.json, config.toml each, and OUT/summary.md/.csv [default: rptrack-results]; a PATH ending "
        "in / gives one recording that layout too."))] = None,
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", metavar="N", show_default=False, help=(
        "Recordings tracked at once in a dataset, one process each [default: the number of cores]."))] = None,
    ground_truth: Annotated[Path | None, typer.Option("--ground-truth", metavar="DIR", show_default=False, help=(
        "A dataset's ground-truth folder: TUM files matched by recording and robot name, evaluated into the "
        "table (see `rptrack eval`) [default: the ground_truth*.tum beside each recording, if any]."))] = None,
    topic: Annotated[list[str] | None, typer.Option("--topic", "-t", metavar="TOPIC", help="PointCloud2 topic; "
                                                    "repeat for several sensors (the first is the main one) "
                                                    "[default: the only one].", show_default=False)] = None,
    all_topics: Annotated[bool, typer.Option("--all-topics", help="Use every PointCloud2 topic.")] = False,
    integrate: Annotated[float | None, typer.Option(metavar="S", show_default=False, help=(
        "Merge each message with the last S seconds of messages (partial-scan LiDARs, e.g. 0.2 for a Livox) "
        "[default: no merging]."))] = None,
    extrinsics: Annotated[Path | None, typer.Option(metavar="FILE", show_default=False, help=(
        "YAML file with a pose per sensor frame_id [default: /tf_static, else the floor under the main "
        "sensor]."))] = None,
    save_extrinsics: Annotated[Path | None, typer.Option(metavar="FILE", show_default=False, help=(
        "Write the (refined) sensor poses here (one recording) [default: not written]."))] = None,
    up: Annotated[str | None, typer.Option(metavar="AXIS", show_default=False, help=(
        "The main sensor's up axis, x, y, z, -x, -y or -z, where its floor is found (no --extrinsics, no "
        "/tf_static world): replaces the search, e.g. -y for a camera's optical frame, -z for a sensor hung "
        "upside down [default: searched]."))] = None,
    config: Annotated[Path | None, typer.Option(metavar="FILE", show_default=False, help=(
        "TOML configuration file (a dataset run writes the one it used to OUT/RECORDING/config.toml) "
        "[default: the profile's values]."))] = None,
    profile: Annotated[str | None, typer.Option(metavar="NAME", show_default=False, help=(
        "paper (the reference) or default [default: the config file's, else default]."))] = None,
    start: Annotated[float | None, typer.Option(metavar="S", show_default=False, help=(
        "Skip the first S seconds [default: 0]."))] = None,
    start_at: Annotated[list[str] | None, typer.Option("--start-at", metavar="NAME=X,Y", show_default=False, help=(
        "Where robot NAME starts (m, output frame): tells identical robots apart; repeat per robot "
        "[default: named in the order found]."))] = None,
    duration: Annotated[float | None, typer.Option(metavar="S", show_default=False, help=(
        "Track only S seconds [default: to the end]."))] = None,
    tolerance: Annotated[float, typer.Option(metavar="S", help=(
        "Largest stamp difference, in seconds, between the sensors' messages merged into one frame."))] = 0.05,
    progress: Annotated[bool, typer.Option(help="Show a progress bar on a terminal (one recording).")] = True,
    velocity: Annotated[str, typer.Option(metavar="FORMAT", help=(
        "Velocity side output beside each TUM file (OUT.velocity.csv): csv, json or none. Needs the motion "
        "filter (default profile)."))] = "csv",
    view: Annotated[bool, typer.Option("--view", help=(
        "Show what the tracker saw in a rerun viewer as it runs: points by ground/background/foreground, "
        "every cluster with its shape error and whether it was accepted, tracks, robots, trajectories, "
        "sensors (needs rerun-sdk: pip install 'rptrack[view]'; one recording)."))] = False,
    rrd: Annotated[Path | None, typer.Option(metavar="FILE", show_default=False, help=(
        "Write that view to an .rrd file instead, for the rerun viewer later (`rerun FILE.rrd`) "
        "[default: none]."))] = None,
    threads: Annotated[int | None, typer.Option(metavar="N", show_default=False, help=(
        "Threads of the per-point kernels; 1 runs single-threaded; the poses do not depend on it [default: "
        "every core; a dataset run with --jobs J: cores / J each]."))] = None,
    quiet: Quiet = False,
    verbose: Verbose = 0,
):
    """Track robots through recordings and write their trajectories as TUM files (for evo).

    One recording gives one TUM file per robot. Several, a folder of them or a pattern make a dataset run:
    --jobs processes, one results folder per recording, a table over all of them (OUT/summary.md, .csv)
    written as each finishes, with the accuracy where a ground truth is found; a recording that fails is
    reported in the table and the others go on.
    """
    from pydantic import ValidationError

    from rptrack import TrackerConfig
    from rptrack.cli_fleet import parse_start_at
    from rptrack.inputs import default_jobs, find_recordings
    from rptrack.models import parse_models
    from rptrack.tracking.fleet import check_starts

    set_output(quiet, verbose)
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
    if jobs is not None and jobs < 1:
        fail(f"--jobs must be 1 or more, got {jobs}")
    if threads is not None and not 1 <= threads <= 256:
        fail(f"--threads must be 1 to 256, got {threads}")
    try:
        models = parse_models(model)
    except ValueError as e:
        fail(str(e))
    if len({m.name for m in models}) != len(models):
        fail("each --model needs its own name: use NAME=L,W,H for custom dimensions")
    try:
        starts = check_starts(parse_start_at(start_at), models)
    except ValueError as e:
        fail(str(e))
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
    found = find_recordings(inputs)
    layout = out is not None and (str(out).endswith(("/", "\\")) or out.is_dir())
    if threads is not None:
        cfg.threads = threads
    elif found.many or layout:  # --jobs processes share the cores
        cfg.threads = max(1, (os.cpu_count() or 1) // (jobs or default_jobs()))
    options = dict(topics=topic, all_topics=all_topics, integrate=integrate, extrinsics=extrinsics, start=start,
                   duration=duration, tolerance=tolerance, velocity=None if velocity == "none" else velocity, up=up)
    if found.many or layout:
        for flag, given in (("--view", view), ("--rrd", rrd), ("--save-extrinsics", save_extrinsics),
                            ("--start-at", starts)):
            if given:
                fail(f"{flag} is for one recording; track that one on its own to see it")
        from rptrack.cli_dataset import run_dataset

        return run_dataset(found, out or Path("rptrack-results"), models, cfg, options,
                           jobs or default_jobs(), ground_truth)
    if found.missing:
        fail(f"{found.missing[0][0]}: {found.missing[0][1]}")
    if ground_truth is not None:
        fail("--ground-truth is for a dataset run; for one recording use `rptrack eval TRAJECTORY GROUND_TRUTH`")
    _track_one(found.recordings[0], models, out or Path("trajectory.tum"), cfg, {**options, "starts": starts},
               save_extrinsics, progress and not quiet and sys.stderr.isatty(), view, rrd)


def _track_one(path: Path, models, out: Path, cfg, options: dict, save_extrinsics, progress: bool, view: bool,
               rrd: Path | None):
    """``rptrack track`` of one recording into ``out`` (see :func:`rptrack.offline.track_recording`)."""
    from rptrack.diagnostics import plural
    from rptrack.io import RecordingError
    from rptrack.offline import SetupError, TrackSummary, track_recording
    from rptrack.sensors.extrinsics import ExtrinsicsError

    sinks = []
    if view or rrd is not None:
        from rptrack.viz import RerunView, ViewError

        try:
            sinks.append(RerunView(f"rptrack track {path.name}", save=rrd))
        except ViewError as e:
            fail(str(e))
    summary = TrackSummary()
    try:
        track_recording(path, models, out, save_extrinsics=save_extrinsics, config=cfg, progress=progress,
                        summary=summary, sinks=sinks, **options)
    except KeyboardInterrupt:
        typer.echo("rptrack: interrupted; " + "; ".join(summary.kept_lines()), err=True)
        raise typer.Exit(130) from None
    except (RecordingError, SetupError, ExtrinsicsError) as e:
        for line in summary.kept_lines() if any(summary.written.values()) else []:
            result(line)  # stdout: the error stays the one line on stderr
        fail(str(e))
    finally:
        for sink in sinks:
            sink.close()
    if quiet_now():
        for robot, n in summary.poses.items():
            where = summary.outputs[robot] if summary.written.get(robot) else "nothing written"
            result(f"{robot}: {plural(n, 'pose')} -> {where}")
    else:
        for line in summary.lines():
            result(line)
        from rptrack.cli_fleet import naming_line

        if (line := naming_line(models, options.get("starts") or {})) is not None:
            result(line)
    if rrd is not None:
        note(f"view: {rrd} (open it with `rerun {rrd}`)")


@app.command(cls=PlainHelp)
def live(
    source: Annotated[str, typer.Argument(help="A recording to replay in real time (any `track` input), or "
                                          "ros2:/TOPIC for a live ROS 2 PointCloud2 topic.", show_default=False,
                                          metavar="SOURCE")],
    model: Annotated[list[str], typer.Option("--model", "-m", metavar="MODEL", help="Robot(s) to track, as for "
                                             "`track`.", show_default=False)],
    out: Annotated[Path | None, typer.Option("--out", "-o", metavar="FILE", show_default=False, help=(
        "TUM file(s) written as poses come, with the forward filter's velocities beside them "
        "(OUT.velocity.csv) [default: none]."))] = None,
    rate: Annotated[float, typer.Option(metavar="X", help="Replay speed: 1.0 is real time, 5 five times "
                                        "faster.")] = 1.0,
    topic: Annotated[list[str] | None, typer.Option("--topic", "-t", metavar="TOPIC", show_default=False, help=(
        "PointCloud2 topic(s) of the recording [default: the only one]."))] = None,
    all_topics: Annotated[bool, typer.Option("--all-topics", help="Use every PointCloud2 topic.")] = False,
    integrate: Annotated[float | None, typer.Option(metavar="S", show_default=False, help=(
        "Scan integration window, in seconds [default: no merging]."))] = None,
    extrinsics: Annotated[Path | None, typer.Option(metavar="FILE", show_default=False, help=(
        "YAML file with a pose per sensor frame_id [default: /tf_static, else the floor]."))] = None,
    up: Annotated[str | None, typer.Option(metavar="AXIS", show_default=False, help=(
        "The main sensor's up axis, x, y, z, -x, -y or -z, where its floor is found (no --extrinsics, no "
        "/tf_static world): replaces the search, e.g. -y for a camera's optical frame, -z for a sensor hung "
        "upside down [default: searched]."))] = None,
    profile: Annotated[str | None, typer.Option(metavar="NAME", show_default=False, help=(
        "paper or default [default: default]."))] = None,
    max_pending: Annotated[int, typer.Option(metavar="N", help="Frames allowed to wait for the tracker; older "
                                             "ones are dropped.")] = 2,
    view: Annotated[bool, typer.Option("--view", help="Show what the tracker saw in a rerun viewer, as `track "
                                       "--view` does (needs rerun-sdk).")] = False,
    rrd: Annotated[Path | None, typer.Option(metavar="FILE", show_default=False, help=(
        "Write that view to an .rrd file instead [default: none]."))] = None,
    ros2_publish: Annotated[bool, typer.Option("--ros2-publish", help="Publish PoseStamped and a box Marker "
                                               "per robot (needs rclpy).")] = False,
    foxglove: Annotated[int | None, typer.Option(metavar="PORT", show_default=False, help=(
        "Serve the view to Foxglove on this WebSocket port (needs foxglove-sdk), e.g. 8765 [default: no "
        "server]."))] = None,
    threads: Annotated[int | None, typer.Option(metavar="N", show_default=False, help=(
        "Threads of the per-point kernels; 1 runs single-threaded; the poses do not depend on it [default: "
        "every core]."))] = None,
    quiet: Quiet = False,
    verbose: Verbose = 0,
):
    """Track a live stream (or a recording replayed in real time), reporting latency and dropped frames."""
    from rptrack import Tracker, TrackerConfig
    from rptrack.io import RecordingError
    from rptrack.io.velocity import velocity_path
    from rptrack.live import LiveTracker, ReplaySource
    from rptrack.live.sinks import FoxgloveSink, RerunSink, Ros2PoseSink, TumSink, VelocitySink
    from rptrack.models import parse_models
    from rptrack.offline import SetupError, output_paths
    from rptrack.sensors.extrinsics import Extrinsics, ExtrinsicsError

    set_output(quiet, verbose)
    if profile is not None and profile not in ("paper", "default"):
        fail(f"--profile must be 'paper' or 'default', got {profile!r}")
    if not rate > 0:
        fail(f"--rate must be positive, got {rate}")
    if threads is not None and not 1 <= threads <= 256:
        fail(f"--threads must be 1 to 256, got {threads}")
    check_up(up, extrinsics)
    if up is not None and source.startswith("ros2:"):
        fail("--up is for finding the floor in a recording; a ros2: stream needs --extrinsics for a z-up frame")
    try:
        models = parse_models(model)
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
                                                          report=note)
        if out is not None:
            tum_paths = output_paths(out, models)
            sinks.append(TumSink(tum_paths, header=f"rptrack {__version__} live", frame=frame))
            if TrackerConfig(profile=profile or "default").motion.filter:
                sinks.append(VelocitySink({n: velocity_path(p, "csv") for n, p in tum_paths.items()}, frame))
        if view or rrd is not None:
            sinks.append(RerunSink(save=rrd))
            sinks[-1].sensors(poses, frame)
        if ros2_publish:
            sinks.append(Ros2PoseSink(frame.split(" ")[0], [m.name for m in models]))
        if foxglove is not None:
            fox = FoxgloveSink(frame.split(" ")[0], port=foxglove)
            sinks.append(fox)
            note(f"Foxglove: connect to ws://127.0.0.1:{fox.port}")
    except (RecordingError, SetupError, ExtrinsicsError, RuntimeError, ImportError) as e:
        for sink in sinks:  # outputs opened before the failure leave nothing behind
            getattr(sink, "discard", lambda: None)()
        fail(f"{e}: install rerun-sdk for --view" if isinstance(e, ImportError) else str(e))
    viewpoints = [p[:3, 3] for p in poses.values()] or None
    live_cfg = TrackerConfig(profile=profile or "default", **({} if threads is None else {"threads": threads}))
    tracker = Tracker(models, live_cfg, viewpoints=viewpoints, history=False)
    for sink in sinks:
        getattr(sink, "attach", lambda tracker: None)(tracker)
    from rptrack.diagnostics import RunDiagnostics, plural

    diag = RunDiagnostics(models, tracker.config)
    sinks.append(diag)
    how = "live" if source.startswith("ros2:") else f"replay at {rate:g}x"
    note(f"tracking {', '.join(topics)} ({how}), poses in frame {frame}; Ctrl-C to stop")

    def status(stats):
        if not quiet_now():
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
    result("summary: " + stats.line())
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
        result(line)
        for why in diag.reasons(m.name, n):
            result(f"  why: {why}")


@app.command(cls=PlainHelp)
def models():
    """List the built-in robot models with their datasheet dimensions."""
    from rptrack.models import describe, library

    typer.echo(f"{'name':<20}{'length':>8}{'width':>8}{'height':>8}  description")
    for name, m in library().items():
        typer.echo(f"{name:<20}{m.length:>8.3f}{m.width:>8.3f}{m.height:>8.3f}  {describe(name)}")
    typer.echo("\nUse --model NAME, or --model L,W,H (metres) for any other robot.")


app.command("simulate", cls=PlainHelp)(simulate)
app.command("eval", cls=PlainHelp)(eval_cmd)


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
