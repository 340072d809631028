"""TUM trajectory files (``t x y z qx qy qz qw``), the format ``evo`` reads.

Stamps are written with full double precision (``repr``), so nanosecond-stamped recordings survive the
round trip. Nothing here truncates an existing file before there is something to replace it with
(:mod:`rptrack.io.files`): the writer streams to ``PATH.partial`` (flushed every line, so an interrupted
run keeps every pose already computed) and moves it into place at the end; whole files are replaced
atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rptrack.io.files import StagedText, atomic_text
from rptrack.types import Pose

HEADING_NOTE = ("quaternion: the heading (a yaw about z; roll and pitch are not estimated); the identity "
                "quaternion 0 0 0 1 where the heading was not observed (yaw nan in the velocity file)")


def unobserved_note(n_unobserved: int, n: int) -> str | None:
    """The header line saying how many poses have no observed heading (None when all have one)."""
    if not n_unobserved:
        return None
    return (f"heading not observed in {n_unobserved} of {n} poses (identity quaternion): a robot in the air shows "
            "no yaw and need not fly where it faces (its direction of travel is in the velocity file), and a "
            "robot's heading is known only once it has moved")


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(qx, qy, qz, qw) of a rotation by ``yaw`` about z; the identity for a heading that was not observed
    (``yaw`` nan), which the file's header note (:data:`HEADING_NOTE`) says."""
    yaw = float(yaw)
    if not np.isfinite(yaw):
        return 0.0, 0.0, 0.0, 1.0
    return 0.0, 0.0, float(np.sin(yaw / 2.0)), float(np.cos(yaw / 2.0))


def format_line(stamp: float, position, yaw: float) -> str:
    qx, qy, qz, qw = yaw_to_quaternion(yaw)
    x, y, z = (float(v) for v in position)
    return f"{float(stamp)!r} {x:.6f} {y:.6f} {z:.6f} {qx:.9f} {qy:.9f} {qz:.9f} {qw:.9f}\n"


class TumWriter:
    """Writes poses to a TUM file as they come, without touching an existing file until there is a result.

    Lines go (flushed) to ``PATH.partial`` beside the target (:class:`~rptrack.io.files.StagedText`), so a
    long run can be watched and a crash keeps them. :meth:`close` moves them onto ``PATH`` when at least one
    pose was written and otherwise drops them: a run that produced nothing leaves an earlier result as it
    was. :meth:`replace` puts a whole new trajectory in place instead (the smoothed one, at the end of a
    recording). The first comments are ``title`` (what the file is), when given, and :data:`HEADING_NOTE`,
    what the quaternions mean.
    """

    def __init__(self, path: str | Path, title: str | None = None):
        self._out = StagedText(path)
        self.path = self._out.path
        self.existed = self.path.exists()  # an earlier result is there: an interrupted run must not replace it
        self.count = 0
        self.unobserved = 0  # poses written without an observed heading
        self.comments: list[str] = []
        if title:
            self.comment(title)
        self.comment(HEADING_NOTE)

    @property
    def staging(self) -> Path:
        """Where the poses are while the run goes (``PATH.partial``)."""
        return self._out.staging

    def comment(self, text: str):
        """A '#' line (evo and read_tum skip them): what the file is, which frame its poses are in."""
        self.comments.append(text)
        self._out.write(f"# {text}\n")

    def write(self, pose: Pose):
        self._out.write(format_line(pose.stamp, pose.position, pose.yaw))
        self.count += 1
        self.unobserved += not np.isfinite(pose.yaw)

    def close(self, note: str | None = None, keep_existing: bool = False) -> bool:
        """Put the poses written in place (with a last comment ``note``, e.g. why the run stopped) when there
        is at least one, else drop them. True when ``path`` was written. With ``keep_existing`` (a run that
        stopped early) a file that was at ``path`` before the run is left as it was and the poses stay in
        :attr:`staging` beside it."""
        if self._out.closed:
            return False
        if not self.count:
            self._out.discard()
            return False
        for text in (unobserved_note(self.unobserved, self.count), note):
            if text:
                self.comment(text)
        if keep_existing and self.existed:
            self._out.keep()
            return False
        return self._out.commit()

    def discard(self):
        """Drop what was written; ``path`` stays as it was."""
        self._out.discard()

    def replace(self, poses, comments=None) -> bool:
        """Write ``poses`` as the whole file (after ``comments``, by default this writer's), atomically, in
        place of the poses streamed so far."""
        poses = list(poses)
        comments = list(self.comments if comments is None else comments)
        note = unobserved_note(sum(not np.isfinite(p.yaw) for p in poses), len(poses))
        lines = [*(f"# {c}\n" for c in [*comments, *([note] if note else [])]),
                 *(format_line(p.stamp, p.position, p.yaw) for p in poses)]
        return self._out.replace(lines)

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
    with atomic_text(path) as fh:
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


def read_comments(path: str | Path) -> list[str]:
    """The '#' lines at the top of a TUM file, without the '#' (what rptrack says the file is: its frame,
    what its quaternions mean)."""
    out = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            line = line.strip()
            if line and not line.startswith("#"):
                break
            if line:
                out.append(line[1:].strip())
    return out
