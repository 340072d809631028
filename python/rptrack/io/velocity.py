"""The velocity side output: per robot, stamp, position, velocity, speed and heading, as CSV or JSON.

TUM files have no room for velocities, which a filtered track has; labs want them to check a controller
or a speed limit. CSV streams (a line per pose, flushed, like the TUM writer, into ``PATH.partial`` moved
into place at the end); JSON is one document with the columns named once, written when the run ends. Either replaces an
existing file only when there is at least one row (:mod:`rptrack.io.files`). ``yaw`` is nan where the
heading was not observed (a drone in the air, a round robot before it first moved).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path

from rptrack.io.files import StagedText, atomic_text
from rptrack.types import Pose

FORMATS = ("csv", "json")
COLUMNS = ("stamp", "x", "y", "z", "vx", "vy", "vz", "speed", "yaw")


def velocity_path(tum_path: Path, fmt: str) -> Path:
    """Beside the robot's TUM file: ``traj.tum`` -> ``traj.velocity.csv``."""
    return tum_path.with_name(f"{tum_path.stem}.velocity.{fmt}")


def _row(pose: Pose) -> list[float]:
    v = pose.velocity
    vx, vy, vz = (float("nan"),) * 3 if v is None else (float(c) for c in v)
    speed = math.sqrt(vx * vx + vy * vy + vz * vz) if v is not None else float("nan")
    return [float(pose.stamp), *(float(c) for c in pose.position), vx, vy, vz, speed, float(pose.yaw)]


def _csv_line(row: list[float]) -> str:
    return f"{row[0]!r}," + ",".join(f"{c:.6f}" for c in row[1:]) + "\n"


class VelocityWriter:
    """Writes one robot's velocities: streamed line by line for CSV, as a whole on :meth:`close` for JSON;
    :meth:`close` leaves an existing file alone when no row was written, as :meth:`discard` always does."""

    def __init__(self, path: str | Path, fmt: str, robot: str, frame: str = ""):
        if fmt not in FORMATS:
            raise ValueError(f"velocity format must be one of {', '.join(FORMATS)}, got {fmt!r}")
        self.path, self.fmt, self.robot, self.frame = Path(path), fmt, robot, frame
        self.rows: list[list[float]] = []
        self.count = 0
        self._out = None
        self._closed = False
        if fmt == "csv":
            self._out = StagedText(self.path)
            self._out.write(_csv_header(robot, frame))

    def write(self, pose: Pose):
        row = _row(pose)
        self.count += 1
        if self._out is not None:
            self._out.write(_csv_line(row))
        else:
            self.rows.append(row)

    def close(self) -> bool:
        """Put the rows in place when there are any; True when ``path`` was written."""
        if self._closed:
            return False
        self._closed = True
        if not self.count:
            self.discard()
            return False
        if self._out is not None:
            return self._out.commit()
        _write_rows(self.path, "json", self.robot, self.frame, self.rows)
        return True

    def discard(self):
        """Drop what was written; ``path`` stays as it was."""
        self._closed = True
        if self._out is not None:
            self._out.discard()


def write_velocities(path: str | Path, fmt: str, robot: str, poses: Iterable[Pose], frame: str = ""):
    """The whole file at once (the smoothed trajectory at the end of a recording), replaced atomically."""
    _write_rows(path, fmt, robot, frame, [_row(p) for p in poses])


def _csv_header(robot: str, frame: str) -> str:
    return (f"# robot {robot}; frame {frame}; m, m/s, rad; yaw nan where the heading was not observed\n"
            + ",".join(COLUMNS) + "\n")


def _write_rows(path, fmt: str, robot: str, frame: str, rows: list[list[float]]):
    with atomic_text(path) as fh:
        if fmt == "csv":
            fh.write(_csv_header(robot, frame))
            fh.writelines(_csv_line(r) for r in rows)
        else:
            clean = [[None if isinstance(c, float) and not math.isfinite(c) else c for c in r] for r in rows]
            json.dump({"robot": robot, "frame": frame, "units": "m, m/s, rad", "columns": list(COLUMNS),
                       "rows": clean}, fh)


def read_velocities(path: str | Path):
    """(T, 9) array of a velocity CSV or JSON file (columns as :data:`COLUMNS`)."""
    import numpy as np

    path = Path(path)
    if path.suffix == ".json":
        doc = json.loads(path.read_text(encoding="utf-8"))
        return np.array([[np.nan if c is None else c for c in r] for r in doc["rows"]], float).reshape(-1, 9)
    return np.loadtxt(path, delimiter=",", comments="#", skiprows=2, ndmin=2).reshape(-1, 9)
