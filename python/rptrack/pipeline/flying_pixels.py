"""Raw sensor data before any other stage: a range gate and a flying-pixel filter, per message.

Drivers publish what their sensor returned. LiDAR drivers write NaN, infinities or huge values (1e30) for a
missing return; ToF cameras without their driver's filter return *flying pixels* on every depth edge, a range
interpolated between the near and the far surface along the pixel's view ray (a raw pico-class camera does
this for about a third of its edge pixels). A robot's points then reach back along the view rays toward the
wall behind it, its box no longer fits the robot's model, and the tracker loses it.

:class:`RawFilter` cleans one message at a time, in its sensor's own frame (the sensor at the origin), before
scan integration and merging, where each point still knows its view ray and, for an organised cloud, its
pixel (:class:`~rptrack.io.frames.PixelGrid`):

1. **range gate**: points farther than ``input.max_range`` from the sensor, and non-finite ones, go;
2. **flying pixels** (``input.flying_pixels``): a pixel whose range agrees with no neighbours on two opposite
   sides, nor with ``min_support`` of them, is dropped. Organised clouds are compared on their image grid,
   unorganised ones with their nearest neighbours in view direction. The geometry and its thresholds are
   those of the Rust kernel (``rust/flying_pixels.rs``).

   Only a grid that is a camera image is compared on the grid: neighbouring pixels about as far apart
   across as down, and the step to the right neighbour at right angles to the step to the one below
   (:func:`camera_like`). A LiDAR's organised cloud (an Ouster's rings by columns, its beams staggered in
   azimuth and often stored column by column) is not: its "image neighbours" are not neighbours in view
   direction, and the test would take a quarter of its points. Such clouds are left alone, or, with
   ``flying_pixels = "all"``, filtered by view direction like unorganised ones.

:class:`RawStats` counts what each step removed, for the run's summary.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from rptrack import _core
from rptrack.config import InputConfig
from rptrack.io.frames import Frame, PixelGrid

log = logging.getLogger(__name__)


@dataclass
class RawStats:
    """Points seen and removed by a :class:`RawFilter` so far (all sensors together)."""

    points: int = 0  # points offered
    out_of_range: int = 0  # beyond max_range or non-finite
    flying: int = 0  # flying pixels
    organised: int = 0  # messages filtered on their image grid
    unorganised: int = 0  # messages filtered by view direction
    not_camera: int = 0  # organised messages whose grid is no camera image (a LiDAR's), not filtered on it
    emptied: int = 0  # messages with nothing left

    def share(self, count: int) -> float:
        return count / self.points if self.points else 0.0

    def line(self, config: InputConfig) -> str:
        """One line for a run's summary: what the range gate and the flying-pixel filter removed."""
        gate = f"beyond {config.max_range:g} m" if config.max_range is not None else "non-finite"
        out = [f"{100 * self.share(self.out_of_range):.2f}% of points {gate} dropped"]
        if config.flying_pixels == "off":
            out.append("flying-pixel filter off (input.flying_pixels)")
        else:
            how = []
            if self.organised:
                how.append(f"{self.organised} organised message(s) on their image grid")
            if self.unorganised:
                how.append(f"{self.unorganised} unorganised by view direction")
            if self.not_camera and config.flying_pixels == "organised":
                how.append(f"{self.not_camera} organised message(s) left alone: their grid is no camera image "
                           "(a LiDAR's)")
            if not how:
                how.append("no organised message" if config.flying_pixels == "organised" else "no message")
            out.append(f"{100 * self.share(self.flying):.2f}% removed as flying pixels ({', '.join(how)})")
        if self.emptied:
            out.append(f"{self.emptied} message(s) left empty and skipped")
        return "raw data: " + "; ".join(out)


def sensor_kind(points: np.ndarray, grid: PixelGrid | None) -> str:
    """The kind of sensor a message comes from, for the model fit's noise model (RefineConfig.sensor):
    "tof" for a cloud on a camera's image grid (:func:`camera_like`), "lidar" otherwise (an unorganised
    cloud, or a LiDAR's rings published as an image)."""
    if grid is None or len(grid.pixels) != len(points):
        return "lidar"
    pts = np.ascontiguousarray(points, np.float32)
    return "tof" if camera_like(pts, grid, np.zeros(3), np.isfinite(pts).all(axis=1)) else "lidar"


def camera_like(points: np.ndarray, grid: PixelGrid, origin, keep: np.ndarray | None = None) -> bool:
    """Whether an organised cloud's grid is a camera image: among the pixels whose right and lower
    neighbours are there too, the median step to the one below is 0.5 to 2 times the step to the one to the
    right, and the two steps are at right angles (median |cos| below 0.5; a pinhole grid's are within a few
    degrees of it, a LiDAR's rings read as an image give about 1). Fewer than 50 such pixels: no evidence,
    taken as a camera (a tiny image)."""
    pts = np.asarray(points)
    pixels = grid.pixels
    if keep is not None:
        pts, pixels = pts[keep], pixels[keep]
    d = pts.astype(np.float64) - np.asarray(origin, np.float64)
    r = np.linalg.norm(d, axis=1)
    ok = r > 0
    u = d[ok] / r[ok, None]
    pixels = pixels[ok]
    size = grid.height * grid.width
    at = np.full(size + grid.width + 1, -1, np.int64)
    at[pixels] = np.arange(len(pixels))
    right = np.where(pixels % grid.width < grid.width - 1, at[pixels + 1], -1)
    below = at[pixels + grid.width]
    both = (right >= 0) & (below >= 0)
    if both.sum() < 50:
        return True
    a = u[right[both]] - u[both]
    b = u[below[both]] - u[both]
    la, lb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    fine = (la > 0) & (lb > 0)
    ratio = np.median(lb[fine]) / np.median(la[fine])
    cos = np.median(np.abs(np.einsum("ij,ij->i", a[fine], b[fine])) / (la[fine] * lb[fine]))
    return bool(0.5 <= ratio <= 2.0 and cos < 0.5)


