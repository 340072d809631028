"""Plain data passed between the pipeline's stages."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SHAPES = ("box", "cylinder")  # the surfaces a model can have (RobotModel.shape)

@dataclass(frozen=True)
class RobotModel:
    """A robot as its datasheet gives it: length, width and height in metres.

    The paper's errors compare sorted dimensions, so for them the order does not matter; the ``default``
    profile's centring, heading and floor height read them as length (forward), width and height.

    ``shape`` is the surface the ``default`` profile fits to the robot's points (pipeline.shape_fit):
    ``"box"`` (the datasheet box) or ``"cylinder"`` (a round robot such as a Kobuki base: diameter the mean
    of length and width, its yaw then unseen by the fit).
    """

    name: str
    length: float
    width: float
    height: float
    shape: str = "box"

    def __post_init__(self):
        for label, value in (("length", self.length), ("width", self.width), ("height", self.height)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"robot model {self.name!r}: {label} must be a positive number, got {value!r}")
        if self.shape not in SHAPES:
            raise ValueError(f"robot model {self.name!r}: shape must be one of {', '.join(SHAPES)}, got "
                             f"{self.shape!r}")

    @property
    def dims(self) -> np.ndarray:
        return np.array([self.length, self.width, self.height], dtype=np.float64)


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
