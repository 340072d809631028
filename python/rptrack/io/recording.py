"""One interface over every reader: :func:`open_recording` chooses the reader from the path.

The readers share the :class:`~rptrack.io.base.Recording` base (stamp order, several topics, start and
duration windows), which lives in :mod:`rptrack.io.base` so that the readers and this module import
each other in one direction only; it is re-exported here.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from rptrack.io.bag import open_bag
from rptrack.io.base import REORDER_FRAMES_PER_TOPIC, Recording, choose_topics
from rptrack.io.folder import FolderRecording, frame_files
from rptrack.io.frames import RecordingError
from rptrack.io.pcd import CLOUD_SUFFIXES

__all__ = ["BAG_SUFFIXES", "REORDER_FRAMES_PER_TOPIC", "Recording", "choose_topics", "open_recording"]

BAG_SUFFIXES = (".bag", ".mcap", ".db3")


def open_recording(path: str | Path, topics: str | Iterable[str] | None = None, start: float | None = None,
                   duration: float | None = None, *, all_topics: bool = False) -> Recording:
    """Opens a recording, choosing the reader from the path.

    - ``.bag`` (ROS 1), a folder with ``metadata.yaml`` (ROS 2 bag, sqlite3 or mcap storage), ``.db3``,
      ``.mcap`` (ROS 2 or ros1 profile): :class:`rptrack.io.bag.BagRecording` (rosbags), or
      :class:`rptrack.io.mcap_file.McapRecording` (mcap) for a .mcap file; a damaged one, or a ROS 2 bag folder
      without its ``metadata.yaml`` (a recorder that was killed): :class:`rptrack.io.salvage.SalvagedRecording`, the
      messages up to the damage;
    - a folder of ``.pcd`` / ``.ply`` / ``.npy`` files, or one such file: :class:`rptrack.io.folder.FolderRecording`.

    ``topics``: a PointCloud2 topic or a list of them (None: the only one there is); ``all_topics``: every
    PointCloud2 topic of the recording. Raises
    :class:`RecordingError` (one line naming the path) for anything that cannot be read.
    """
    p = Path(path)
    if not p.exists():
        raise RecordingError(f"{p}: no such file or folder")
    if p.is_dir():
        if (p / "metadata.yaml").is_file():
            return open_bag(p, topics, start, duration, all_topics=all_topics)
        if frame_files(p):
            return FolderRecording(p, topics, start, duration)
        storage = sorted(q.name for q in p.iterdir() if q.suffix in (".db3", ".mcap"))
        if storage:
            # What a recorder leaves when it is killed: metadata.yaml is written when it stops.
            from rptrack.io.salvage import SalvagedRecording

            return SalvagedRecording(p, topics, start, duration, all_topics=all_topics,
                                     reason=f"no metadata.yaml beside {', '.join(storage[:3])}: the recorder did "
                                     "not stop cleanly; `ros2 bag reindex` rebuilds it")
        if not any(p.iterdir()):
            raise RecordingError(f"{p}: empty folder, no frames to read")
        raise RecordingError(f"{p}: no point-cloud frames (.pcd, .ply, .npy) and no ROS 2 bag (metadata.yaml) "
                             "in this folder")
    suffix = p.suffix.lower()
    if suffix in BAG_SUFFIXES:
        return open_bag(p, topics, start, duration, all_topics=all_topics)
    if suffix in CLOUD_SUFFIXES:
        return FolderRecording(p, topics, start, duration)
    raise RecordingError(f"{p}: not a recording (expected a .bag, .mcap or .db3 file, a ROS 2 bag folder, "
                         "or .pcd/.ply/.npy frames)")
