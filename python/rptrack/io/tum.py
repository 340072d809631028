"""TUM trajectory files (``t x y z qx qy qz qw``), the format ``evo`` reads.

Stamps are written with full double precision (``repr``), so nanosecond-stamped recordings survive the
round trip. The writer flushes every line: an interrupted run keeps every pose already computed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rptrack.io.files import atomic_text
from rptrack.types import Pose


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(qx, qy, qz, qw) of a rotation by ``yaw`` about z."""
    return 0.0, 0.0, float(np.sin(yaw / 2.0)), float(np.cos(yaw / 2.0))


def format_line(stamp: float, position, yaw: float) -> str:
    qx, qy, qz, qw = yaw_to_quaternion(yaw)
    x, y, z = (float(v) for v in position)
    return f"{float(stamp)!r} {x:.6f} {y:.6f} {z:.6f} {qx:.9f} {qy:.9f} {qz:.9f} {qw:.9f}\n"


class TumWriter:
    """Appends poses to a TUM file as they come."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "w", encoding="ascii")  # noqa: SIM115 - closed in close()
        self.count = 0
        self.comments: list[str] = []

    def comment(self, text: str):
        """A '#' line (evo and read_tum skip them): what the file is, which frame its poses are in."""
        self.comments.append(text)
        self._fh.write(f"# {text}\n")
        self._fh.flush()

    def write(self, pose: Pose):
        self._fh.write(format_line(pose.stamp, pose.position, pose.yaw))
        self._fh.flush()
        self.count += 1

    def close(self):
        self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_tum(path: str | Path) -> np.ndarray:
    """(T,8) array of a TUM file; comment lines (#) and blank lines are skipped."""
    rows = []
    with open(path, encoding="utf-8", errors="strict") as fh:
        try:
            lines = fh.readlines()
        except UnicodeDecodeError:
            raise ValueError(f"{path}: not a text file (a TUM trajectory has lines t x y z qx qy qz qw)") from None
        for n, line in enumerate(lines, 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            parts = line.replace(",", " ").split()
            if len(parts) != 8:
                raise ValueError(f"{path}:{n}: a TUM line has 8 numbers (t x y z qx qy qz qw), got {len(parts)}")
            try:
                rows.append([float(p) for p in parts])
            except ValueError:
                raise ValueError(f"{path}:{n}: not a number in {line!r}") from None
    return np.array(rows, dtype=np.float64).reshape(-1, 8)


def write_tum(path: str | Path, rows: np.ndarray):
    """Writes (T,8) rows, or (T,5) rows of t, x, y, z, yaw."""
    rows = np.asarray(rows, dtype=np.float64)
    with open(path, "w", encoding="ascii") as fh:
        for r in rows:
            if rows.shape[1] == 5:
                fh.write(format_line(r[0], r[1:4], r[4]))
            else:
                fh.write(f"{float(r[0])!r} " + " ".join(f"{v:.9f}" for v in r[1:]) + "\n")


def write_poses(path: str | Path, poses, comments=()):
    """A whole TUM file of :class:`~rptrack.types.Pose` objects, replacing ``path`` atomically (a reader never
    sees half of it, and an interrupted rewrite leaves the old file)."""
    with atomic_text(path) as fh:
        fh.writelines(f"# {c}\n" for c in comments)
        fh.writelines(format_line(p.stamp, p.position, p.yaw) for p in poses)
