"""Several sensors as one: each cloud moved by its sensor's pose, messages matched by stamp.

The main sensor (the first topic) drives the output: each of its messages is merged with the latest
message of every other sensor whose stamp is within ``tolerance`` of it. Coarse poses (from /tf_static,
an extrinsics file or the floor) are refined once by registering each other sensor's cloud against the
main sensor's, on the first merged set that has them all.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from rptrack.sensors.transforms import apply, rotation_angle_deg

log = logging.getLogger(__name__)


@dataclass
class Refinement:
    topic: str
    correction: np.ndarray  # 4x4, applied on the left of the coarse pose
    fitness: float
    rmse: float
    iterations: int
    converged: bool

    def describe(self) -> str:
        t = self.correction[:3, 3]
        return (f"{self.topic}: corrected by {100 * np.linalg.norm(t):.1f} cm and "
                f"{rotation_angle_deg(self.correction):.2f} deg (fitness {self.fitness:.2f}, "
                f"RMSE {100 * self.rmse:.1f} cm, {self.iterations} iterations"
                f"{'' if self.converged else ', not converged'})")


@dataclass
class RegistrationSettings:
    voxel: float = 0.05
    max_correspondence: float = 0.2
    max_iterations: int = 100


@dataclass
class SensorRig:
    topics: list[str]
    poses: dict[str, np.ndarray]  # topic -> 4x4 common_T_sensor
    tolerance: float = 0.05
    refine: bool = True
    registration: RegistrationSettings = field(default_factory=RegistrationSettings)
    refinements: list[Refinement] = field(default_factory=list)
    _latest: dict[str, tuple[np.ndarray, float]] = field(default_factory=dict)
    _refined: bool = False

    @property
    def main(self) -> str:
        return self.topics[0]

    def push(self, topic: str, points: np.ndarray, stamp: float):
        """Adds one (already integrated) message; returns (merged points, stamp) for main messages."""
        self._latest[topic] = (points, stamp)
        if topic != self.main:
            return None
        parts = {self.main: points}
        for other in self.topics[1:]:
            got = self._latest.get(other)
            if got is not None and abs(got[1] - stamp) <= self.tolerance:
                parts[other] = got[0]
        if self.refine and not self._refined and len(parts) == len(self.topics) and len(self.topics) > 1:
            self._refine(parts)
        clouds = [apply(self.poses.get(t), p) for t, p in parts.items()]
        merged = clouds[0] if len(clouds) == 1 else np.concatenate(clouds)
        return merged, stamp

    def _refine(self, parts: dict[str, np.ndarray]):
        from rptrack import _core

        self._refined = True
        s = self.registration
        target = apply(self.poses.get(self.main), parts[self.main])
        for topic in self.topics[1:]:
            source = apply(self.poses.get(topic), parts[topic])
            res = _core.register(source, target, np.eye(4), s.voxel, s.max_correspondence, s.max_iterations)
            if res is None:
                log.warning("%s: registration against %s found too few correspondences; keeping the coarse "
                            "pose", topic, self.main)
                continue
            corr, iterations, converged, fitness, rmse = res
            corr = np.asarray(corr)
            self.refinements.append(Refinement(topic, corr, fitness, rmse, iterations, converged))
            self.poses[topic] = corr @ self.poses.get(topic, np.eye(4))
