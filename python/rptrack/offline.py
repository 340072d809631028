"""Tracking a whole recording: reader -> sensor poses -> integration -> merging -> tracker -> TUM files.

The CLI's `rptrack track` only parses options and calls :func:`track_recording`. Poses are written as
they come (one TUM file per robot, flushed per line) into ``OUT.partial`` beside the target, so a long
run can be watched and an interrupted one keeps what it computed. With the motion filter on (``default``
profile) those are the forward filter's poses; once the whole recording is tracked, the target is
replaced (atomically) by the RTS-smoothed trajectory, and the velocities go to a side file beside it
(``OUT.velocity.csv`` or ``.json``). A run interrupted (Ctrl-C) or stopped by an error puts the forward
poses it has in place, saying so in the file; a robot with no pose leaves an existing file as it was, so
a failed run never destroys an earlier result. :class:`~rptrack.diagnostics.RunDiagnostics` says why a
robot got few or no poses.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rptrack import __version__
from rptrack.config import TrackerConfig
from rptrack.diagnostics import RunDiagnostics, plural
from rptrack.io.files import replacing
from rptrack.io.prefetch import prefetched
from rptrack.io.tum import TumWriter
from rptrack.io.velocity import VelocityWriter, velocity_path, write_velocities
from rptrack.pipeline.flying_pixels import RawFilter, sensor_kind
from rptrack.pipeline.lookahead import Lookahead
from rptrack.sensors.extrinsics import Extrinsics, ExtrinsicsError
from rptrack.sensors.floor import parse_up
from rptrack.sensors.integration import Merged, ScanIntegrator
from rptrack.sensors.placement import PlacementError, place_sensors
from rptrack.sensors.rig import Refinement, SensorRig
from rptrack.tracker import Tracker
from rptrack.types import RobotModel

log = logging.getLogger(__name__)


class SetupError(ValueError):
    """The recording cannot be tracked as asked (no pose for a sensor, ...): a one-line message."""


FORWARD_NOTE = "unsmoothed forward-filter poses"


@dataclass
class TrackSummary:
    """What a run did, filled in as it goes (a caller that passes one in still has it after an error or
    Ctrl-C: ``written`` then says which files kept the poses computed so far)."""

    frames: int = 0
    merged_frames: int = 0
    seconds: float = 0.0
    frame_id: str = ""
    frame_name: str = ""
    poses: dict[str, int] = field(default_factory=dict)
    outputs: dict[str, Path] = field(default_factory=dict)
    refinements: list[Refinement] = field(default_factory=list)
    recording_span: float = 0.0
    first_pose: dict[str, float] = field(default_factory=dict)
    velocities: dict[str, Path] = field(default_factory=dict)
    smoothed: bool = False
    no_velocity: str = ""
    written: dict[str, bool] = field(default_factory=dict)  # per robot: its TUM file was written
    sensors: list[str] = field(default_factory=list)  # per sensor: its height above the floor and tilt
    diagnostics: RunDiagnostics | None = None
    filled: dict[str, int] = field(default_factory=dict)  # per robot: poses the offline fill added
    interpolated: dict[str, int] = field(default_factory=dict)  # per robot: of those, on the smoothed path only
    staged: dict[str, Path] = field(default_factory=dict)  # per robot: the forward poses of a run stopped early,
    # kept beside an earlier result instead of replacing it
    start_stamp: float | None = None  # the first tracked frame's stamp
    stage_seconds: dict[str, float] = field(default_factory=dict)  # per pipeline stage: its time over all frames
    raw: str = ""  # what the range gate and the flying-pixel filter removed (pipeline.flying_pixels)
    sensor_kind: str = ""  # whose noise model the model fit used (RefineConfig.sensor), where it fits
    fit: dict[str, str] = field(default_factory=dict)  # per robot: how often its model fit was used, and why not
    broken: str = ""  # where a damaged recording broke off (the reader's warning), "" when it did not

    def stage_ms(self) -> dict[str, float]:
        """Each pipeline stage's mean time per frame, in milliseconds."""
        n = max(self.merged_frames, 1)
        return {k: 1000 * v / n for k, v in self.stage_seconds.items()}

    def tracked_fraction(self, robot: str) -> float:
        return self.poses.get(robot, 0) / self.merged_frames if self.merged_frames else 0.0

    def lines(self) -> list[str]:
        fps = self.merged_frames / self.seconds if self.seconds > 0 else float("nan")
        out = [f"{plural(self.frames, 'message')} -> {plural(self.merged_frames, 'frame')} in {self.seconds:.1f} s "
               f"({fps:.1f} frames/s), {self.recording_span:.1f} s of recording; poses are in frame {self.frame_name}"]
        out += self.sensors
        if self.raw:
            out.append(self.raw)
        for r in self.refinements:
            out.append("registration: " + r.describe())
        for robot, n in self.poses.items():
            first = self.first_pose.get(robot)
            when = f", first at +{first:.1f} s" if first is not None else ""
            vel = f" (velocities: {self.velocities[robot]})" if robot in self.velocities else ""
            where = (f"-> {self.outputs[robot]}{vel}" if self.written.get(robot) else
                     f"-> nothing written ({self.outputs[robot]} is left as it was)")
            filled, between = self.filled.get(robot, 0), self.interpolated.get(robot, 0)
            extra = f" ({filled} of them filled offline around the track" if filled > 0 else ""
            if extra and between:
                extra += f"; {between} on the smoothed path at frames that showed it only in part"
            extra += ")" if extra else ""
            out.append(f"{robot}: {plural(n, 'pose')}{extra}, tracked in {100 * self.tracked_fraction(robot):.1f}% of "
                       f"frames{when} {where}")
            if robot in self.fit:
                out.append(f"  {self.fit[robot]}")
            if self.diagnostics is not None:
                out.extend(f"  why: {line}" for line in self.diagnostics.reasons(robot, n))
        if self.smoothed and any(self.written.values()):
            out.append("trajectories are smoothed forward and backward (RTS); --profile paper gives raw boxes")
        if self.no_velocity:
            out.append(f"no velocities: {self.no_velocity}")
        if self.broken:
            out.append(f"warning: {self.broken}")
        return out

    def kept_lines(self) -> list[str]:
        """After Ctrl-C or an error: which files keep the poses computed so far (unsmoothed)."""
        out = []
        for robot, path in self.outputs.items():
            n = self.poses.get(robot, 0)
            if self.written.get(robot):
                out.append(f"{path} keeps the {plural(n, 'pose')} tracked so far: the {FORWARD_NOTE} "
                           "(the RTS smoothing runs only when the whole recording is tracked)")
            elif robot in self.staged:
                out.append(f"{path} (an earlier result) is left as it was; the {plural(n, 'pose')} tracked so far "
                           f"(the {FORWARD_NOTE}) are in {self.staged[robot]}")
            else:
                out.append(f"{path}: no pose yet, nothing written (an existing file is left as it was)")
        return out


