"""Determinism (issue 13 item 5): the same recording gives byte-identical TUM and velocity files, run after
run and whatever the number of kernel threads.

The recordings are simulated bags tracked through the real path (``track_recording``, and ``rptrack track``
once): a ToF camera publishing organised clouds (about 100k pixels a frame, so the kernels' parallel paths
run; the flying-pixel filter works on the image grid) with two robots, and an integrated Livox-like LiDAR
with a drone. What is compared is every file a run writes, byte for byte, headers included: a header that
carried a wall-clock date or a run time, a set's iteration order or a parallel float sum would show here.
The kernels' own 1-vs-N-thread checks are in test_threads.py.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from rptrack import TrackerConfig, _core
from rptrack.cli import app
from rptrack.io.tum import read_tum
from rptrack.offline import track_recording
from rptrack.sim.bag import write_bag
from rptrack.sim.scenarios import make_scenario

# name -> (duration (s), profiles that track it in that time: the paper profile finds no drone in 6 s)
SCENARIOS = {"tof_two_robots": (8.0, ("default", "paper")), "avia_random_flight": (6.0, ("default",))}
THREADS = (1, 3, 1, 0)  # one thread twice (run to run), a pool larger than this machine's cores, every core


@pytest.fixture(autouse=True)
def _restore_threads():
    """The tracker sets the calling thread's kernel threads from its config: put back what was there."""
    before = _core.get_threads()
    yield
    _core.set_threads(before)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """name -> (bag, models, integration window)."""
    root = tmp_path_factory.mktemp("determinism")
    out = {}
    for name, (duration, _) in SCENARIOS.items():
        sc = make_scenario(name, duration=duration)
        write_bag(sc, root / name, "mcap", organised=True)
        out[name] = (root / name, [a.robot.model for a in sc.actors], sc.integrate)
    return out


def written(folder: Path) -> dict[str, bytes]:
    """Every file a run left in ``folder``, by name (a leftover ``.partial`` would show as a difference)."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize(("name", "profile"), [(n, p) for n, (_, ps) in SCENARIOS.items() for p in ps])
def test_runs_and_thread_counts_write_identical_files(recordings, tmp_path, name, profile):
    bag, models, integrate = recordings[name]
    runs = []
    for i, threads in enumerate(THREADS):
        folder = tmp_path / f"run{i}"
        folder.mkdir()
        cfg = TrackerConfig(profile=profile, threads=threads)
        summary = track_recording(bag, models, folder / "est.tum", config=cfg, integrate=integrate)
        assert all(summary.written.values()), summary.lines()
        runs.append(written(folder))
    first = runs[0]
    tums = [k for k in first if k.endswith(".tum")]
    assert len(tums) == len(models)
    for k in tums:  # a real trajectory is compared, not two empty files
        assert len(read_tum(tmp_path / "run0" / k)) >= 20, k
    velocities = [k for k in first if ".velocity." in k]
    assert len(velocities) == (len(models) if profile == "default" else 0)
    for threads, files in zip(THREADS[1:], runs[1:], strict=True):
        assert files.keys() == first.keys(), threads
        for k in first:
            assert files[k] == first[k], f"{k} differs with threads={threads}"


def test_the_command_line_writes_the_same_bytes_with_one_and_several_threads(recordings, tmp_path):
    bag, models, _ = recordings["tof_two_robots"]
    specs = [x for m in models for x in ("--model", f"{m.name}={m.length},{m.width},{m.height}")]
    runs = []
    for threads in (1, 3):
        folder = tmp_path / f"t{threads}"
        folder.mkdir()
        res = CliRunner().invoke(app, ["track", str(bag), *specs, "--out", str(folder / "est.tum"),
                                       "--threads", str(threads), "--quiet"], catch_exceptions=False)
        assert res.exit_code == 0, res.output + res.stderr
        runs.append(written(folder))
    assert len(runs[0]) == 2 * len(models)  # a TUM and a velocity file per robot
    assert runs[0] == runs[1]