class RawFilter:
    """Range gate and flying-pixel filter of one run (see the module docstring); keeps :attr:`stats`.

    >>> raw = RawFilter(TrackerConfig().input)
    >>> frames = raw.frames(recording)   # doctest: +SKIP
    """

    def __init__(self, config: InputConfig):
        self.config = config
        self.stats = RawStats()
        self._camera: dict = {}  # per sensor (topic and image size): whether its grid is a camera image

    @property
    def active(self) -> bool:
        return self.config.max_range is not None or self.config.flying_pixels != "off"

    def mask(self, points: np.ndarray, origin=(0.0, 0.0, 0.0), grid: PixelGrid | None = None,
             sensor: str = "") -> np.ndarray:
        """Keep-mask of one message's ``points`` ((N,3) float32) seen from ``origin`` (the sensor's position
        in the points' frame), with the image ``grid`` of an organised cloud (or None); counts into
        :attr:`stats`. Whether a sensor's grid is a camera image is decided on its first message and kept,
        per ``sensor`` name and image size."""
        cfg = self.config
        pts = np.asarray(points)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points must be an (N, 3) array of x, y, z, got shape {pts.shape}")
        if grid is not None and len(grid.pixels) != len(pts):
            raise ValueError(f"grid has {len(grid.pixels)} pixels for {len(pts)} points")
        pts = np.ascontiguousarray(pts, dtype=np.float32)
        origin = np.asarray(origin, np.float64).reshape(3)
        n = len(pts)
        self.stats.points += n
        # The flat check first: decoded clouds are finite already, and the per-row one costs ~2 ms a ToF frame.
        keep = np.ones(n, bool) if np.isfinite(pts).all() else np.isfinite(pts).all(axis=1)
        if cfg.max_range is not None:
            with np.errstate(over="ignore", invalid="ignore"):  # 1e30 squares to inf: beyond any range
                d = pts - origin.astype(np.float32) if origin.any() else pts  # in the sensor's frame: as is
                keep &= np.einsum("ij,ij->i", d, d) <= np.float32(cfg.max_range) ** 2
        self.stats.out_of_range += n - int(keep.sum())
        mode = cfg.flying_pixels
        if mode == "off" or not keep.any() or (mode == "organised" and grid is None):
            return keep
        if grid is not None:
            key = (sensor, grid.height, grid.width)
            if key not in self._camera:
                self._camera[key] = camera_like(pts, grid, origin, keep)
            if not self._camera[key]:
                self.stats.not_camera += 1
                if mode == "organised":
                    return keep
                grid = None  # "all": by view direction
        idx = np.flatnonzero(keep)
        sub = pts if len(idx) == n else pts[idx]
        common = (cfg.max_incidence, cfg.noise_rel, cfg.noise_abs, cfg.noise_sigmas, cfg.min_support, cfg.passes)
        if grid is not None:
            pixels = grid.pixels if len(idx) == n else grid.pixels[idx]
            kept = _core.flying_pixel_mask_grid(sub, np.ascontiguousarray(pixels, np.int64), grid.width,
                                                grid.height, tuple(origin), *common)
            self.stats.organised += 1
        else:
            kept = _core.flying_pixel_mask_rays(sub, tuple(origin), *common, cfg.neighbours)
            self.stats.unorganised += 1
        self.stats.flying += len(idx) - int(kept.sum())
        keep[idx[~kept]] = False
        return keep

    def frame(self, frame: Frame) -> Frame | None:
        """``frame`` (in its sensor's own frame) without the points the filter drops; the same object when it
        drops none, None when it drops all (counted in ``stats.emptied``)."""
        if not self.active:
            return frame
        keep = self.mask(frame.points, grid=frame.grid, sensor=frame.topic)
        if keep.all():
            return frame
        if not keep.any():
            self.stats.emptied += 1
            if self.stats.emptied == 1:
                log.warning("%s: message at %.3f s has no point left after the range gate and the flying-pixel "
                            "filter; skipped (and any like it)", frame.source or frame.topic, frame.stamp)
            return None
        return dataclasses.replace(
            frame,
            points=np.ascontiguousarray(frame.points[keep]),
            times=None if frame.times is None else frame.times[keep],
            grid=None if frame.grid is None else frame.grid.subset(keep),
        )

    def frames(self, frames: Iterable[Frame]) -> Iterator[Frame]:
        """:meth:`frame` over a stream of frames (a recording), the emptied ones left out."""
        for frame in frames:
            out = self.frame(frame)
            if out is not None:
                yield out
