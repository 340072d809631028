"""Several sensors as one: each cloud moved by its sensor's pose, messages matched by stamp.

The main sensor (the first topic) drives the output: each of its messages is merged with the message of
every other sensor nearest to it in stamp, if within ``tolerance``. Coarse poses (from /tf_static,
an extrinsics file or the floor) are refined once by registering each other sensor's cloud against the
main sensor's, on the first merged set that has them all.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from rptrack.sensors.integration import Merged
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
    max_lag: float = 1.0  # s: how much later than its partners a main message may arrive (live, arrival order)
    registration: RegistrationSettings = field(default_factory=RegistrationSettings)
    refinements: list[Refinement] = field(default_factory=list)
    _recent: dict[str, deque] = field(default_factory=dict)
    _pending: deque = field(default_factory=deque)
    _last_main: float | None = None
    _refined: bool = False

    @property
    def main(self) -> str:
        return self.topics[0]

    def push(self, topic: str, points: np.ndarray, stamp: float, times: np.ndarray | None = None) -> list[Merged]:
        """Adds one (already integrated) message; returns the merged clouds that are complete now.

        ``times``: each point's measurement time minus ``stamp`` (s), or None (see :class:`Merged`); a merged
        cloud has times where any of its parts has them (the others' points count at their own stamp).

        A main message waits until every other sensor has a message within the tolerance of it, or until
        the recording has moved past that window (then it goes out with the sensors it has), so the order
        in which the sensors' messages are read does not matter.
        """
        if topic == self.main:
            self._pending.append((points, stamp, times))
            self._last_main = stamp if self._last_main is None else max(self._last_main, stamp)
        else:
            self._recent.setdefault(topic, deque()).append((points, stamp, times))
        out = []
        while self._pending:
            parts = self._match(self._pending[0][1], final=stamp > self._pending[0][1] + self.tolerance)
            if parts is None:
                break
            out.append(self._merge(self._pending.popleft(), parts))
        self._prune()
        return out

    def flush(self) -> list[Merged]:
        """The main messages still waiting at the end of the recording."""
        out = []
        while self._pending:
            out.append(self._merge(self._pending[0], self._match(self._pending[0][1], final=True)))
            self._pending.popleft()
        return out

    def _match(self, stamp: float, final: bool) -> dict[str, tuple] | None:
        parts = {}
        for other in self.topics[1:]:
            recent = self._recent.get(other, ())
            best = min(recent, key=lambda m: abs(m[1] - stamp), default=None)
            if best is not None and abs(best[1] - stamp) <= self.tolerance:
                parts[other] = best
            elif not final and (not recent or recent[-1][1] < stamp + self.tolerance):
                return None  # a matching message may still come
        return parts

    def _merge(self, main_msg, parts: dict[str, tuple]) -> Merged:
        stamp = main_msg[1]
        msgs = {self.main: main_msg, **parts}
        clouds = {t: m[0] for t, m in msgs.items()}
        if self.refine and not self._refined and len(clouds) == len(self.topics) and len(self.topics) > 1:
            self._refine(clouds)
        moved = [apply(self.poses.get(t), p) for t, p in clouds.items()]
        times = None
        if any(m[2] is not None for m in msgs.values()):
            times = np.concatenate([np.asarray(m[2], np.float32) + np.float32(m[1] - stamp) if m[2] is not None
                                    else np.full(len(m[0]), m[1] - stamp, np.float32) for m in msgs.values()])
        return Merged(moved[0] if len(moved) == 1 else np.concatenate(moved), stamp, times)

    def _prune(self):
        """Drops other sensors' messages too old to match any waiting or future main message.

        The horizon is the oldest waiting main message, else the newest main message seen (later main
        messages are not older): never the other sensors' own newest stamps, which run ahead of the main
        sensor's when its messages arrive later (a live source delivering in arrival order). Before any main
        message, and to bound memory, a sensor keeps ``max_lag`` seconds of its own messages.
        """
        ref = self._pending[0][1] if self._pending else self._last_main
        for q in self._recent.values():
            if not q:
                continue
            horizon = q[-1][1] - self.max_lag
            if ref is not None:
                horizon = max(horizon, ref - 2 * self.tolerance)
            while len(q) > 1 and q[0][1] < horizon:
                q.popleft()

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
