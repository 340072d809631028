"""The command line as a user meets it: help without type placeholders, units and defaults, results on
stdout and the rest on stderr, --quiet/--verbose, `python -m rptrack`."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
import typer
from typer.testing import CliRunner

from rptrack import __version__
from rptrack.cli import app
from rptrack.sim import turtlebot_scenario
from rptrack.sim.bag import write_bag

runner = CliRunner()
COMMANDS = ("demo", "track", "live", "simulate", "models", "eval")


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("polish") / "square.bag"
    write_bag(turtlebot_scenario("square", duration=4.0, seed=2), path, "ros1")
    return path


@pytest.mark.parametrize("command", COMMANDS)
def test_help_names_no_python_types(command):
    res = runner.invoke(app, [command, "--help"], terminal_width=100)
    assert res.exit_code == 0
    assert not re.search(r"<(bool|str|int|float|path|list\[[^\]]*\])>", res.output), res.output


def test_every_option_says_what_it_takes_and_its_default():
    group = typer.main.get_command(app)
    for name in COMMANDS:
        cmd = group.commands[name]
        for p in cmd.params:
            if p.param_type_name != "option" or p.is_flag or p.count or p.name == "help":
                continue
            assert p.metavar, f"{name} {p.opts[0]}: no metavar"
            shown = p.show_default is not False and p.default is not None
            assert shown or "default" in (p.help or "") or p.required, f"{name} {p.opts[0]}: no default in its help"


def test_python_dash_m_runs_the_cli():
    res = subprocess.run([sys.executable, "-m", "rptrack", "--version"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stdout.strip() == __version__


def test_quiet_prints_only_results_and_verbose_the_pipeline_log(bag, tmp_path):
    out = tmp_path / "t.tum"
    res = runner.invoke(app, ["track", str(bag), "-m", "turtlebot", "-o", str(out), "--quiet"])
    assert res.exit_code == 0, res.output + res.stderr
    lines = res.stdout.strip().splitlines()
    assert len(lines) == 1 and re.fullmatch(rf"turtlebot: \d+ poses -> {re.escape(str(out))}", lines[0]), lines
    assert res.stderr == ""
    res = runner.invoke(app, ["track", str(bag), "-m", "turtlebot", "-o", str(out), "-v"])
    assert res.exit_code == 0
    assert "rptrack: rptrack.offline: time per frame: input" in res.stderr
    assert "poses are in frame" in res.stdout and "time per frame" not in res.stdout  # the log is not a result
    res = runner.invoke(app, ["track", str(bag), "-m", "turtlebot", "-o", str(out), "-q", "-v"])
    assert res.exit_code != 0 and "contradict" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_results_on_stdout_errors_on_stderr(bag, tmp_path):
    out = tmp_path / "t.tum"
    assert runner.invoke(app, ["track", str(bag), "-m", "turtlebot", "-o", str(out), "-q"]).exit_code == 0
    gt = bag.with_name("square_ground_truth.tum")
    res = runner.invoke(app, ["eval", str(out), str(gt), "-q"])
    assert res.exit_code == 0 and res.stderr == "" and res.stdout.count("\n") == 1 and "RMSE" in res.stdout
    res = runner.invoke(app, ["eval", str(out), str(tmp_path / "missing.tum")])
    assert res.exit_code != 0 and res.stdout == "" and res.stderr.startswith("rptrack: error: ")
