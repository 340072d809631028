"""The optional rerun view: written to an .rrd file where rerun-sdk is installed, a clear error where not."""

from __future__ import annotations

import sys

import pytest
from typer.testing import CliRunner

from rptrack.cli import app


def test_view_without_rerun_is_a_one_line_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun -> ImportError
    res = CliRunner().invoke(app, ["demo", "--duration", "2", "--out", str(tmp_path), "--view"])
    assert res.exit_code != 0
    assert res.stderr.strip() == "rptrack: error: the 3-D view needs rerun-sdk: pip install rerun-sdk"


def test_demo_view_is_recorded(tmp_path):
    pytest.importorskip("rerun")
    rrd = tmp_path / "demo.rrd"
    res = CliRunner().invoke(app, ["demo", "--duration", "6", "--out", str(tmp_path), "--save-view", str(rrd)])
    assert res.exit_code == 0, res.output
    assert rrd.stat().st_size > 100_000
