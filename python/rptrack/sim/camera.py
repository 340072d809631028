"""A simulated Time-of-Flight camera: one ray per pixel, nearest hit, range noise and dropouts.

The model is what matters to the tracker in a pico Monstar frame: a pinhole grid of 352 x 287 pixels over
100 x 85 degrees, returns only up to its maximum range, range noise growing with distance (datasheet:
below 1 % of the distance; we default to 0.5 % + 5 mm) and pixels that return nothing. Noise is applied
along each ray, since a ToF sensor measures range, not depth. Points come out in the world frame (z up) by
default, as the tracker's input after the extrinsic transform; ``frame="sensor"`` gives the raw optical
frame (x right, y down, z forward) for writing recordings.

Ray directions are fixed for a mounted camera, so they are computed once; :meth:`ToFCamera.cast` can also
start from an earlier cast (``base``), which lets a recording cast the static room once and only the
robots per frame.

Mixed pixels: a pixel that straddles a depth discontinuity integrates light from both surfaces and returns
a range between them; with ``mixed_pixels = p`` each pixel on an edge deeper than ``mixed_threshold``
returns, with probability p, a range drawn uniformly between its own and its neighbour's across the edge.
Drivers filter most of them (the scenarios' cameras keep 5 %); a raw camera without that filter returns
one for about a third of its edge pixels (:data:`RAW_MIXED_PIXELS`, :meth:`ToFCamera.raw`).
A ToF frame is exposed at once, so every point's measurement time is 0 (``return_times``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from rptrack.sim.raycasting import native_nearest_hits
from rptrack.sim.shapes import Shape

PICO_MONSTAR_RESOLUTION = (352, 287)
PICO_MONSTAR_FOV_DEG = (100.0, 85.0)
PICO_MONSTAR_RANGE = (0.5, 6.0)  # m, datasheet measurement range
RAW_MIXED_PIXELS = 1 / 3  # share of depth-edge pixels with a mixed range in raw data (no driver filter)


def look_at_rotation(position, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """World-from-camera rotation of an optical frame (x right, y down, z forward) aimed at ``target``.

    When the view is parallel to ``up`` (looking straight down), world +y is used as up instead so the
    image's top edge faces +y.
    """
    forward = np.asarray(target, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    norm = np.linalg.norm(forward)
    if norm == 0:
        raise ValueError("camera target equals its position")
    forward /= norm
    up = np.asarray(up, dtype=np.float64)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:
        right = np.cross(forward, (0.0, 1.0, 0.0))
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return np.column_stack([right, down, forward])


@dataclass(frozen=True)
class Hits:
    """One cast: per pixel, the distance to the nearest hit (``inf``: none) and which object it was.

    ``ids`` index into the objects of every cast chained through ``base`` (earlier first); -1 is no hit.
    ``objects`` are those objects (so a sensor whose rays change with time can recast them) and ``t`` the
    scene time the cast was made for.
    """

    dist: np.ndarray
    ids: np.ndarray
    n_objects: int
    objects: tuple = ()
    t: float | None = None


@dataclass(frozen=True)
class Scan:
    """One simulated message: points (float32, world or sensor frame), the object each lies on, each
    point's measurement time relative to the message start (s) and the index of the ray (pixel, or
    pattern slot) it was measured along."""

    points: np.ndarray
    ids: np.ndarray
    times: np.ndarray
    index: np.ndarray


class RangeSensor:
    """What every simulated range sensor shares, whatever its rays: the pose, range gating, dropouts and
    range noise along the ray, and the frame the points come out in. A subclass (a dataclass) has
    ``position``, ``rotation`` (world from sensor), ``min_range``/``max_range``, ``dropout``, ``noise_rel``/
    ``noise_abs`` and provides ``cast`` and ``measure``.
    """

    @property
    def origin(self) -> np.ndarray:
        return np.asarray(self.position, dtype=np.float64)

    def to_sensor(self, points) -> np.ndarray:
        """World-frame points into this sensor's frame."""
        return ((np.asarray(points, dtype=np.float64) - self.origin) @ self.rotation).astype(np.float32)

    def _gate_and_noise(self, dist: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the rays that return (in range, not dropped) and their noisy measured ranges."""
        idx = np.flatnonzero(np.isfinite(dist) & (dist >= self.min_range) & (dist <= self.max_range))
        if self.dropout > 0 and idx.size:
            idx = idx[rng.random(idx.size) >= self.dropout]
        r = dist[idx]
        if self.noise_rel > 0 or self.noise_abs > 0:
            r = r + rng.standard_normal(r.size) * (self.noise_rel * r + self.noise_abs)
        return idx, r

    def _along(self, sensor_dirs: np.ndarray, world_dirs: np.ndarray, idx: np.ndarray, r: np.ndarray,
               frame: str) -> np.ndarray:
        """Points at ranges ``r`` along rays ``idx``, in the world or the sensor frame (float32)."""
        if frame == "world":
            pts = self.origin + world_dirs[idx] * r[:, None]
        elif frame == "sensor":
            pts = sensor_dirs[idx] * r[:, None]
        else:
            raise ValueError(f"frame must be 'world' or 'sensor', got {frame!r}")
        return pts.astype(np.float32)

    def capture(self, objects, rng=None, *, base: Hits | None = None, return_ids: bool = False,
                frame: str = "world", t: float = 0.0, return_times: bool = False):
        """Simulate one frame (message) of ``objects`` at scene time ``t``: (N,3) float32 points, in the world
        frame by default.

        With ``return_ids`` also the (N,) index of the object each point lies on (see ``cast``), with
        ``return_times`` the (N,) measurement times relative to the frame's start (all 0 for a ToF camera):
        ``points``, ``(points, ids)``, ``(points, times)`` or ``(points, ids, times)``. ``t`` is used by
        ``objects`` when it is a callable of time, and by sensors whose rays move.
        """
        points, ids, times = self.measure(self.cast(objects, base, t), rng, frame, return_times=True)
        out = (points,) + ((ids,) if return_ids else ()) + ((times,) if return_times else ())
        return out if len(out) > 1 else points


@dataclass(frozen=True, eq=False)
class ToFCamera(RangeSensor):
    """A pinhole ToF camera posed in the world.

    ``rotation`` is world-from-camera with the optical axes as columns (x right, y down, z forward).
    Range noise has ``sigma = noise_rel * range + noise_abs``; ``dropout`` is the fraction of valid
    returns removed at random; ``mixed_pixels`` the probability that a pixel on a depth edge deeper than
    ``mixed_threshold`` (m) returns a range between the two sides; ``rate_hz`` the frame rate.
    """

    kind = "tof"  # the sensor kind whose noise model the tracker's fit uses (RefineConfig.sensor)
    position: tuple[float, float, float]
    rotation: np.ndarray
    width: int = PICO_MONSTAR_RESOLUTION[0]
    height: int = PICO_MONSTAR_RESOLUTION[1]
    hfov_deg: float = PICO_MONSTAR_FOV_DEG[0]
    vfov_deg: float = PICO_MONSTAR_FOV_DEG[1]
    min_range: float = PICO_MONSTAR_RANGE[0]
    max_range: float = PICO_MONSTAR_RANGE[1]
    noise_rel: float = 0.005
    noise_abs: float = 0.005
    dropout: float = 0.0
    name: str = "tof"
    mixed_pixels: float = 0.0
    mixed_threshold: float = 0.05
    rate_hz: float = 5.0

    time_varying = False  # the rays do not change between frames: a static cast holds for the recording
    motion_slices = 1  # the whole frame is exposed at once

    def __post_init__(self):
        rot = np.asarray(self.rotation, dtype=np.float64)
        if rot.shape != (3, 3) or not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6):
            raise ValueError("camera rotation must be a 3x3 orthonormal matrix")
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "position", tuple(float(v) for v in self.position))
        if self.width < 1 or self.height < 1:
            raise ValueError(f"camera resolution must be positive, got {self.width}x{self.height}")
        if not (0 < self.hfov_deg < 180 and 0 < self.vfov_deg < 180):
            raise ValueError("camera fields of view must be between 0 and 180 degrees")
        if not (0 <= self.min_range < self.max_range):
            raise ValueError("camera needs 0 <= min_range < max_range")
        if not (0 <= self.dropout < 1):
            raise ValueError(f"dropout must be a fraction in [0, 1), got {self.dropout}")
        if self.noise_rel < 0 or self.noise_abs < 0:
            raise ValueError("noise parameters must be non-negative")
        if not (0 <= self.mixed_pixels <= 1) or self.mixed_threshold <= 0:
            raise ValueError("mixed_pixels must be a probability and mixed_threshold positive")
        if not self.rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz}")

    @classmethod
    def looking_at(cls, position, target, up=(0.0, 0.0, 1.0), **kwargs) -> ToFCamera:
        """A camera at ``position`` whose optical axis passes through ``target``."""
        return cls(tuple(position), look_at_rotation(position, target, up), **kwargs)

    @classmethod
    def pico_monstar(cls, position, target, resolution=PICO_MONSTAR_RESOLUTION, **kwargs) -> ToFCamera:
        """A pmd pico Monstar (100 x 85 degrees, 0.5-6 m); a lower ``resolution`` keeps the field of view."""
        width, height = resolution
        return cls.looking_at(position, target, width=int(width), height=int(height), **kwargs)

    @property
    def n_pixels(self) -> int:
        return self.width * self.height

    def raw(self, mixed_pixels: float = RAW_MIXED_PIXELS) -> ToFCamera:
        """This camera without its driver's flying-pixel filter: ``mixed_pixels`` of its depth-edge pixels
        return a range between the two sides (see the module docstring)."""
        return dataclasses.replace(self, mixed_pixels=mixed_pixels)

    @cached_property
    def rays_camera(self) -> np.ndarray:
        """(H*W, 3) unit ray directions in the optical frame, row-major over the image."""
        fx = (self.width / 2) / np.tan(np.radians(self.hfov_deg) / 2)
        fy = (self.height / 2) / np.tan(np.radians(self.vfov_deg) / 2)
        u = (np.arange(self.width) + 0.5 - self.width / 2) / fx
        v = (np.arange(self.height) + 0.5 - self.height / 2) / fy
        uu, vv = np.meshgrid(u, v)
        rays = np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1)
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        rays.setflags(write=False)
        return rays

    @cached_property
    def rays_world(self) -> np.ndarray:
        """(H*W, 3) unit ray directions in the world frame."""
        rays = self.rays_camera @ self.rotation.T
        rays.setflags(write=False)
        return rays

    def cast(self, objects: Iterable[Shape], base: Hits | None = None, t: float = 0.0) -> Hits:
        """Nearest hit per pixel over ``objects`` (and over ``base``'s objects, cast earlier).

        ``objects`` may also be a callable of scene time giving the shapes; it is called with ``t``.
        """
        if callable(objects):
            objects = objects(t)
        if base is None:
            dist = np.full(self.n_pixels, np.inf)
            ids = np.full(self.n_pixels, -1, dtype=np.int32)
            offset = 0
        else:
            dist, ids, offset = base.dist.copy(), base.ids.copy(), base.n_objects
        origin, dirs = self.origin, self.rays_world
        objects = list(objects)
        native = native_nearest_hits(objects, origin, dirs)
        if native is not None:  # the same hits, cast in the native core
            closer = native[0] < dist
            dist[closer] = native[0][closer]
            ids[closer] = offset + native[1][closer]
        for i, obj in enumerate(objects if native is None else ()):
            rows = self._candidate_rays(obj)
            if rows is None:
                hit = obj.intersect(origin, dirs)
                closer = hit < dist
                dist[closer] = hit[closer]
                ids[closer] = offset + i
            elif rows.size:
                hit = obj.intersect(origin, dirs[rows])
                closer = hit < dist[rows]
                dist[rows[closer]] = hit[closer]
                ids[rows[closer]] = offset + i
        prev = () if base is None else tuple(base.objects)
        return Hits(dist, ids, offset + len(objects), (*prev, *objects), float(t))

    def _candidate_rays(self, obj: Shape) -> np.ndarray | None:
        """Indices of the rays inside the cone around ``obj``'s bounding sphere; None: test all rays."""
        sphere = obj.bounding_sphere()
        if sphere is None:
            return None
        center, radius = sphere
        to_center = center - self.origin
        d = float(np.linalg.norm(to_center))
        if d <= radius * 1.01:  # the camera is at or inside the sphere
            return None
        cos_cone = np.sqrt(1.0 - (radius / d) ** 2) - 1e-9
        return np.flatnonzero(self.rays_world @ (to_center / d) >= cos_cone)

    def _mix_edges(self, dist: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Ranges with mixed pixels: on a depth edge, a draw between the pixel's and its neighbour's range."""
        d = dist.reshape(self.height, self.width)
        jump = np.zeros_like(d)  # signed range step to the neighbour across the strongest edge
        for axis in (0, 1):
            for step in (1, -1):
                nb = np.full_like(d, np.inf)
                src = [slice(None), slice(None)]
                dst = [slice(None), slice(None)]
                src[axis] = slice(step, None) if step > 0 else slice(None, step)
                dst[axis] = slice(None, -step) if step > 0 else slice(-step, None)
                nb[tuple(dst)] = d[tuple(src)]
                with np.errstate(invalid="ignore"):
                    diff = np.where(np.isfinite(nb) & np.isfinite(d), nb - d, 0.0)
                jump = np.where(np.abs(diff) > np.abs(jump), diff, jump)
        edge = np.flatnonzero(np.abs(jump) > self.mixed_threshold)
        mixed = edge[rng.random(edge.size) < self.mixed_pixels]
        out = dist.copy()
        out[mixed] += rng.random(mixed.size) * jump.reshape(-1)[mixed]
        return out

    def _returns(self, hits: Hits, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the pixels that return and their measured ranges."""
        dist = self._mix_edges(hits.dist, rng) if self.mixed_pixels > 0 else hits.dist
        return self._gate_and_noise(dist, rng)

    def _points(self, idx: np.ndarray, r: np.ndarray, frame: str) -> np.ndarray:
        return self._along(self.rays_camera, self.rays_world, idx, r, frame)

    def measure(self, hits: Hits, rng, frame: str = "world", return_times: bool = False):
        """Turn a cast into a frame: mixed pixels, range gate, dropouts, range noise.

        Returns (points float32, ids), plus the per-point times (all 0: one exposure) with ``return_times``.
        """
        idx, r = self._returns(hits, _as_rng(rng))
        pts = self._points(idx, r, frame)
        if return_times:
            return pts, hits.ids[idx], np.zeros(idx.size)
        return pts, hits.ids[idx]

    def scan(self, objects, rng=None, *, base: Hits | None = None, frame: str = "world", t: float = 0.0) -> Scan:
        """One frame as a :class:`Scan` (points, ids, times, pixel indices, row-major over the image)."""
        hits = self.cast(objects, base, t)
        idx, r = self._returns(hits, _as_rng(rng))
        return Scan(self._points(idx, r, frame), hits.ids[idx], np.zeros(idx.size), idx)

    def sees(self, points) -> np.ndarray:
        """Whether world points lie in the field of view and range (ignoring occlusion)."""
        p = (np.asarray(points, dtype=np.float64) - self.origin) @ self.rotation
        z = p[..., 2]
        r = np.linalg.norm(p, axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inside = (np.abs(p[..., 0] / z) <= np.tan(np.radians(self.hfov_deg) / 2)) & (
                np.abs(p[..., 1] / z) <= np.tan(np.radians(self.vfov_deg) / 2)
            )
        return (z > 0) & inside & (r >= self.min_range) & (r <= self.max_range)


def _as_rng(rng) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(rng)

