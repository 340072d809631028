"""Simulated scanning LiDARs: a rosette scanner like the Livox Avia and a spinning 32-beam sensor.

Both answer like :class:`~rptrack.sim.camera.ToFCamera`: ``capture(objects, rng, base=..., return_ids=...,
frame="world" | "sensor")``, split into :meth:`ScanningLidar.cast` (nearest hit per ray, chained on an
earlier cast through ``base``) and :meth:`ScanningLidar.measure` (range gate, dropouts, range noise).
``rotation`` and ``origin`` are world_T_sensor; the sensor frame is the LiDAR drivers' one: x forward,
y left, z up. Unlike a ToF camera they measure one ray after another, so every point has a time within
its message, ``[0, 1 / rate_hz)`` seconds after the message start (``return_times=True``), and the scene
can move during a message: given the objects as a callable of scene time (``Scene.dynamic_at``), the
message is cast in ``motion_slices`` time slices, each against the objects posed at its mid time.

* :class:`RosetteLidar` -- two counter-rotating prisms deflect one beam by the sum of two rotating
  vectors, ``(u, v) = (cos w1 t + cos w2 t, sin w1 t + sin w2 t) / 2``, scaled to a 70.4 x 77.2 degree
  field of view. The prism rates are incommensurate, so the rosette never closes: coverage grows with
  integration time (about 37 % of 1-degree cells in one 0.1 s message, 95 % in 0.5 s). The pattern is a
  function of scene time, so consecutive messages continue it rather than restart it, and the static room
  must be recast for every message (``time_varying``).
* :class:`SpinningLidar` -- ``len(elevations_deg)`` beams fired together at each of ``columns`` azimuths
  per revolution, clockwise seen from above; the pattern repeats every message, so a static cast is reused.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from rptrack.sim.camera import Hits, RangeSensor, Scan, _as_rng
from rptrack.sim.primitives import cone_candidates
from rptrack.sim.raycasting import native_nearest_hits

AVIA_FOV_DEG = (70.4, 77.2)
AVIA_POINTS_PER_SECOND = 240_000
# Prism rates of Livox's Risley-prism scanners as published for the Mid-40 (7294 and -4664 rpm).
AVIA_PRISM_HZ = (7294.0 / 60.0, -4664.0 / 60.0)
SPINNING_ELEVATIONS_DEG = tuple(float(v) for v in np.linspace(-16.6, 16.6, 32))


def lidar_rotation(position, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """World-from-sensor rotation of a LiDAR frame (x forward, y left, z up) whose x axis points at
    ``target``; looking straight up or down, world +x is taken as the image's "up" instead."""
    forward = np.asarray(target, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    norm = np.linalg.norm(forward)
    if norm == 0:
        raise ValueError("sensor target equals its position")
    forward /= norm
    left = np.cross(np.asarray(up, dtype=np.float64), forward)
    if np.linalg.norm(left) < 1e-9:
        left = np.cross((1.0, 0.0, 0.0), forward)
    left /= np.linalg.norm(left)
    return np.column_stack([forward, left, np.cross(forward, left)])


def yaw_rotation(yaw: float) -> np.ndarray:
    """World-from-sensor rotation of an upright sensor turned by ``yaw`` about z."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class ScanningLidar(RangeSensor):
    """What the scanning sensors share; subclasses define the ray :meth:`pattern`.

    Range noise has ``sigma = noise_rel * range + noise_abs``; ``dropout`` is the fraction of valid returns
    removed at random.
    """

    kind = "lidar"  # the sensor kind whose noise model the tracker's fit uses (RefineConfig.sensor)
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    rate_hz: float = 10.0
    min_range: float = 0.1
    max_range: float = 100.0
    noise_abs: float = 0.02
    noise_rel: float = 0.0
    dropout: float = 0.0
    motion_slices: int = 1
    name: str = "lidar"

    time_varying = False  # whether the rays change from one message to the next

    def __post_init__(self):
        rot = np.asarray(self.rotation, dtype=np.float64)
        if rot.shape != (3, 3) or not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6):
            raise ValueError("sensor rotation must be a 3x3 orthonormal matrix")
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "position", tuple(float(v) for v in self.position))
        if not self.rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz}")
        if not (0 <= self.min_range < self.max_range):
            raise ValueError("sensor needs 0 <= min_range < max_range")
        if not (0 <= self.dropout < 1):
            raise ValueError(f"dropout must be a fraction in [0, 1), got {self.dropout}")
        if self.noise_rel < 0 or self.noise_abs < 0:
            raise ValueError("noise parameters must be non-negative")
        if int(self.motion_slices) < 1:
            raise ValueError("motion_slices must be at least 1")
        self.__dict__["_ray_cache"] = {}

    @property
    def message_duration(self) -> float:
        return 1.0 / self.rate_hz

    def pattern(self, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """The message starting at scene time ``t``: (N,3) unit ray directions in the sensor frame, in firing
        order, and (N,) firing times relative to the message start, non-decreasing, within [0, 1/rate)."""
        raise NotImplementedError

    @property
    def n_rays(self) -> int:
        return len(self.pattern(0.0)[1])

    def point_times(self, t: float = 0.0) -> np.ndarray:
        """Firing time of every ray of the message starting at ``t``, relative to its start (s)."""
        return self._rays(t)[2]

    def _rays(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(sensor-frame directions, world-frame directions, times) of the message at ``t``, cached."""
        key = float(t) if self.time_varying else 0.0
        cache = self.__dict__["_ray_cache"]
        if key not in cache:
            dirs, times = self.pattern(key)
            world = dirs @ self.rotation.T
            for a in (dirs, world, times):
                a.setflags(write=False)
            if len(cache) >= 4:
                cache.pop(next(iter(cache)))
            cache[key] = (dirs, world, times)
        return cache[key]

    def cast(self, objects, base: Hits | None = None, t: float = 0.0) -> Hits:
        """Nearest hit per ray of the message at scene time ``t`` over ``objects`` and ``base``'s objects.

        ``objects`` is a sequence of shapes or a callable of scene time returning them; a callable is posed
        at the middle of each of ``motion_slices`` time slices of the message. A ``base`` cast for another
        message of a time-varying pattern is recast for this one first.
        """
        t = float(t)
        _, dirs, times = self._rays(t)
        n = len(times)
        if base is not None and self.time_varying and base.t != t:
            base = self.cast(base.objects, None, t)
        if base is None:
            dist, ids, offset, prev = np.full(n, np.inf), np.full(n, -1, dtype=np.int32), 0, ()
        else:
            if base.dist.shape != (n,):
                raise ValueError(f"base cast has {base.dist.shape[0]} rays, this sensor {n}")
            dist, ids, offset, prev = base.dist.copy(), base.ids.copy(), base.n_objects, tuple(base.objects)
        if callable(objects):
            slices = max(1, min(int(self.motion_slices), n))
            edges = np.linspace(0, n, slices + 1).round().astype(int)
            first = None
            for lo, hi in zip(edges[:-1], edges[1:], strict=True):
                if hi <= lo:
                    continue
                shapes = list(objects(t + 0.5 * (times[lo] + times[hi - 1])))
                if first is None:
                    first = shapes
                elif len(shapes) != len(first):
                    raise ValueError("a callable scene must give the same number of objects at every time")
                self._cast_into(dist, ids, dirs, lo, hi, shapes, offset)
            objects = first or []
        else:
            objects = list(objects)
            self._cast_into(dist, ids, dirs, 0, n, objects, offset)
        return Hits(dist, ids, offset + len(objects), (*prev, *objects), t)

    def _cast_into(self, dist, ids, dirs, lo, hi, objects, offset) -> None:
        origin = self.origin
        sub = dirs[lo:hi]
        native = native_nearest_hits(objects, origin, sub)
        if native is not None:  # the same hits, cast in the native core
            closer = np.flatnonzero(native[0] < dist[lo:hi])
            dist[lo + closer] = native[0][closer]
            ids[lo + closer] = offset + native[1][closer]
            return
        for i, obj in enumerate(objects):
            rows = cone_candidates(origin, sub, obj.bounding_sphere())
            if rows is None:
                hit = obj.intersect(origin, sub)
                closer = np.flatnonzero(hit < dist[lo:hi])
                dist[lo + closer] = hit[closer]
                ids[lo + closer] = offset + i
            elif rows.size:
                hit = obj.intersect(origin, sub[rows])
                closer = hit < dist[lo + rows]
                dist[lo + rows[closer]] = hit[closer]
                ids[lo + rows[closer]] = offset + i

    def _returns(self, hits: Hits, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        return self._gate_and_noise(hits.dist, rng)

    def _points(self, t: float, idx: np.ndarray, r: np.ndarray, frame: str) -> np.ndarray:
        dirs, world, _ = self._rays(t)
        return self._along(dirs, world, idx, r, frame)

    def measure(self, hits: Hits, rng, frame: str = "world", return_times: bool = False):
        """Turn a cast into a message: range gate, dropouts, range noise along the ray.

        Returns (points float32, ids), plus per-point times relative to the message start with
        ``return_times``.
        """
        t = 0.0 if hits.t is None else hits.t
        idx, r = self._returns(hits, _as_rng(rng))
        pts = self._points(t, idx, r, frame)
        if return_times:
            return pts, hits.ids[idx], self._rays(t)[2][idx]
        return pts, hits.ids[idx]

    def scan(self, objects, rng=None, *, base: Hits | None = None, frame: str = "world", t: float = 0.0) -> Scan:
        """One message as a :class:`~rptrack.sim.camera.Scan` (points, ids, times, pattern slots)."""
        hits = self.cast(objects, base, t)
        idx, r = self._returns(hits, _as_rng(rng))
        return Scan(self._points(hits.t, idx, r, frame), hits.ids[idx], self._rays(hits.t)[2][idx], idx)

    def in_fov(self, dirs_sensor) -> np.ndarray:
        """Whether sensor-frame directions lie inside the field of view."""
        raise NotImplementedError

    def sees(self, points) -> np.ndarray:
        """Whether world points lie in the field of view and range (ignoring occlusion)."""
        p = (np.asarray(points, dtype=np.float64) - self.origin) @ self.rotation
        r = np.linalg.norm(p, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            inside = self.in_fov(p / r[..., None])
        return inside & (r >= self.min_range) & (r <= self.max_range)


@dataclass(frozen=True, eq=False)
class RosetteLidar(ScanningLidar):
    """A non-repetitive rosette scanner, by default a Livox Avia: 70.4 x 77.2 degrees, 240k points/s in
    10 Hz messages (24k points each), 1-190 m, range noise 2 cm. See the module docstring for the pattern.
    """

    min_range: float = 1.0
    max_range: float = 190.0
    noise_abs: float = 0.02
    motion_slices: int = 10
    name: str = "avia"
    hfov_deg: float = AVIA_FOV_DEG[0]
    vfov_deg: float = AVIA_FOV_DEG[1]
    points_per_second: float = AVIA_POINTS_PER_SECOND
    prism_hz: tuple[float, float] = AVIA_PRISM_HZ
    phase: float = 0.0

    time_varying = True

    def __post_init__(self):
        super().__post_init__()
        if not (0 < self.hfov_deg < 180 and 0 < self.vfov_deg < 180):
            raise ValueError("fields of view must be between 0 and 180 degrees")
        if self.points_per_message < 1:
            raise ValueError("points_per_second / rate_hz must give at least one point per message")
        f1, f2 = (float(f) for f in self.prism_hz)
        if f1 == 0 or f2 == 0 or f1 == f2:
            raise ValueError("the two prism rates must be non-zero and different")

    @classmethod
    def avia(cls, position, target, up=(0.0, 0.0, 1.0), **kwargs) -> RosetteLidar:
        """A Livox Avia at ``position`` whose optical axis (x) passes through ``target``."""
        kwargs.setdefault("name", "avia")
        return cls(tuple(position), lidar_rotation(position, target, up), **kwargs)

    @property
    def points_per_message(self) -> int:
        return int(round(self.points_per_second / self.rate_hz))

    def deflection(self, times) -> tuple[np.ndarray, np.ndarray]:
        """Azimuth and elevation (rad) of the beam at absolute scene time(s) ``times``."""
        times = np.asarray(times, dtype=np.float64)
        f1, f2 = (float(f) for f in self.prism_hz)
        # Reduce the turns before multiplying by 2 pi so that phases stay exact at large scene times.
        a1 = 2 * np.pi * np.mod(f1 * times, 1.0)
        a2 = 2 * np.pi * np.mod(f2 * times, 1.0) + self.phase
        u = 0.5 * (np.cos(a1) + np.cos(a2))
        v = 0.5 * (np.sin(a1) + np.sin(a2))
        return u * np.radians(self.hfov_deg) / 2, v * np.radians(self.vfov_deg) / 2

    def pattern(self, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        k = np.arange(self.points_per_message)
        times = k / self.points_per_second
        # Absolute firing times from integer counts: message t and t + 1/rate join without a seam.
        start = float(t) * self.points_per_second
        whole = np.floor(start)
        absolute = (whole + k) / self.points_per_second + (start - whole) / self.points_per_second
        az, el = self.deflection(absolute)
        ce = np.cos(el)
        dirs = np.stack([ce * np.cos(az), ce * np.sin(az), np.sin(el)], axis=1)
        return dirs, times

    def in_fov(self, dirs_sensor) -> np.ndarray:
        d = np.asarray(dirs_sensor, dtype=np.float64)
        az = np.arctan2(d[..., 1], d[..., 0])
        el = np.arcsin(np.clip(d[..., 2], -1, 1))
        ha, hv = np.radians(self.hfov_deg) / 2, np.radians(self.vfov_deg) / 2
        return (d[..., 0] > 0) & ((az / ha) ** 2 + (el / hv) ** 2 <= 1 + 1e-9)


@dataclass(frozen=True, eq=False)
class SpinningLidar(ScanningLidar):
    """A spinning multi-beam LiDAR, by default 32 beams from -16.6 to +16.6 degrees (an OS1-32 / VLP-32
    spread), 1024 columns per turn at 10 Hz, 0.3-100 m, range noise 1.5 cm.

    Rays are in firing order: column by column (azimuth from ``azimuth_start_deg``, clockwise seen from
    above, the way Velodyne and Ouster sensors turn), all beams of a column at once; the ray at pattern
    slot ``i`` is beam ``i % n_beams`` of column ``i // n_beams``.
    """

    min_range: float = 0.3
    max_range: float = 100.0
    noise_abs: float = 0.015
    motion_slices: int = 8
    name: str = "spinning"
    elevations_deg: tuple[float, ...] = SPINNING_ELEVATIONS_DEG
    columns: int = 1024
    azimuth_start_deg: float = 180.0

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "elevations_deg", tuple(float(v) for v in self.elevations_deg))
        if not self.elevations_deg or any(abs(e) >= 90 for e in self.elevations_deg):
            raise ValueError("elevations must be a non-empty sequence of angles inside (-90, 90) degrees")
        if int(self.columns) < 1:
            raise ValueError("columns must be positive")

    @classmethod
    def upright(cls, position, yaw: float = 0.0, **kwargs) -> SpinningLidar:
        """A spinning LiDAR standing upright at ``position``, its x axis turned ``yaw`` from world x."""
        return cls(tuple(position), yaw_rotation(yaw), **kwargs)

    @property
    def n_beams(self) -> int:
        return len(self.elevations_deg)

    def ring_of(self, index) -> np.ndarray:
        """Beam (ring) number of pattern slot(s) ``index``; ring 0 is the first elevation given."""
        return np.asarray(index) % self.n_beams

    def column_of(self, index) -> np.ndarray:
        return np.asarray(index) // self.n_beams

    @cached_property
    def _pattern(self) -> tuple[np.ndarray, np.ndarray]:
        cols = np.arange(int(self.columns))
        az = np.radians(self.azimuth_start_deg) - 2 * np.pi * (cols + 0.5) / self.columns
        el = np.radians(np.asarray(self.elevations_deg))
        az_g, el_g = np.meshgrid(az, el, indexing="ij")  # (columns, beams): column-major firing order
        ce = np.cos(el_g)
        dirs = np.stack([ce * np.cos(az_g), ce * np.sin(az_g), np.sin(el_g)], axis=-1).reshape(-1, 3)
        times = np.repeat(cols / (self.columns * self.rate_hz), self.n_beams)
        return dirs, times

    def pattern(self, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        dirs, times = self._pattern
        return dirs.copy(), times.copy()

    def in_fov(self, dirs_sensor) -> np.ndarray:
        d = np.asarray(dirs_sensor, dtype=np.float64)
        el = np.degrees(np.arcsin(np.clip(d[..., 2], -1, 1)))
        e = np.asarray(self.elevations_deg)
        half = (e.max() - e.min()) / max(len(e) - 1, 1) / 2
        return (el >= e.min() - half) & (el <= e.max() + half)
