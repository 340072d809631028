"""Whole datasets in one call: finding recordings, naming their results folders, the process pool, the
tables, ground-truth matching, and `rptrack eval` over a results folder."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import tomllib
from typer.testing import CliRunner

from rptrack import cli_dataset
from rptrack.batch import config_toml, recording_names
from rptrack.cli import app
from rptrack.config import TrackerConfig
from rptrack.eval import evaluate
from rptrack.inputs import find_recordings
from rptrack.io.tum import read_tum
from rptrack.results import find_ground_truth, ground_truth_candidates
from rptrack.sim import turtlebot_scenario
from rptrack.sim.bag import write_bag

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def table(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """Three simulated sequences laid out as labs keep them: seqK/recording.bag with its ground truth
    beside it, every recording named alike; 6, 7 and 8 s long, so each folder's results show whose they are."""
    root = tmp_path_factory.mktemp("dataset")
    for k, seconds in enumerate((6.0, 7.0, 8.0), start=1):
        sc = turtlebot_scenario("square", duration=seconds, seed=k)
        (root / f"seq{k}").mkdir()
        write_bag(sc, root / f"seq{k}" / "recording.bag", "ros1")
    return root


def test_inputs_resolve_to_recordings(tmp_path):
    a = tmp_path / "a"
    (a / "ros2bag").mkdir(parents=True)
    (a / "ros2bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (a / "ros2bag" / "ros2bag_0.mcap").write_bytes(b"")  # inside a ROS 2 bag folder: not a recording of its own
    (a / "frames").mkdir()
    (a / "frames" / "0001.pcd").write_bytes(b"")
    (a / ".hidden").mkdir()
    (a / ".hidden" / "old.bag").write_bytes(b"")
    (a / "deep" / "er").mkdir(parents=True)
    (a / "deep" / "er" / "x.mcap").write_bytes(b"")
    (a / "y.bag").write_bytes(b"")
    (a / "notes.txt").write_text("not a recording")

    found = find_recordings([a])
    assert found.many and not found.missing
    assert sorted(p.relative_to(a).as_posix() for p in found.recordings) == ["deep/er/x.mcap", "frames", "ros2bag",
                                                                              "y.bag"]
    # One recording given as it is: not a dataset run. A frames folder or a ROS 2 bag folder is one recording.
    for one in (a / "y.bag", a / "frames", a / "ros2bag"):
        res = find_recordings([one])
        assert not res.many and res.recordings == [one]
    # A pattern (quoted, so the shell did not expand it) is a dataset run, even when it matches one file.
    res = find_recordings([str(a / "**" / "*.mcap")])
    assert res.many and [p.name for p in res.recordings] == ["x.mcap", "ros2bag_0.mcap"]  # sorted paths
    # The same recording twice is tracked once; what names nothing is reported, not fatal.
    res = find_recordings([a / "y.bag", str(a / "y.bag"), tmp_path / "missing.bag", str(tmp_path / "*.nothing")])
    assert res.recordings == [a / "y.bag"]
    assert [why for _, why in res.missing] == ["no such file or folder", "the pattern matches no file or folder"]
    # @LIST: a file naming the inputs, one a line, relative to its own folder.
    listing = tmp_path / "list.txt"
    listing.write_text("# the good runs\na/y.bag\n\na/frames\n" + str(a / "deep") + "\n")
    res = find_recordings([f"@{listing}"])
    assert res.many and res.recordings == [tmp_path / "a" / "y.bag", tmp_path / "a" / "frames",
                                           a / "deep" / "er" / "x.mcap"]
    assert find_recordings([f"@{tmp_path / 'nolist.txt'}"]).missing[0][1].startswith("cannot read the list")
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "readme.md").write_text("x")
    assert "no recordings" in find_recordings([empty]).missing[0][1]


def test_results_folders_never_collide(tmp_path):
    def names(*rel):
        return recording_names([tmp_path / r for r in rel])

    assert names("seq1/recording.bag", "seq2/recording.bag") == ["seq1-recording", "seq2-recording"]
    assert names("lab/a/run.bag", "lab/b/run.bag", "lab/b/other.mcap") == ["a-run", "b-run", "other"]
    assert names("x/a.bag", "x/a.mcap") == ["a-bag", "a-mcap"]
    assert names("a/Run.bag", "b/run.bag") == ["a-Run", "b-run"]  # a case-insensitive disk would merge them
    assert names("x/my run (2).bag") == ["my_run_2"]
    assert names("2024/05/01/rec.bag", "2024/06/01/rec.bag") == ["05-01-rec", "06-01-rec"]


def test_the_configuration_written_reads_back_the_same():
    changed = TrackerConfig(profile="paper", background={"corr_dist": 0.15}, tracking={"validation_time": 1.5})
    for cfg in (TrackerConfig(profile="paper"), TrackerConfig(profile="default"), changed):
        assert TrackerConfig(**tomllib.loads(config_toml(cfg))) == cfg
    assert "corr_dist = 0.15" in config_toml(changed)


