"""End to end: a long 5 Hz ToF recording tracked by the real CLI, wall time including everything.

Issue 12's evidence item: a 10-minute recording (3000 frames of about 80k points, mcap) tracked by
``rptrack track`` (a subprocess, the default profile) in wall time including start-up, reading, decoding,
tracking, smoothing and writing; reported as frames per second and as a multiple of real time. The
recording is simulated once (a Turtlebot driving a square in a furnished room, turtlebot_scenario) and kept
in a cache folder ($TMPDIR/rptrack-bench-recording, about 1 MB a frame), so later runs only track.

Baselines in the same run, each a subprocess of its own:

* start-up: ``rptrack track --help`` (the imports every run pays), and the time from starting ``rptrack track``
  to its first frame entering the tracker (five runs; the bare interpreter's start for comparison);
* reading only: the recording read, decoded and filtered (range gate, flying pixels) exactly as ``track``
  reads it (``RawFilter.frames``), nothing tracked;
* the ``paper`` profile through the same CLI;
* the default profile read in line (``RPTRACK_READ_AHEAD=0``: no reader thread), without the next frame's ground
  removal and background model prepared while the last one is tracked (``RPTRACK_TRACK_AHEAD=0``,
  pipeline/lookahead.py), and with neither, for the pipelining check (their poses must be identical).

Pipelining (io/prefetch.py: the reader runs in a thread while the tracker works). The tracker's own time
is the sum of its per-stage times, which ``track -v`` prints per frame; with reading ahead the wall time
should be near start-up + the slower of reading and tracking, not start-up + their sum. The table gives
both sums.

    python benches/bench_recording.py [--minutes 10] [--points 79000] [--cache DIR] [--threads N]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

READ_ONLY = """
import sys, time
from rptrack.config import TrackerConfig
from rptrack.io import open_recording
from rptrack.pipeline.flying_pixels import RawFilter
n = 0
with open_recording(sys.argv[1]) as rec:
    for frame in RawFilter(TrackerConfig().input).frames(rec):
        n += len(frame.points)
print(n)
"""

# `rptrack track` up to the moment its first frame enters the tracker: prints that moment (time.time()) and stops.
FIRST_FRAME = """
import os, sys, time
from rptrack import tracker
def first(self, *args, **kwargs):
    print(f"FIRST {time.time():.6f}", flush=True)
    os._exit(0)