def output_paths(out: Path, models: Sequence[RobotModel]) -> dict[str, Path]:
    """One TUM file per robot: ``out`` itself for one robot, ``out``'s stem + ``_name`` for several."""
    if len(models) == 1:
        return {models[0].name: out}
    return {m.name: out.with_name(f"{out.stem}_{m.name}{out.suffix or '.tum'}") for m in models}


def first_frames(recording) -> dict:
    """The first frame of every chosen topic (reading stops once each has one)."""
    first: dict = {}
    for frame in recording:
        first.setdefault(frame.topic, frame)
        if len(first) == len(recording.topics):
            break
    return first


def sensor_poses(recording, first_frames: dict, extrinsics: Extrinsics | None, up=None, more=None,
                 report=None) -> tuple[dict, str, str]:
    """The pose of every topic's sensor in one common frame, that frame's name and a description of it.

    From the extrinsics file when given; else from /tf_static when it relates every sensor frame to one
    root (not a sensor's own frame); else the main sensor's floor-aligned frame, the floor found whatever
    the sensor's orientation or along ``up`` (other sensors then need /tf_static to the main one); see
    :mod:`rptrack.sensors.placement`. ``more``: further frames to search for a floor when the first cloud
    has none; ``report``: called with each sensor's line (height above the floor and tilt).
    """
    placement = placement_of(recording, first_frames, extrinsics, up, more)
    for line in placement.lines() if report is not None else ():
        report(line)
    return placement.poses, placement.frame_id, placement.frame_name