def test_ground_truth_is_matched_by_recording_and_robot(tmp_path):
    data = tmp_path / "data"
    (data / "seq1").mkdir(parents=True)
    bag = data / "seq1" / "run.bag"
    bag.write_bytes(b"")
    # Beside the recording only names that say ground truth: an earlier estimate must never be taken for it.
    (data / "seq1" / "turtlebot.tum").write_text("1 0 0 0 0 0 0 1\n")
    assert find_ground_truth("turtlebot", 1, recording=bag) is None
    (data / "seq1" / "ground_truth.tum").write_text("1 0 0 0 0 0 0 1\n")
    assert find_ground_truth("turtlebot", 1, recording=bag) == data / "seq1" / "ground_truth.tum"
    assert find_ground_truth("turtlebot", 2, recording=bag) is None  # whose would it be, with two robots?
    (data / "seq1" / "run_ground_truth_turtlebot.tum").write_text("1 0 0 0 0 0 0 1\n")
    assert find_ground_truth("turtlebot", 2, recording=bag) == data / "seq1" / "run_ground_truth_turtlebot.tum"
    assert find_ground_truth("turtlebot", 1, recording=bag) == data / "seq1" / "run_ground_truth_turtlebot.tum"
    # Under a ground-truth folder: the recording's place in the dataset, then the results folder's name.
    gt = tmp_path / "gt"
    where = {"root": gt, "relative": Path("seq1/run.bag"), "name": "seq1-run"}
    order = ground_truth_candidates("turtlebot", 1, **where)
    assert order[:4] == [gt / "seq1" / "ground_truth_turtlebot.tum", gt / "seq1" / "run_ground_truth_turtlebot.tum",
                         gt / "seq1" / "run_turtlebot.tum", gt / "seq1" / "turtlebot.tum"]
    assert gt / "seq1-run_turtlebot.tum" in order and len(order) == len(set(order))
    gt.mkdir()
    (gt / "seq1-run.tum").write_text("1 0 0 0 0 0 0 1\n")
    assert find_ground_truth("turtlebot", 1, **where) == gt / "seq1-run.tum"
    (gt / "seq1").mkdir()
    (gt / "seq1" / "turtlebot.tum").write_text("1 0 0 0 0 0 0 1\n")
    assert find_ground_truth("turtlebot", 1, **where) == gt / "seq1" / "turtlebot.tum"


def test_three_recordings_with_two_jobs_then_one_eval(dataset, tmp_path):
    """The README's example: a dataset tracked by two processes into one results folder, then evaluated
    against its ground truth in one `rptrack eval` call."""
    out = tmp_path / "results"
    res = run("track", dataset, "--model", "turtlebot", "--jobs", "2", "--out", out)
    assert res.exit_code == 0, res.output + res.stderr
    assert "tracking 3 recordings in 2 processes" in res.stdout
    rows = table(out / "summary.csv")
    assert [r["recording"] for r in rows] == ["seq1-recording", "seq2-recording", "seq3-recording"]
    for k, (row, seconds) in enumerate(zip(rows, (6.0, 7.0, 8.0), strict=True), start=1):
        folder = out / row["recording"]
        summary = json.loads((folder / "summary.json").read_text())
        # Each folder holds its own recording's results (the names collide; the folders do not).
        assert summary["input"] == str((dataset / f"seq{k}" / "recording.bag").resolve())
        assert summary["status"] == "ok" and summary["merged_frames"] == int(seconds * 5) == int(row["frames"])
        robot = summary["robots"]["turtlebot"]
        est = read_tum(folder / "turtlebot.tum")
        assert robot["poses"] == len(est) == int(row["poses"]) and robot["tracked_fraction"] > 0.8
        assert (folder / "turtlebot.velocity.csv").is_file()
        # The configuration used, as given (threads: the cores shared out among the jobs, at least 1 each).
        used = TrackerConfig(**tomllib.loads((folder / "config.toml").read_text()))
        assert used.model_dump(exclude={"threads"}) == TrackerConfig().model_dump(exclude={"threads"})
        assert used.threads >= 1
        # The accuracy in the table is that of the file against the ground truth beside the recording.
        gt = read_tum(dataset / f"seq{k}" / "recording_ground_truth.tum")
        acc = evaluate(est, gt, tolerance=0.02)
        assert robot["accuracy"]["rmse"] == pytest.approx(acc.rmse, rel=1e-12)
        assert row["RMSE (cm)"] == f"{100 * acc.rmse:.2f}" and acc.rmse < 0.05
        assert float(row["RMSE aligned (cm)"]) <= float(row["RMSE (cm)"])
    md = (out / "summary.md").read_text()
    assert md.count("\n| seq") == 3 and "| recording | robot | status |" in md
    assert "| seq1-recording | turtlebot | ok |" in res.stdout  # the table is shown too

    res = run("eval", out, dataset)
    assert res.exit_code == 0, res.output + res.stderr
    evals = table(out / "eval.csv")
    assert [r["RMSE (cm)"] for r in evals] == [r["RMSE (cm)"] for r in rows]
    for r in evals:
        assert (out / r["plot / note"]).stat().st_size > 1000 and r["plot / note"].endswith("turtlebot_error.png")
        assert r["ground truth"].endswith("recording_ground_truth.tum")
    assert (out / "eval.md").read_text().count("\n| seq") == 3
    # Without a ground-truth folder the files beside the recordings are found all the same.
    res = run("eval", out, "--tolerance", "0.001")
    assert res.exit_code == 0 and [r["RMSE (cm)"] for r in table(out / "eval.csv")] == [r["RMSE (cm)"] for r in rows]


