"""Readers of recordings and writers of trajectories.

``open_recording(path, topics=None, start=None, duration=None)`` reads ROS 1 bags, ROS 2 bags (sqlite3,
mcap), standalone .mcap/.db3 files and folders of .pcd/.ply/.npy frames behind one interface: an iterable
of :class:`Frame` (points (N,3) float32, stamp, frame_id, topic, per-point times) in stamp order. Every
problem with the input is a :class:`RecordingError` with a one-line message naming the file (and topic).
"""

from rptrack.io.frames import (
    Frame,
    PixelGrid,
    RecordingError,
    RecordingWarning,
    SkipFrame,
    StaticTransform,
    point_times,
)
from rptrack.io.pcd import Cloud, read_cloud, read_npy, read_pcd, read_ply
from rptrack.io.pointcloud2 import decode_cloud, decode_fields, decode_pointcloud2
from rptrack.io.recording import Recording, open_recording

__all__ = [
    "Cloud",
    "Frame",
    "PixelGrid",
    "Recording",
    "RecordingError",
    "RecordingWarning",
    "SkipFrame",
    "StaticTransform",
    "decode_cloud",
    "decode_fields",
    "decode_pointcloud2",
    "open_recording",
    "point_times",
    "read_cloud",
    "read_npy",
    "read_pcd",
    "read_ply",
]
