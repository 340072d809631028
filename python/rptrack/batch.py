"""A whole dataset in one call: ``rptrack track DIR|GLOB|FILES... --out RESULTS --jobs N``.

A lab's dataset is tens of sequences. :func:`rptrack.inputs.find_recordings` turns the inputs (recordings,
folders of recordings searched recursively, glob patterns) into a list of recordings; :func:`recording_names` gives
each its own results folder, ``RESULTS/<name>/``, named after the recording and, where two recordings share
a name (``seq1/recording.bag``, ``seq2/recording.bag``), after as many of its parent folders as it takes
to tell them apart, so no two ever write into the same folder. :func:`run_jobs` tracks them in a process
pool (one recording per process: the tracker is single-threaded Python around Rust kernels, so processes,
not threads, use the cores; one machine is enough for a lab's data). Each recording's folder gets a TUM
and a velocity file per robot, the configuration used (``config.toml``) and a ``summary.json`` (frames,
poses, tracked fraction, timings, warnings, why a robot was missed, and its accuracy where its ground truth
is found beside the recording or under ``--ground-truth``). A recording that fails gets its one-line error
in its summary and the table, and the others go on. The tables (:mod:`rptrack.results`) are rewritten
after every recording, so a long run writes its results as it goes.
"""

from __future__ import annotations

import logging
import math
import os
import re
import signal
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path

from rptrack import __version__
from rptrack.config import TrackerConfig
from rptrack.results import find_ground_truth, write_summary
from rptrack.types import RobotModel

_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


def _stem(p: Path) -> str:
    return p.stem if p.suffix and not p.is_dir() else p.name


def common_root(paths: Sequence[Path]) -> Path:
    """The deepest folder above all ``paths``."""
    parents = [p.resolve().parent for p in paths]
    return Path(os.path.commonpath(parents)) if parents else Path(".")


def recording_names(paths: Sequence[Path]) -> list[str]:
    """A distinct results-folder name per recording: its name without the suffix, with parent folders put in
    front (``seq1-recording``) only where names would collide, then the suffix (``a-bag``/``a-mcap``), then a
    number as the last resort; only letters, digits, ``.``, ``_`` and ``-``."""
    root = common_root(paths)
    parts = []
    for p in paths:
        rel = p.resolve().relative_to(root) if p.resolve().is_relative_to(root) else Path(p.name)
        parts.append([*rel.parent.parts, _stem(p)])

    def clean(s: str) -> str:
        return _SAFE.sub("_", s).strip("._") or "recording"

    names = [clean(ps[-1]) for ps in parts]
    depth = [1] * len(paths)
    while True:
        groups: dict[str, list[int]] = {}
        for i, n in enumerate(names):
            groups.setdefault(n.lower(), []).append(i)  # case-folded: two names a case-insensitive disk merges
        clashes = [ix for ix in groups.values() if len(ix) > 1]
        if not clashes:
            return names
        grew = False
        for ix in clashes:
            for i in ix:
                if depth[i] < len(parts[i]):
                    depth[i] += 1
                    names[i] = "-".join(clean(s) for s in parts[i][-depth[i]:])
                    grew = True
        if grew:
            continue
        for ix in clashes:  # same folders and stem: the suffix tells them apart, else a number
            for k, i in enumerate(ix):
                suffix = paths[i].suffix.lstrip(".").lower()
                distinct = len({paths[j].suffix.lower() for j in ix}) == len(ix)
                names[i] += f"-{suffix}" if suffix and distinct else f"-{k + 1}"


# -- one recording


@dataclass
class Job:
    """Everything one worker needs to track one recording (all picklable)."""

    path: Path
    name: str
    out: Path  # RESULTS/<name>/
    relative: Path
    models: list[RobotModel]
    config: TrackerConfig
    options: dict = field(default_factory=dict)  # track_recording's keyword arguments
    ground_truth: Path | None = None  # a folder of ground truth (else: beside the recording)
    eval_tolerance: float = 0.02


