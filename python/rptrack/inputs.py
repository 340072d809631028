"""Which recordings the command line's inputs name: recordings, folders of them searched recursively, glob
patterns and ``@LIST`` files (:func:`find_recordings`), and how many processes a dataset run may use.

Apart from :mod:`rptrack.batch` (the process pool, the summaries) so that a single recording's run, which
needs only this, does not import the pool's machinery (multiprocessing, concurrent.futures: issue 12's start-up).
"""

from __future__ import annotations

import glob
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Inputs", "default_jobs", "find_recordings"]

GLOB_CHARS = re.compile(r"[*?\[]")


def _is_recording_dir(p: Path) -> bool:
    from rptrack.io.folder import frame_files

    if (p / "metadata.yaml").is_file():
        return True
    try:
        return bool(frame_files(p))
    except Exception:  # an unreadable folder: open_recording gives its error when it is tracked
        return False


def _scan(folder: Path) -> list[Path]:
    """The recordings under ``folder``: ROS 2 bag folders (``metadata.yaml``), folders of frames, and
    .bag/.mcap/.db3 files outside a ROS 2 bag folder; hidden folders and ``*.partial`` leftovers skipped."""
    from rptrack.io.recording import BAG_SUFFIXES

    found = []
    for root, dirs, files in os.walk(folder):
        here = Path(root)
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        if here != folder and _is_recording_dir(here):
            found.append(here)
            dirs[:] = []
            continue
        found += [here / f for f in sorted(files) if Path(f).suffix.lower() in BAG_SUFFIXES]
    return found


@dataclass
class Inputs:
    """What the command line's inputs resolve to: the recordings, the inputs that gave none (with why), and
    whether this is a dataset run (several recordings, a folder of them, or a pattern) or a single one."""

    recordings: list[Path] = field(default_factory=list)
    missing: list[tuple[str, str]] = field(default_factory=list)
    many: bool = False


def find_recordings(inputs: Sequence[str | Path]) -> Inputs:
    """Resolves the inputs in their order (each recording once). A path that is itself a recording (a file,
    a ROS 2 bag folder, a folder of frames) is taken as it is; another folder is searched recursively; a
    pattern with ``*``, ``?`` or ``[`` that names no existing path is expanded (``**`` spans folders);
    ``@FILE`` reads the inputs from FILE, one a line (``#`` comments; relative to FILE's folder)."""
    res = Inputs(many=len(inputs) > 1)
    seen: set[Path] = set()

    def add(p: Path):
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            res.recordings.append(p)

    items = []
    for item in inputs:
        text = str(item)
        if text.startswith("@") and not Path(text).exists():  # @FILE: a list of recordings, one per line
            res.many = True
            listing = Path(text[1:])
            try:
                lines = listing.read_text(encoding="utf-8").splitlines()
            except (OSError, UnicodeDecodeError) as err:
                res.missing.append((text, f"cannot read the list ({getattr(err, 'strerror', None) or err})"))
                continue
            for line in lines:
                entry = line.strip()
                if entry and not entry.startswith("#"):
                    items.append(entry if Path(entry).is_absolute() else str(listing.parent / entry))
        else:
            items.append(text)
    for text in items:
        p = Path(text)
        if not p.exists() and GLOB_CHARS.search(text):
            res.many = True
            matches = sorted(glob.glob(text, recursive=True))
            if not matches:
                res.missing.append((text, "the pattern matches no file or folder"))
            for m in matches:
                mp = Path(m)
                for r in ([mp] if mp.is_file() or _is_recording_dir(mp) else _scan(mp)):
                    add(r)
        elif p.is_dir() and not _is_recording_dir(p):
            res.many = True
            found = _scan(p)
            if not found:
                res.missing.append((text, "no recordings (.bag, .mcap, .db3, ROS 2 bag folders, folders of "
                                          ".pcd/.ply/.npy frames) in this folder"))
            for r in found:
                add(r)
        elif p.exists():
            add(p)
        else:
            res.missing.append((text, "no such file or folder"))
    return res


def default_jobs() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)
