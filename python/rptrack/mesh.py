"""A robot's own surface from its description package's mesh file (STL, OBJ, PLY).

Files are read with trimesh (the ``mesh`` extra), which knows the formats' variants (ASCII and binary STL
and PLY, OBJ with several objects) and merges the corners that STL repeats per triangle, so that the
triangles share edges and a closed surface is seen to be closed. The mesh is then expressed in the frame
of its axis-aligned bounding box centre: a mesh model's pose is that of the box's centre and axes, the same
as a box model's, and its length, width and height are the box's extents along x, y and z (x forward, z up
in ROS descriptions). Nearest-point queries run in Rust (``rptrack._core.Mesh``).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

SUFFIXES = (".stl", ".obj", ".ply")
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}  # names a --model spec may give for a mesh file's unit
EXTRA = "reading mesh files needs trimesh: pip install 'rptrack[mesh]'"


class MeshShape:
    """Vertices (V, 3) float64 and triangles (T, 3) uint32, read-only, in the model's frame.

    Equal to another with the same arrays and hashable (a :class:`~rptrack.types.RobotModel` holding one
    stays a value); pickles as its arrays (the Rust search tree is rebuilt where it is first needed).
    """

    __slots__ = ("vertices", "triangles", "_digest", "_surface")

    def __init__(self, vertices, triangles):
        v = np.array(vertices, dtype=np.float64, order="C")
        t = np.array(triangles, order="C")
        if v.ndim != 2 or v.shape[1] != 3 or t.ndim != 2 or t.shape[1] != 3:
            raise ValueError(f"a mesh needs (V, 3) vertices and (T, 3) triangles, got shapes {v.shape} and {t.shape}")
        if not np.issubdtype(t.dtype, np.integer):
            raise ValueError(f"triangles must be integer vertex indices, got {t.dtype}")
        if t.size and (t.min() < 0 or t.max() >= len(v)):
            raise ValueError(f"triangle indices must be 0 to {len(v) - 1} (the vertices), got {t.min()} to {t.max()}")
        t = t.astype(np.uint32)
        v.flags.writeable = False
        t.flags.writeable = False
        self.vertices, self.triangles = v, t
        self._digest = hashlib.blake2b(v.tobytes() + b"|" + t.tobytes(), digest_size=16).digest()
        self._surface = None

    @property
    def surface(self):
        """The Rust mesh with its search tree (``rptrack._core.Mesh``), built on first use."""
        if self._surface is None:
            from rptrack import _core

            self._surface = _core.Mesh(self.vertices, self.triangles)
        return self._surface

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lowest and highest corner of the triangles' axis-aligned bounding box."""
        used = self.vertices[self.triangles.ravel()] if self.triangles.size else self.vertices
        if not len(used):
            raise ValueError("a mesh without vertices has no bounding box")
        return used.min(axis=0), used.max(axis=0)

    def __eq__(self, other):
        if not isinstance(other, MeshShape):
            return NotImplemented
        return self._digest == other._digest and np.array_equal(self.vertices, other.vertices) and \
            np.array_equal(self.triangles, other.triangles)

    def __hash__(self):
        return hash(self._digest)

    def __reduce__(self):
        return MeshShape, (self.vertices, self.triangles)

    def __repr__(self):
        return f"MeshShape({len(self.vertices)} vertices, {len(self.triangles)} triangles)"


def centred(vertices, triangles) -> tuple[MeshShape, np.ndarray]:
    """The mesh moved into the frame of its bounding box centre, and that box's extents (x, y, z)."""
    raw = MeshShape(vertices, triangles)
    lo, hi = raw.bounds()
    return MeshShape(raw.vertices - 0.5 * (lo + hi), raw.triangles), hi - lo


def parse_scale(text: str) -> float:
    """A mesh unit given as a name (``m``, ``cm``, ``mm``) or as metres per file unit (``0.001``)."""
    key = text.strip().lower()
    if key in UNITS:
        return UNITS[key]
    try:
        scale = float(key)
    except ValueError:
        scale = float("nan")
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"mesh scale {text!r}: give m, cm, mm or a positive number of metres per file unit")
    return scale


def load_mesh(path, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float64 in metres (the file's coordinates times ``scale``: 0.001 for a file in
    millimetres) and triangles (T, 3) uint32 of a mesh file; a ValueError naming the file when it is
    missing, not a mesh, or has no triangles, and an ImportError naming the extra without trimesh."""
    path = Path(path)
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"mesh scale must be a positive number of metres per file unit, got {scale!r}")
    if path.suffix.lower() not in SUFFIXES:
        raise ValueError(f"{path}: a mesh file ends with {', '.join(SUFFIXES)}")
    if not path.is_file():
        raise ValueError(f"{path}: no such mesh file")
    try:
        import trimesh
    except ImportError as e:
        raise ImportError(EXTRA) from e
    try:
        # process=True merges corners repeated per triangle (STL) so that shared edges are shared.
        mesh = trimesh.load(path, force="mesh", process=True)
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        triangles = np.asarray(mesh.faces, dtype=np.int64)
    except Exception as e:  # a parser's error of any kind means the file is not readable
        reason = " ".join(f"{type(e).__name__}: {e}".split())
        raise ValueError(f"{path}: not a readable {path.suffix[1:].upper()} mesh ({reason})") from e
    if triangles.ndim != 2 or triangles.shape[1:] != (3,) or not len(triangles):
        raise ValueError(f"{path}: no triangles in it")
    if not np.isfinite(vertices).all():
        raise ValueError(f"{path}: vertices with NaN or infinite coordinates")
    return vertices * scale, triangles.astype(np.uint32)