class _Collect(logging.Handler):
    """Keeps the warnings a recording's run logs, for its summary (a worker's stderr is shared)."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.lines: list[str] = []

    def emit(self, record):
        self.lines.append(record.getMessage())


def config_toml(cfg: TrackerConfig) -> str:
    """The configuration as a TOML file that ``--config`` reads back to the same configuration. TOML has no
    null: a value that is None is written as a comment, and reading the file back leaves it at the profile's
    value, which is None for every such field of both profiles."""
    data = cfg.model_dump()
    lines = [f"# rptrack {__version__}: the configuration this recording was tracked with",
             f'profile = "{cfg.profile}"']
    # Top-level values first: in TOML everything after a [table] header belongs to that table.
    lines += [_toml_line(k, v) for k, v in data.items() if k != "profile" and not isinstance(v, dict)]
    for key, value in data.items():
        if isinstance(value, dict):
            lines.append(f"\n[{key}]")
            lines += [_toml_line(k, v) for k, v in value.items()]
    return "\n".join(lines) + "\n"


def _toml_line(key: str, value) -> str:
    if value is None:
        return f"# {key} = (none)"
    if isinstance(value, bool):
        return f"{key} = {'true' if value else 'false'}"
    if isinstance(value, (int, float)):
        return f"{key} = {value!r}" if math.isfinite(value) else f"{key} = {'inf' if value > 0 else '-inf'}"
    if isinstance(value, str):
        return f'{key} = "{value}"'
    if isinstance(value, (list, tuple)):
        return f"{key} = [{', '.join(_toml_line('x', v).split(' = ', 1)[1] for v in value)}]"
    raise TypeError(f"configuration {key}: cannot write {type(value).__name__} as TOML")


# Warnings about the code, not the recording: not repeated to the user.
_NOT_FOR_USERS = (DeprecationWarning, PendingDeprecationWarning, ResourceWarning, ImportWarning)


def _interrupt_once(signum, frame):
    """Ctrl-C in a worker: one KeyboardInterrupt, then none (the terminal's and the parent's may both come,
    and a second one must not cut short the first one's keeping of the forward poses)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def track_job(job: Job) -> dict:
    """Tracks one recording into ``job.out`` and returns its record (also written as ``summary.json``).
    Never raises for a problem with the recording: the record says ``status`` "error" and the one-line
    ``error``. Run in a worker process by :func:`run_jobs` (or in this one with one job at a time)."""
    from rptrack.io import RecordingError
    from rptrack.offline import SetupError, TrackSummary, track_recording
    from rptrack.results import accuracy_record, write_text
    from rptrack.sensors.extrinsics import ExtrinsicsError

    job.out.mkdir(parents=True, exist_ok=True)
    rec = {"recording": job.name, "input": str(job.path.resolve()), "relative": str(job.relative), "status": "ok",
           "rptrack": __version__, "profile": job.config.profile, "config": "config.toml"}
    write_text(job.out / "config.toml", config_toml(job.config))
    summary = TrackSummary()
    collect = _Collect()
    logger = logging.getLogger("rptrack")  # its warnings go to the summary (and the caller prints them once)
    handlers, logger.handlers = logger.handlers, [collect]
    propagate, logger.propagate = logger.propagate, False
    t0 = time.perf_counter()
    sigint = signal.getsignal(signal.SIGINT)
    if sigint is signal.SIG_IGN:  # a pool worker: Ctrl-C now stops this recording, keeping its forward poses
        signal.signal(signal.SIGINT, _interrupt_once)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                track_recording(job.path, job.models, {m.name: job.out / f"{m.name}.tum" for m in job.models},
                                config=job.config, summary=summary, **job.options)
            except KeyboardInterrupt:
                rec.update(status="interrupted", error="interrupted (Ctrl-C): the forward poses so far are kept")
            except (RecordingError, SetupError, ExtrinsicsError, ValueError, OSError) as err:
                rec.update(status="error", error=_one_line(err))
            except Exception as err:  # a bug: still one line, and the other recordings go on
                rec.update(status="error", error=f"internal error: {type(err).__name__}: {_one_line(err)}")
    finally:
        logger.handlers = handlers
        logger.propagate = propagate
        if sigint is signal.SIG_IGN:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
    rec["warnings"] = collect.lines + [str(w.message) for w in caught if not issubclass(w.category, _NOT_FOR_USERS)]
    rec.update(frames=summary.frames, merged_frames=summary.merged_frames, recording_span_s=summary.recording_span,
               seconds=time.perf_counter() - t0, frame=summary.frame_name, sensors=summary.sensors,
               registration=[r.describe() for r in summary.refinements], smoothed=summary.smoothed)
    rec["frames_per_s"] = summary.merged_frames / summary.seconds if summary.seconds > 0 else None
    rec["ms_per_frame"] = summary.stage_ms()  # each pipeline stage's mean time
    rec["robots"] = robots = {}
    for m in job.models:
        n = summary.poses.get(m.name, 0)
        written = summary.written.get(m.name, False)
        vel = summary.velocities.get(m.name)
        r = robots[m.name] = {
            "poses": n, "tracked_fraction": summary.tracked_fraction(m.name),
            "first_pose_s": summary.first_pose.get(m.name), "filled": summary.filled.get(m.name, 0),
            "trajectory": f"{m.name}.tum" if written else None,
            "velocities": Path(vel).name if vel is not None and written else None,
            "why": summary.diagnostics.reasons(m.name, n) if summary.diagnostics is not None else [],
        }
        gt = find_ground_truth(m.name, len(job.models), root=job.ground_truth, relative=job.relative,
                               name=job.name) if job.ground_truth else \
            find_ground_truth(m.name, len(job.models), recording=job.path)
        if gt is not None and written and rec["status"] == "ok":
            try:
                r["accuracy"] = accuracy_record(job.out / f"{m.name}.tum", gt, job.eval_tolerance)
            except ValueError as err:
                r["accuracy_error"] = _one_line(err)
    write_summary(job.out, rec)
    return rec


def _one_line(err: BaseException) -> str:
    text = str(err) or type(err).__name__
    return " ".join(text.split())


# -- many recordings


def _worker_init():
    """A worker ignores Ctrl-C while it waits for work; :func:`track_job` takes it while it tracks."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_jobs(jobs: Sequence[Job], workers: int, on_done: Callable[[int, dict], None],
             work: Callable[[Job], dict] = track_job) -> list[dict | None]:
    """Runs ``jobs`` on ``workers`` processes (in this one for a single worker), calling ``on_done(index,
    record)`` as each finishes; returns the records in the jobs' order (None for a job never run).

    A worker process that dies (out of memory, a crash in native code) fails only its own recording: the
    pool is started anew for the rest, and the recordings it had are tried once more, one at a time, before
    one is reported as failed. Ctrl-C stops the run: recordings being tracked keep their forward poses
    (status "interrupted"), those not started are not run, and KeyboardInterrupt is raised once the running
    ones have returned. ``work`` tracks one job (a module-level function: the workers import it).
    """
    records: list[dict | None] = [None] * len(jobs)
    if workers <= 1 or len(jobs) <= 1:
        for i, job in enumerate(jobs):
            records[i] = work(job)
            on_done(i, records[i])
            if records[i]["status"] == "interrupted":
                raise KeyboardInterrupt
        return records
    todo = list(range(len(jobs)))
    tries = {i: 0 for i in todo}
    ctx = get_context("spawn")  # not fork: a forked child would inherit the parent's threads' locks
    while todo:
        suspects = [i for i in todo if tries[i] > 0]  # after a pool died: run one per pool
        batch = suspects[:1] if suspects else list(todo)
        size = min(workers, len(batch))
        pool = ProcessPoolExecutor(max_workers=size, mp_context=ctx, initializer=_worker_init)
        queue = list(batch)
        futures: dict = {}
        pending: set = set()
        broken = False
        try:
            while (queue and not broken) or pending:
                # One job per worker in flight, no more: the pool would queue extra ones where Ctrl-C cannot
                # cancel them, and they would run to the end after it.
                while queue and not broken and len(pending) < size:
                    try:
                        fut = pool.submit(work, jobs[queue[0]])
                    except BrokenProcessPool:
                        broken = True
                        break
                    futures[fut] = queue.pop(0)
                    pending.add(fut)
                if not pending:
                    break
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = futures[fut]
                    try:
                        records[i] = fut.result()
                    except BrokenProcessPool:
                        broken = True  # the rest of the queue waits for a new pool
                        tries[i] += 1
                        if tries[i] < 2:
                            continue
                        records[i] = _failed(jobs[i], "the worker process died (out of memory, or a crash)")
                    except Exception as err:
                        records[i] = _failed(jobs[i], f"internal error: {type(err).__name__}: {_one_line(err)}")
                    todo.remove(i)
                    on_done(i, records[i])
        except KeyboardInterrupt:
            # A terminal's Ctrl-C reaches the workers too; a SIGINT sent to this process alone is passed on.
            for proc in list(getattr(pool, "_processes", {}).values()):
                try:
                    os.kill(proc.pid, signal.SIGINT)
                except (OSError, AttributeError):
                    pass
            pool.shutdown(wait=True, cancel_futures=True)  # the running ones return "interrupted" records
            for fut, i in futures.items():
                if records[i] is None and fut.done() and not fut.cancelled() and fut.exception() is None:
                    records[i] = fut.result()
                    on_done(i, records[i])
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return records


def _failed(job: Job, why: str) -> dict:
    rec = {"recording": job.name, "input": str(job.path.resolve()), "relative": str(job.relative),
           "status": "error", "error": why, "robots": {m.name: {"poses": 0, "tracked_fraction": 0.0}
                                                        for m in job.models}}
    try:
        job.out.mkdir(parents=True, exist_ok=True)
        write_summary(job.out, rec)
    except OSError:
        pass
    return rec


def make_jobs(recordings: Sequence[Path], out: Path, models, config, options: dict,
              ground_truth: Path | None = None) -> list[Job]:
    """One :class:`Job` per recording, each with its own results folder under ``out``."""
    names = recording_names(recordings)
    root = common_root(recordings)
    jobs = []
    for path, name in zip(recordings, names, strict=True):
        r = path.resolve()
        rel = r.relative_to(root) if r.is_relative_to(root) else Path(path.name)
        jobs.append(Job(path=path, name=name, out=out / name, relative=rel, models=list(models), config=config,
                        options=dict(options), ground_truth=ground_truth))
    return jobs
