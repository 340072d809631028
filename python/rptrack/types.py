"""Plain data passed between the pipeline's stages."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

SHAPES = ("box", "cylinder", "mesh")  # the surfaces a model can have (RobotModel.shape)

if TYPE_CHECKING:
    from rptrack.mesh import MeshShape


@dataclass(frozen=True)
class RobotModel:
    """A robot as its datasheet gives it: length, width and height in metres.

    The paper's errors compare sorted dimensions, so for them the order does not matter; the ``default``
    profile's centring, heading and floor height read them as length (forward), width and height.

    ``shape`` is the surface the ``default`` profile fits to the robot's points (pipeline.shape_fit):
    ``"box"`` (the datasheet box) or ``"cylinder"`` (a round robot such as a Kobuki base: diameter the mean
    of length and width, its yaw then unseen by the fit) or ``"mesh"`` (the robot's own surface, below).

    A model made from the robot's own surface (:meth:`from_mesh`) also carries that ``mesh``, expressed in
    the frame of its bounding box centre, whose extents are the length, width and height: detection keeps
    using the box, and a pose is that of the box's centre and axes, as for a box model.
    """

    name: str
    length: float
    width: float
    height: float
    shape: str = "box"
    mesh: MeshShape | None = None

    def __post_init__(self):
        for label, value in (("length", self.length), ("width", self.width), ("height", self.height)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"robot model {self.name!r}: {label} must be a positive number, got {value!r}")
        if self.shape not in SHAPES:
            raise ValueError(f"robot model {self.name!r}: shape must be one of {', '.join(SHAPES)}, got "
                             f"{self.shape!r}")
        if (self.shape == "mesh") != (self.mesh is not None):
            raise ValueError(f"robot model {self.name!r}: a mesh model has shape 'mesh' and its mesh "
                             "(RobotModel.from_mesh), other shapes none")

    @property
    def dims(self) -> np.ndarray:
        return np.array([self.length, self.width, self.height], dtype=np.float64)

    @classmethod
    def from_triangles(cls, name: str, vertices, triangles, scale: float = 1.0) -> RobotModel:
        """A model of the surface given as vertices (V, 3) in the mesh's unit (``scale`` metres each) and
        triangles (T, 3) of vertex indices; its dims are the surface's bounding box."""
        from rptrack.mesh import centred

        if not (np.isfinite(scale) and scale > 0):
            raise ValueError(f"robot model {name!r}: mesh scale must be a positive number, got {scale!r}")
        mesh, dims = centred(np.asarray(vertices, dtype=np.float64) * scale, triangles)
        flat = [label for label, d in zip(("x (length)", "y (width)", "z (height)"), dims, strict=True)
                if not d > 0]
        if flat:
            raise ValueError(f"robot model {name!r}: the mesh is flat along {', '.join(flat)}; a robot has a volume")
        mesh.surface  # noqa: B018 - built now, so that a broken mesh is refused here rather than mid-run
        return cls(name, float(dims[0]), float(dims[1]), float(dims[2]), shape="mesh", mesh=mesh)

    @classmethod
    def from_mesh(cls, name: str, path, scale: float = 1.0) -> RobotModel:
        """A model of the robot's own surface from an STL, OBJ or PLY file (``scale``: metres per file unit,
        0.001 for millimetres). Needs the ``mesh`` extra (trimesh)."""
        from rptrack.mesh import load_mesh

        vertices, triangles = load_mesh(path, scale)
        try:
            return cls.from_triangles(name, vertices, triangles)
        except ValueError as e:
            raise ValueError(f"{path}: {e}") from e


@dataclass
class Cluster:
    """One detected cluster of a frame with its yaw-only box.

    ``dims`` are the box extents along its own axes: along the yaw direction, across it, and vertical.
    """

    center: np.ndarray  # (3,) box centre
    dims: np.ndarray  # (3,) extents (m)
    yaw: float  # rad, direction of the box's first axis about z
    n_points: int
    centroid: np.ndarray | None = None  # (3,) mean of the points
    stamp: float = 0.0
    floor_dims: np.ndarray | None = None  # (3,) dims with the box reaching down to the floor (ground robots
    # seen only from above); set where the pipeline knows the floor and is asked to
    points: np.ndarray | None = None  # (n,3) float32 points of a refined cluster, until the model fit used them
    fit: object | None = None  # the model fit of those points (pipeline.shape_fit.ShapeFit), once made

    def contains(self, point) -> bool:
        """Whether ``point`` (3,) lies in the cluster's box."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        d = np.asarray(point, dtype=np.float64) - np.asarray(self.center, dtype=np.float64)
        local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
        return bool(np.all(np.abs(local) <= 0.5 * np.asarray(self.dims, dtype=np.float64)))


@dataclass
class Pose:
    """A robot's published position at one stamp."""

    stamp: float
    robot: str
    position: np.ndarray  # (3,)
    yaw: float
    dims: np.ndarray  # (3,) box extents of the published cluster
    track_id: int = -1
    n_points: int = 0
    velocity: np.ndarray | None = None  # (3,) m/s, where a motion filter runs
    extra: dict = field(default_factory=dict)