def test_a_broken_recording_is_reported_and_the_others_tracked(dataset, tmp_path, monkeypatch):
    data = tmp_path / "data"
    (data / "a").mkdir(parents=True)
    (data / "a" / "recording.bag").write_bytes((dataset / "seq1" / "recording.bag").read_bytes())
    (data / "b").mkdir()
    (data / "b" / "recording.bag").write_text("not a bag\n")
    out = tmp_path / "results"
    seen = []
    real = cli_dataset.run_jobs

    def spy(jobs, workers, on_done):  # the table is on disk after every recording, not only at the end
        def check(i, rec):
            on_done(i, rec)
            seen.append(len(table(out / "summary.csv")))
        return real(jobs, workers, check)

    monkeypatch.setattr(cli_dataset, "run_jobs", spy)
    res = run("track", data, "-m", "turtlebot", "-j", "1", "-o", out, "--duration", "4")
    assert res.exit_code == 1
    assert seen == [1, 2]
    err = res.stderr.strip().splitlines()
    assert err == [f"rptrack: error: 1 of 2 recordings failed (b-recording); see {out / 'summary.md'}"]
    rows = {r["recording"]: r for r in table(out / "summary.csv")}
    assert rows["a-recording"]["status"] == "ok" and int(rows["a-recording"]["poses"]) > 10
    assert rows["b-recording"]["status"] == "error" and "recording.bag" in rows["b-recording"]["why / error"]
    assert "Traceback" not in res.output + res.stderr
    assert json.loads((out / "b-recording" / "summary.json").read_text())["status"] == "error"
    assert (out / "a-recording" / "turtlebot.tum").is_file() and not (out / "b-recording" / "turtlebot.tum").exists()


def test_dataset_options_are_checked(dataset, tmp_path):
    for args, needle in (
        (["--jobs", "0"], "--jobs must be 1 or more"),
        (["--rrd", tmp_path / "v.rrd"], "--rrd is for one recording"),
        (["--ground-truth", tmp_path / "nope"], "no such folder"),
    ):
        res = run("track", dataset, "-m", "turtlebot", "-o", tmp_path / "r", *args)
        assert res.exit_code != 0 and needle in res.stderr and len(res.stderr.strip().splitlines()) == 1
    (tmp_path / "file").write_text("x")
    res = run("track", dataset, "-m", "turtlebot", "-o", tmp_path / "file")
    assert res.exit_code != 0 and "is a file" in res.stderr
    res = run("eval", tmp_path)
    assert res.exit_code != 0 and "no recording results" in res.stderr
    res = run("track", dataset / "seq1" / "recording.bag", "-m", "turtlebot", "--ground-truth", dataset)
    assert res.exit_code != 0 and "rptrack eval" in res.stderr


def test_one_recording_into_a_folder_gets_the_dataset_layout(dataset, tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    res = run("track", dataset / "seq2" / "recording.bag", "-m", "turtlebot", "-o", out, "--duration", "3")
    assert res.exit_code == 0, res.output + res.stderr
    summary = json.loads((out / "recording" / "summary.json").read_text())
    assert summary["robots"]["turtlebot"]["poses"] == len(read_tum(out / "recording" / "turtlebot.tum")) > 5
    assert np.isfinite(summary["robots"]["turtlebot"]["accuracy"]["rmse"])


def crash_or_echo(job):
    """A worker's job for the pool test: the process dies on the recording named "crash"."""
    import os

    if job.name == "crash":
        os._exit(3)
    return {"recording": job.name, "status": "ok", "pid": os.getpid()}


def test_a_worker_that_dies_fails_only_its_own_recording(tmp_path):
    from rptrack.batch import make_jobs, run_jobs

    paths = [tmp_path / f"{name}.bag" for name in ("a", "crash", "b", "c", "d")]
    jobs = make_jobs(paths, tmp_path / "out", [], TrackerConfig(), {})
    done = []
    records = run_jobs(jobs, 2, lambda i, rec: done.append(i), work=crash_or_echo)
    assert sorted(done) == [0, 1, 2, 3, 4]
    assert [r["status"] for r in records] == ["ok", "error", "ok", "ok", "ok"]
    assert records[1]["error"] == "the worker process died (out of memory, or a crash)"
    assert (tmp_path / "out" / "crash" / "summary.json").is_file()  # its folder says so too
