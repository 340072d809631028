"""The velocity side output: per robot, stamp, position, velocity, speed and heading, as CSV or JSON.

TUM files have no room for velocities, which a filtered track has; labs want them to check a controller
or a speed limit. CSV streams (a line per pose, flushed, like the TUM writer); JSON is one document with
the columns named once, written when the run ends.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path

from rptrack.io.files import atomic_text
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
    """Writes one robot's velocities: streamed line by line for CSV, as a whole on :meth:`close` for JSON."""

    def __init__(self, path: str | Path, fmt: str, robot: str, frame: str = ""):
        if fmt not in FORMATS:
            raise ValueError(f"velocity format must be one of {', '.join(FORMATS)}, got {fmt!r}")
        self.path, self.fmt, self.robot, self.frame = Path(path), fmt, robot, frame
        self.rows: list[list[float]] = []
        self._fh = None
        if fmt == "csv":
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.path, "w", encoding="ascii")  # noqa: SIM115 - closed in close()
            self._fh.write(_csv_header(robot, frame))
            self._fh.flush()

    def write(self, pose: Pose):
        row = _row(pose)
        if self._fh is not None:
            self._fh.write(_csv_line(row))
            self._fh.flush()
        else:
            self.rows.append(row)

    def close(self):
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        elif self.fmt == "json":
            _write_rows(self.path, "json", self.robot, self.frame, self.rows)


def write_velocities(path: str | Path, fmt: str, robot: str, poses: Iterable[Pose], frame: str = ""):
    """The whole file at once (the smoothed trajectory at the end of a recording), replaced atomically."""
    _write_rows(path, fmt, robot, frame, [_row(p) for p in poses])


def _csv_header(robot: str, frame: str) -> str:
    return f"# robot {robot}; frame {frame}; m, m/s, rad\n" + ",".join(COLUMNS) + "\n"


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
