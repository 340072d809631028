"""Outputs that never destroy an earlier result: everything is written beside its target first.

A run that fails (every cloud empty, no floor, a bad model) must leave the files of an earlier, good run
byte for byte as they were, and a reader must never see half a file. So every output goes to a temporary
file beside its target (same folder, hence same file system, so the final move is an atomic rename) and
replaces the target only when there is something to put there:

* :func:`replacing` hands out the temporary path for a whole-file output written at once (a plot, an
  extrinsics file): it replaces the target when the block ends without an exception;
* :func:`atomic_text` is the same for a text file written through a file object;
* :class:`StagedText` is for outputs written as a long run goes (the forward trajectory, line by line and
  flushed, so it can be watched and survives a crash as ``TARGET.partial``): :meth:`StagedText.commit` moves
  it onto the target, :meth:`StagedText.discard` drops it and leaves the target alone.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

PARTIAL = ".partial"  # suffix of an output being written as a run goes
TEMPORARY = ".tmp"  # suffix of a whole-file output being written


def beside(path: str | Path, suffix: str) -> Path:
    """The temporary file for ``path``: in the same folder, its name with ``suffix`` added."""
    path = Path(path)
    return path.with_name(path.name + suffix)


@contextmanager
def replacing(path: str | Path, suffix: str = TEMPORARY) -> Iterator[Path]:
    """A temporary path beside ``path`` to write a whole file to; it replaces ``path`` when the block ends
    normally and is removed when it raises (``path`` is then untouched). The folder is created if needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = beside(path, suffix)
    try:
        yield tmp
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


@contextmanager
def atomic_text(path: str | Path) -> Iterator[TextIO]:
    """An ASCII text file that replaces ``path`` only once it is complete: an interrupted rewrite leaves the
    old file in place."""
    with replacing(path) as tmp, open(tmp, "w", encoding="ascii") as fh:
        yield fh


class StagedText:
    """A text file written (and flushed) bit by bit as a run goes, into ``TARGET.partial`` beside its target.

    :meth:`commit` puts it in place (an atomic rename), :meth:`discard` removes it and leaves the target as
    it was; :meth:`replace` puts a whole new content in place instead (the smoothed trajectory at the end
    of a recording) and removes the staged file. Each of them closes the file; later calls do nothing.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.staging = beside(self.path, PARTIAL)
        self._fh: TextIO | None = open(self.staging, "w", encoding="ascii")  # noqa: SIM115 - closed in _close()

    @property
    def closed(self) -> bool:
        return self._fh is None

    def write(self, text: str):
        if self._fh is None:
            raise ValueError(f"{self.path}: the output is already closed")
        self._fh.write(text)
        self._fh.flush()

    def _close(self) -> bool:
        if self._fh is None:
            return False
        self._fh.close()
        self._fh = None
        return True

    def commit(self) -> bool:
        """Move what was written onto the target; False when already closed."""
        if not self._close():
            return False
        self.staging.replace(self.path)
        return True

    def keep(self) -> bool:
        """Close what was written and leave it beside the target as ``TARGET.partial`` (the target stays as
        it was); False when already closed."""
        return self._close()

    def discard(self):
        """Drop what was written; the target stays as it was."""
        self._close()
        self.staging.unlink(missing_ok=True)

    def replace(self, lines) -> bool:
        """Write ``lines`` (strings with their newlines) as the target's whole content, atomically, and drop
        the staged file; False (nothing written) when already closed."""
        if not self._close():
            return False
        try:
            with atomic_text(self.path) as fh:
                fh.writelines(lines)
        finally:
            self.staging.unlink(missing_ok=True)
        return True
