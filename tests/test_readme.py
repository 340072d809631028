"""The README's Python API example runs as written, on the recording the README tells a user to simulate."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _api_example() -> str:
    text = README.read_text(encoding="utf-8")
    match = re.search(r"## Python API.*?```python\n(.*?)```", text, re.S)
    assert match, "the README has no Python API example"
    return match.group(1)


def test_the_readme_api_example_runs(tmp_path, monkeypatch, capsys):
    from rptrack.sim.bag import write_bag
    from rptrack.sim.scenarios import make_scenario

    code = _api_example()
    # The README says to run `rptrack simulate tof_turtlebot_square --duration 10 --out sim` first.
    assert "rptrack simulate tof_turtlebot_square --duration 10 --out sim" in README.read_text(encoding="utf-8")
    write_bag(make_scenario("tof_turtlebot_square", duration=10.0, seed=0), tmp_path / "sim" / "recording", "mcap")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)  # noqa: S102 - the documented example itself
    out = capsys.readouterr().out
    assert "poses are in" in out and " turtlebot [" in out
    smoothed = namespace["smoothed"]
    assert len(smoothed) >= 45  # 50 frames, the robot in view from the first
    assert set(namespace["tracker"].timings) == {"input", "ground", "background", "clusters", "tracking", "refine"}


def test_the_readme_model_table_is_the_library():
    """The model table in the README is what `rptrack models` prints (one set of sizes everywhere)."""
    from rptrack.models import library

    text = README.read_text(encoding="utf-8")
    for name, model in library().items():
        row = re.search(rf"^{re.escape(name)}\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s", text, re.M)
        assert row, f"{name} missing from the README's model table"
        assert [float(v) for v in row.groups()] == pytest.approx([model.length, model.width, model.height], abs=5e-4)
