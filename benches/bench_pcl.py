"""The two per-point stages against a C++/PCL implementation of them, on the same frames, in the same run.

Issue 12's baseline "where it can be built": benches/pcl_stages.cpp does the default profile's background model
(pcl::KdTreeFLANN over the model, an octree of the points a frame adds) and its clusters (pcl::VoxelGrid,
pcl::EuclideanClusterExtraction, the foreground share per cluster), compiled here with g++ against the system's
PCL (``apt-get install libpcl-dev``; without it the bench says so and stops). Both run on the no-ground clouds of
simulated 79k-point ToF frames (a Turtlebot driving a square in a furnished room): rptrack's tracker (default
profile, 1 thread and every core) records each frame's no-ground cloud and its stage times, and the PCL program
reads the same clouds from a file. Per frame the table compares the background stage, the cluster stage (ours
also boxes the valid clusters; PCL's does not) and both; the foreground counts and valid clusters of the two
say they did the same work. Ours matches every point here, as PCL's does (the default profile matches the
cluster stage's voxels instead, ``background.on_voxels``, a third of the matches: tracker.py).

    python benches/bench_pcl.py [--points 79000] [--frames 40] [--threads 0]
"""

from __future__ import annotations

import argparse
import os
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_frame import frames_with  # noqa: E402
from rptrack import RobotModel, Tracker, TrackerConfig, _core  # noqa: E402

PCL_MODULES = ["pcl_kdtree", "pcl_octree", "pcl_segmentation", "pcl_filters", "pcl_search", "pcl_common"]
SOURCE = Path(__file__).with_name("pcl_stages.cpp")
WARM = 2  # frames left out of the medians: the first starts the background model


def build(out: Path) -> Path | None:
    """The PCL program compiled into ``out``, or None (with why) where PCL or a compiler is missing."""
    if shutil.which("g++") is None or shutil.which("pkg-config") is None:
        print("g++ or pkg-config not found: the PCL baseline cannot be built here")
        return None
    flags = subprocess.run(["pkg-config", "--cflags", "--libs", *PCL_MODULES], capture_output=True, text=True)
    if flags.returncode:
        print(f"PCL not found ({flags.stderr.strip().splitlines()[0]}): apt-get install libpcl-dev")
        return None
    exe = out / "pcl_stages"
    cmd = ["g++", "-O3", "-march=native", "-std=c++17", str(SOURCE), "-o", str(exe), *flags.stdout.split()]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode:
        print(f"the PCL baseline did not compile:\n{res.stderr[-2000:]}")
        return None
    return exe


def track(frames, threads: int):
    """Per frame (after ours ran it): stamp, no-ground cloud, background and cluster seconds, foreground
    count, valid clusters."""
    # Every point matched, as the PCL program does (the default profile matches voxels: background.on_voxels),
    # so that both do the same work.
    config = TrackerConfig(profile="default", threads=threads, background={"on_voxels": False})
    tracker = Tracker([RobotModel("turtlebot", 0.36, 0.354, 0.354)], config)
    rows = []
    for points, stamp in frames:
        tracker.process(points, stamp)
        t = tracker.timings
        last = tracker.clusters.last
        n_valid = int(last.valid.sum()) if last is not None else 0
        rows.append((stamp, tracker.last_no_ground.copy(), t["background"], t["clusters"],
                     int(tracker.last_foreground.sum()), n_valid))
    return rows


def write_frames(path: Path, rows) -> None:
    with open(path, "wb") as fh:
        fh.write(b"RPTF" + struct.pack("<I", len(rows)))
        for stamp, cloud, *_ in rows:
            pts = np.ascontiguousarray(cloud, dtype="<f4")
            fh.write(struct.pack("<dI", float(stamp), len(pts)))
            fh.write(pts.tobytes())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=79_000)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--threads", type=int, default=0, help="the second run's threads (0: every core)")
    args = ap.parse_args(argv)
    n = _core.resolve_threads(args.threads)
    frames, res = frames_with(args.points, args.frames)
    cfg = TrackerConfig(profile="default")
    bg, cl = cfg.background, cfg.clusters
    with tempfile.TemporaryDirectory() as tmp:
        exe = build(Path(tmp))
        if exe is None:
            return
        ours = {1: track(frames, 1), n: track(frames, n)}
        data = Path(tmp) / "frames.bin"
        write_frames(data, ours[1])
        params = [bg.corr_dist, bg.threshold, bg.fade_in, bg.fade_out, bg.initial_probability, cl.voxel, cl.radius,
                  cl.min_fg_share]
        run = subprocess.run([str(exe), str(data), *map(str, params)], capture_output=True, text=True, check=True)
    pcl = np.array([[float(v) for v in line.split()] for line in run.stdout.splitlines()])
    pts = np.mean([len(r[1]) for r in ours[1]])
    print(f"{len(frames)} frames of {res[0]}x{res[1]} ToF, {pts:.0f} no-ground points a frame; medians of frames "
          f"{WARM}.. in ms; PCL {'/'.join(m.split('_')[1] for m in PCL_MODULES)}, g++ -O3, one thread")
    print(f"  {'stage':<24}{'PCL':>9}{'ours 1 thr':>12}{f'ours {n} thr':>12}{'PCL / ours 1':>14}"
          f"{f'PCL / ours {n}':>14}")
    w = slice(WARM, None)
    med_pcl = {"background": np.median(pcl[w, 1]), "clusters": np.median(pcl[w, 2]),
               "both": np.median(pcl[w, 1] + pcl[w, 2])}
    for name, col in (("background", 2), ("clusters", 3)):
        a = 1000 * np.median([r[col] for r in ours[1][w]])
        b = 1000 * np.median([r[col] for r in ours[n][w]])
        print(f"  {name:<24}{med_pcl[name]:9.2f}{a:12.2f}{b:12.2f}{med_pcl[name] / a:14.1f}{med_pcl[name] / b:14.1f}")
    a = 1000 * np.median([r[2] + r[3] for r in ours[1][w]])
    b = 1000 * np.median([r[2] + r[3] for r in ours[n][w]])
    print(f"  {'both':<24}{med_pcl['both']:9.2f}{a:12.2f}{b:12.2f}{med_pcl['both'] / a:14.1f}"
          f"{med_pcl['both'] / b:14.1f}")
    fg_ours = np.array([r[4] for r in ours[1]], float)
    print(f"  same work: foreground points per frame PCL {np.mean(pcl[w, 3]):.0f}, ours {np.mean(fg_ours[w]):.0f} "
          f"(frames differing by more than 1%: {int(np.sum(np.abs(pcl[w, 3] - fg_ours[w]) > 0.01 * fg_ours[w] + 1))}"
          f"); valid clusters per frame PCL {np.mean(pcl[w, 4]):.2f}, ours {np.mean([r[5] for r in ours[1][w]]):.2f}; "
          f"background points at the end PCL {int(pcl[-1, 5])}")
    print(f"  (the cpu count here: {os.cpu_count()})")


if __name__ == "__main__":
    main()