def placement_of(recording, first_frames: dict, extrinsics: Extrinsics | None, up=None, more=None):
    """:func:`rptrack.sensors.placement.place_sensors`, its errors as :class:`SetupError`."""
    try:
        parse_up(up)
    except ValueError as err:
        raise SetupError(f"--up: {err}") from None
    try:
        return place_sensors(recording, first_frames, extrinsics, up=up, more=more)
    except PlacementError as err:
        raise SetupError(str(err)) from None
    except ValueError as err:  # a /tf_static with a cycle
        raise SetupError(f"{recording.path}: {err}") from None


def track_recording(
    path: str | Path,
    models: Sequence[RobotModel],
    out: str | Path | dict,
    topics: Sequence[str] | None = None,
    all_topics: bool = False,
    integrate: float | None = None,
    extrinsics: str | Path | None = None,
    save_extrinsics: str | Path | None = None,
    config: TrackerConfig | None = None,
    start: float | None = None,
    duration: float | None = None,
    tolerance: float = 0.05,
    progress: bool = False,
    velocity: str | None = "csv",
    summary: TrackSummary | None = None,
    up: str | None = None,
    sinks: Sequence = (),
    starts: dict | None = None,
) -> TrackSummary:
    """Tracks ``models`` through the recording at ``path``; see the module docstring for the outputs.

    ``velocity`` is the side output's format ("csv" or "json"), or None for none; there is one only where
    the configuration filters motion. ``summary`` is filled in and returned (a new one when not given).
    ``up``: the main sensor's up axis (``"x"``, ``"-y"``, ...) where its floor has to be found. ``out`` may
    also map each robot's name to its TUM file (a dataset run's ``OUT/<recording>/<robot>.tum``).
    ``sinks``: called as ``sink(stamp, tracker, poses)`` after every frame (a view, see :mod:`rptrack.viz`);
    one with ``attach(tracker)`` / ``sensors(poses, frame)`` methods gets the tracker before the first frame
    and the sensors' poses once they are known. ``starts`` (robot name -> (x, y)): where robots of one model
    start, which tells them apart (:class:`~rptrack.tracker.Tracker`).
    """
    from rptrack.io import open_recording

    ext = Extrinsics.load(extrinsics) if extrinsics is not None else None
    summary = TrackSummary() if summary is None else summary
    # A copy: settings found in the recording (the sensor kind) must not carry over to the caller's next one.
    # starts: which identical robot is which.
    tracker = Tracker(list(models), None if config is None else config.model_copy(deep=True), starts=starts)
    cfg = tracker.config
    summary.diagnostics = diag = RunDiagnostics(models, cfg)
    paths = {n: Path(p) for n, p in out.items()} if isinstance(out, dict) else output_paths(Path(out), models)
    summary.outputs = paths
    for sink in sinks:
        getattr(sink, "attach", lambda tracker: None)(tracker)
    vel_paths = {n: velocity_path(p, velocity) for n, p in paths.items()} if velocity and cfg.motion.filter else {}
    vel_writers: dict[str, VelocityWriter] = {}
    t_begin = time.perf_counter()
    with open_recording(path, topics=list(topics) if topics else None, all_topics=all_topics, start=start,
                        duration=duration) as rec:
        chosen = list(rec.topics)
        log.info("%s: %s on %s", path, plural(rec.message_count or 0, "message"), ", ".join(chosen))
        writers = {name: TumWriter(p, title=f"rptrack {__version__}: robot {name}, recording {Path(path).name}")
                   for name, p in paths.items()}
        raw = RawFilter(cfg.input)  # per message, in its sensor's frame: range gate, flying pixels
        ahead = Lookahead(tracker)  # the next frame's ground and background while this one is tracked
        try:
            frames = raw.frames(rec)
            pending: list = []
            first: dict = {}
            # The first message of every topic fixes the sensor frames (and, without a pose, the floor).
            for frame in frames:
                pending.append(frame)
                first.setdefault(frame.topic, frame)
                if len(first) == len(chosen):
                    break
            if not first:
                window = " in the --start/--duration window" if start is not None or duration is not None else ""
                raise SetupError(f"{path}: no point cloud frames to track{window}")
            order = [t for t in chosen if t in first]
            if cfg.refine.sensor == "auto":  # the model fit's noise model, from the main sensor's first cloud
                cfg.refine.sensor = sensor_kind(first[order[0]].points, first[order[0]].grid)
                log.info("%s: %s noise model for the model fit", order[0], cfg.refine.sensor)
            summary.sensor_kind = cfg.refine.sensor
            missing = [t for t in chosen if t not in first]
            if missing:
                log.warning("no messages on %s; tracking with %s", ", ".join(missing), ", ".join(order))

            def more_frames():  # read on only when the first cloud shows no floor; tracked all the same
                for frame in frames:
                    pending.append(frame)
                    yield frame

            placement = placement_of(rec, {t: first[t] for t in order}, ext, up, more_frames())
            poses, summary.frame_id, summary.frame_name = placement.poses, placement.frame_id, placement.frame_name
            summary.sensors = placement.lines()
            for sink in sinks:
                getattr(sink, "sensors", lambda poses, frame: None)({t: poses[t] for t in order}, summary.frame_name)
            for w in writers.values():
                w.comment(f"frame {summary.frame_name}")
            vel_writers = {n: VelocityWriter(p, velocity, n, summary.frame_name) for n, p in vel_paths.items()}
            tracker.viewpoints = np.array([poses[t][:3, 3] for t in order])
            rig = SensorRig(order, poses, tolerance=tolerance)
            integrators = {t: ScanIntegrator(integrate) for t in order} if integrate else {}
            bar = _progress(progress, rec.message_count)
            t0 = None

            def track(merged, t0):
                for done, poses in ahead.push(merged.points, merged.stamp, merged.times, merged):
                    t0 = record(done, poses, t0)
                return t0

            def record(merged, poses, t0):
                stamp = merged.stamp
                t0 = stamp if t0 is None else t0
                summary.start_stamp = t0
                summary.merged_frames += 1
                summary.recording_span = stamp - t0
                for stage, seconds in getattr(tracker, "timings", {}).items():
                    summary.stage_seconds[stage] = summary.stage_seconds.get(stage, 0.0) + seconds
                diag(stamp, tracker, poses)
                for sink in sinks:
                    sink(stamp, tracker, poses)
                for pose in poses:
                    writers[pose.robot].write(pose)
                    if pose.robot in vel_writers:
                        vel_writers[pose.robot].write(pose)
                    summary.poses[pose.robot] = summary.poses.get(pose.robot, 0) + 1
                    summary.first_pose.setdefault(pose.robot, stamp - t0)
                return t0

            def all_frames():
                yield from pending
                yield from prefetched(frames)  # read ahead in a thread while tracking (io.prefetch)

            for frame in all_frames():
                if frame.topic not in rig.topics:
                    continue
                summary.frames += 1
                if bar is not None:
                    bar.update(1)
                pts, stamp, times = frame.points, frame.stamp, frame.times
                if frame.topic in integrators:
                    merged = integrators[frame.topic].push(pts, stamp, times)
                    if merged is None:
                        continue  # held until the message period is known (sensors.integration)
                else:
                    merged = Merged.message(pts, stamp, times)  # one message (a sweep: its point times)
                pts, stamp, times = merged.points, merged.stamp, merged.times
                for merged in rig.push(frame.topic, pts, stamp, times):
                    t0 = track(merged, t0)
                if bar is not None and summary.merged_frames % 10 == 0:
                    bar.set_postfix_str(f"poses {sum(summary.poses.values())}")
            for topic, integrator in integrators.items():
                held = integrator.flush()
                if held is not None:
                    for merged in rig.push(topic, held.points, held.stamp, held.times):
                        t0 = track(merged, t0)
            for merged in rig.flush():
                t0 = track(merged, t0)
            for done, poses in ahead.flush():
                t0 = record(done, poses, t0)
            if bar is not None:
                bar.close()
            summary.raw = raw.stats.line(cfg.input)
            summary.broken = getattr(rec, "broken", "")
            summary.refinements = rig.refinements
            if save_extrinsics is not None:
                _save_extrinsics(save_extrinsics, rig, first, summary)
        except KeyboardInterrupt:
            _keep_forward(writers, vel_writers, summary, "interrupted (Ctrl-C)")
            raise
        except BaseException as e:
            _keep_forward(writers, vel_writers, summary, f"stopped by an error ({type(e).__name__})")
            raise
        finally:
            ahead.close()
    smooth = cfg.motion.filter and cfg.motion.smooth
    summary.smoothed = smooth
    for name, w in writers.items():
        vel = vel_writers.get(name)
        if not w.count:  # nothing to show: an earlier result stays as it was
            w.discard()
            if vel is not None:
                vel.discard()
            summary.written[name] = False
            continue
        fit_line = tracker.estimators[name].shape_trust.line(tracker.estimators[name].model.shape)
        if fit_line is not None:
            summary.fit[name] = fit_line
        smoothed = tracker.smoothed(name) if smooth and not tracker.restarts else []
        if smoothed:
            if vel is not None:
                vel.discard()
            write_smoothed(w, name, smoothed, vel_paths.get(name), velocity, summary.frame_name)
            # The smoothed trajectory also has the frames filled around the track (tracking.fill_span).
            summary.filled[name] = len(smoothed) - summary.poses.get(name, 0)
            summary.interpolated[name] = sum(1 for p in smoothed if p.extra.get("interpolated"))
            summary.poses[name] = len(smoothed)
            if summary.start_stamp is not None:
                summary.first_pose[name] = smoothed[0].stamp - summary.start_stamp
        else:
            if smooth:  # stamps went backwards and the tracker started anew: keep every forward pose
                log.warning("%s: the recording's stamps go backwards; %s keeps the forward filter's poses",
                            name, w.path)
                summary.smoothed = False
            w.close()
            if vel is not None:
                vel.close()
        summary.written[name] = True
    summary.velocities = {n: p for n, p in vel_paths.items() if summary.written.get(n)}
    if velocity and not cfg.motion.filter:
        summary.no_velocity = "this configuration does not filter motion (motion.filter; the paper profile)"
    summary.seconds = time.perf_counter() - t_begin
    if summary.stage_seconds:
        log.info("time per frame: %s", ", ".join(f"{k} {v:.2f} ms" for k, v in summary.stage_ms().items()))
    for m in models:
        summary.poses.setdefault(m.name, 0)
    return summary