tracker.Tracker.prepare = first
from rptrack.cli import app
sys.argv = ["rptrack", *sys.argv[1:]]
app()
"""


def recording(cache: Path, minutes: float, points: int) -> tuple[Path, int]:
    """The cached recording for ``minutes`` at about ``points`` points a frame (simulated and written once)."""
    from rptrack.sim import turtlebot_scenario
    from rptrack.sim.bag import write_bag

    scale = np.sqrt(points / 69_500)
    res = (int(round(352 * scale)), int(round(287 * scale)))
    out = cache / f"tof_{minutes:g}min_{res[0]}x{res[1]}"
    frames = int(round(minutes * 60 * 5))
    done = out / "complete"  # written last: a run stopped while writing leaves no usable-looking recording
    if not done.exists():
        print(f"writing {out} ({frames} frames of a {res[0]}x{res[1]} ToF camera, once) ...", flush=True)
        t0 = time.perf_counter()
        if out.exists():
            import shutil

            shutil.rmtree(out)
        write_bag(turtlebot_scenario("square", duration=minutes * 60.0, resolution=res, seed=1), out, "mcap")
        done.write_text("")
        print(f"  written in {time.perf_counter() - t0:.0f} s", flush=True)
    return out, frames


def timed(cmd: list[str], env: dict | None = None) -> tuple[float, str]:
    """Wall seconds of ``cmd`` and its output (stdout and stderr); a failure stops the bench."""
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=None if env is None else {**os.environ, **env})
    wall = time.perf_counter() - t0
    if res.returncode:
        sys.exit(f"{' '.join(cmd)} failed ({res.returncode}):\n{res.stdout}\n{res.stderr}")
    return wall, res.stdout + res.stderr


def track(rec: Path, profile: str, threads: int, out: Path, env: dict | None = None) -> tuple[float, float, int, str]:
    """(wall s, the tracker's own seconds, frames, its per-stage line) of ``rptrack track`` on ``rec``, with ``env``
    (RPTRACK_READ_AHEAD=0: no reader thread, io.prefetch; RPTRACK_TRACK_AHEAD=0: no frame prepared ahead,
    pipeline.lookahead)."""
    cmd = [sys.executable, "-m", "rptrack", "track", str(rec), "-m", "turtlebot", "-o", str(out), "-v",
           "--profile", profile]
    if threads:
        cmd += ["--threads", str(threads)]
    wall, text = timed(cmd, env)
    frames = int(re.search(r"-> (\d+) frames", text).group(1))
    per_frame = re.search(r"time per frame: (.*)", text).group(1)
    stage_ms = sum(float(v) for v in re.findall(r"([\d.]+) ms", per_frame))
    return wall, stage_ms * frames / 1000.0, frames, per_frame


def first_frame(rec: Path, out: Path, runs: int = 5) -> list[float]:
    """Seconds from starting ``rptrack track`` (the interpreter included) to its first frame entering the
    tracker (issue 12: within 0.5 s), ``runs`` times."""
    times = []
    for _ in range(runs):
        t0 = time.time()
        res = subprocess.run([sys.executable, "-c", FIRST_FRAME, "track", str(rec), "-m", "turtlebot", "-o", str(out)],
                             capture_output=True, text=True)
        found = re.search(r"FIRST ([\d.]+)", res.stdout)
        if found is None:
            sys.exit(f"the first-frame run failed ({res.returncode}):\n{res.stdout}\n{res.stderr}")
        times.append(float(found.group(1)) - t0)
    return times


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="recording length (5 Hz)")
    ap.add_argument("--points", type=int, default=79_000, help="about this many points a frame")
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "rptrack-bench-recording")
    ap.add_argument("--threads", type=int, default=0, help="--threads of the track runs (0: the CLI's default)")
    args = ap.parse_args(argv)
    args.cache.mkdir(parents=True, exist_ok=True)
    rec, n_frames = recording(args.cache, args.minutes, args.points)
    span = n_frames / 5.0
    size = sum(p.stat().st_size for p in rec.iterdir() if p.is_file()) / 1e6
    print(f"\n{rec.name}: {n_frames} frames, {span:.0f} s of recording, {size:.0f} MB, cores: {os.cpu_count()}, "
          f"threads: {args.threads or 'every core'}")

    with tempfile.TemporaryDirectory() as tmp:
        startup, _ = timed([sys.executable, "-m", "rptrack", "track", "--help"])
        bare, _ = timed([sys.executable, "-c", "pass"])
        firsts = first_frame(rec, Path(tmp) / "first.tum")
        read, _ = timed([sys.executable, "-c", READ_ONLY, str(rec)])
        runs = {p: track(rec, p, args.threads, Path(tmp) / f"{p}.tum") for p in ("default", "paper")}
        in_line = track(rec, "default", args.threads, Path(tmp) / "in_line.tum", {"RPTRACK_READ_AHEAD": "0"})
        unprepared = track(rec, "default", args.threads, Path(tmp) / "unprepared.tum", {"RPTRACK_TRACK_AHEAD": "0"})
        serial = track(rec, "default", args.threads, Path(tmp) / "serial.tum",
                       {"RPTRACK_READ_AHEAD": "0", "RPTRACK_TRACK_AHEAD": "0"})
        poses = {n: [line for line in (Path(tmp) / f"{n}.tum").read_text().splitlines() if not line.startswith("#")]
                 for n in ("default", "in_line", "unprepared", "serial")}
        same = all(p == poses["default"] for p in poses.values()) and len(poses["default"]) > 0

    print(f"\n  {'run':<46}{'wall s':>8}{'frames/s':>10}{'x real time':>13}")
    print(f"  {'start-up (track --help)':<46}{startup:8.2f}")
    print(f"  {'first frame in the tracker (5 runs, median)':<46}{np.median(firsts):8.2f}   (min {min(firsts):.2f}, "
          f"max {max(firsts):.2f}; the bare interpreter: {bare:.2f})")
    print(f"  {'reading only (decode + filter)':<46}{read:8.2f}{n_frames / read:10.1f}{span / read:13.1f}")
    for profile, (wall, _tracker_s, frames, _stages) in runs.items():
        print(f"  {'rptrack track, ' + profile + ' profile':<46}{wall:8.2f}{frames / wall:10.1f}{span / wall:13.1f}")
    for label, run, how in (("default, read in line", in_line, "RPTRACK_READ_AHEAD=0: no reader thread"),
                            ("default, not prepared ahead", unprepared,
                             "RPTRACK_TRACK_AHEAD=0: no frame's ground and background run during the last's tracking"),
                            ("default, neither", serial, "both 0")):
        print(f"  {'rptrack track, ' + label:<46}{run[0]:8.2f}{run[2] / run[0]:10.1f}{span / run[0]:13.1f}   ({how})")
    print(f"  poses of the four default runs identical: {same}")
    print("\n  pipelining (s): the tracker's own time (its stages), and what reading ahead should give")
    print(f"  {'profile':<10}{'tracker':>9}{'wall':>8}{'start-up + max(read, tracker)':>32}"
          f"{'start-up + read + tracker':>28}")
    for profile, (wall, tracker_s, _frames, _stages) in runs.items():
        print(f"  {profile:<10}{tracker_s:9.2f}{wall:8.2f}{startup + max(read - startup, tracker_s):32.2f}"
              f"{read + tracker_s:28.2f}")
    saved = in_line[0] - runs["default"][0]
    print(f"  reading ahead saved {saved:.2f} s of the in-line run's {in_line[0]:.2f} s; reading alone takes "
          f"{read - startup:.2f} s (less start-up): at most that much can be hidden behind the tracking")
    print(f"  preparing the next frame ahead saved {unprepared[0] - runs['default'][0]:.2f} s of "
          f"{unprepared[0]:.2f} s; both together {serial[0] - runs['default'][0]:.2f} s of {serial[0]:.2f} s (the "
          f"tracker's stage times are summed over both threads, so with preparing ahead they exceed its share of "
          f"the wall)")
    for profile, (*_, stages) in runs.items():
        print(f"  {profile} profile, mean per frame: {stages}")
    verdict = "met" if np.median(firsts) <= 0.5 else "missed"
    print(f"\n  target (issue 12): the first frame within 0.5 s: median {np.median(firsts):.2f} s -> {verdict}")
    wall = runs["default"][0]
    verdict = "met" if wall <= 30.0 * args.minutes / 10.0 else "missed"
    print(f"\n  target (issue 12): 10 minutes in at most 30 s wall, default profile: {wall:.1f} s for "
          f"{args.minutes:g} min -> {verdict} ({span / wall:.1f}x real time)")


if __name__ == "__main__":
    main()