def _keep_forward(writers: dict, vel_writers: dict, summary: TrackSummary, why: str):
    """A run that stops early: each robot's forward poses so far go in place, marked as such (a robot with
    none leaves its file as it was)."""
    for name, w in writers.items():
        summary.written[name] = w.close(note=f"{why}: {FORWARD_NOTE} up to here", keep_existing=True)
        if not summary.written[name] and w.count:
            summary.staged[name] = w.staging  # an earlier result at the target stays; these poses beside it
        if name in vel_writers:
            if summary.written[name]:
                vel_writers[name].close()
            else:
                vel_writers[name].discard()


def write_smoothed(writer: TumWriter, robot: str, poses, velocity_file: Path | None = None, fmt: str = "csv",
                   frame: str = ""):
    """Put the smoothed ``poses`` in place of the forward trajectory ``writer`` wrote (keeping its comments),
    and write their velocities to ``velocity_file`` (in format ``fmt``) when given."""
    writer.replace(poses, [*writer.comments, "RTS-smoothed constant-velocity trajectory"])
    if velocity_file is not None:
        write_velocities(velocity_file, fmt, robot, poses, frame)


def _save_extrinsics(path, rig: SensorRig, first: dict, summary: TrackSummary):
    ext = Extrinsics(frame=summary.frame_id or "world")
    for topic in rig.topics:
        fid = first[topic].frame_id.lstrip("/")
        ext.poses[fid] = rig.poses[topic]
    for r in rig.refinements:
        ext.notes[first[r.topic].frame_id.lstrip("/")] = f"refined by registration: {r.describe()}"
    with replacing(path) as tmp:
        ext.save(tmp)


def _progress(enabled: bool, total: int | None):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="msg", desc="tracking", dynamic_ncols=True, smoothing=0.1)


__all__ = ["ExtrinsicsError", "SetupError", "TrackSummary", "track_recording"]
