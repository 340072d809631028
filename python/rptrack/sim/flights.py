"""3-D robot motions (drones): ``position(t) -> (x, y, z, yaw)`` with z the height of the robot's lowest
point above the floor, and ``path(t) -> (x, y, yaw)`` as the ground paths of :mod:`rptrack.sim.paths` answer.

Straight lines between waypoints, smooth random flights through seeded waypoints, and real flights replayed
from motion-capture CSVs (:func:`mocap_flight_path`: the drone tracks of ``shared/realdata``, fitted into the
simulated room's flight area).
"""

from __future__ import annotations

import pathlib

import numpy as np

from rptrack.sim.paths import closed_spline, random_waypoints, resample_polyline, wrap_angle

# --- 3-D paths -----------------------------------------------------------------------------------------------


class Path3D:
    """A 3-D motion as a table of samples, linearly interpolated: ``position(t)`` gives (..., 4) x, y, z, yaw
    with z the height of the robot's lowest point above the floor, ``path(t)`` (x, y, yaw) as a ground path.

    Sample times are relative to the start of the motion, which begins ``initial_wait`` s into the scene;
    before it the first sample holds, after the last sample the last one holds (or, with ``loop``, the
    table repeats).
    """

    def __init__(self, times, xyz, yaw=0.0, initial_wait: float = 0.0, loop: bool = False, name: str = "flight",
                 meta: dict | None = None):
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        if len(times) != len(xyz) or len(times) == 0:
            raise ValueError("a 3-D path needs as many sample times as positions, at least one")
        if np.any(np.diff(times) <= 0) or not np.all(np.isfinite(times)) or not np.all(np.isfinite(xyz)):
            raise ValueError("sample times must be finite and strictly increasing, positions finite")
        if initial_wait < 0:
            raise ValueError("initial_wait must be non-negative")
        yaw = np.broadcast_to(np.asarray(yaw, dtype=np.float64), times.shape)
        self.times = times - times[0]
        self.xyz = xyz
        self.yaw = np.unwrap(yaw)
        self.initial_wait = float(initial_wait)
        self.loop = bool(loop) and len(times) > 1
        self.name = name
        self.meta = dict(meta or {})
        self.period = float(self.times[-1])
        self.start = (float(xyz[0, 0]), float(xyz[0, 1]), float(wrap_angle(self.yaw[0])))

    def __repr__(self) -> str:
        return f"Path3D({self.name!r}, period={self.period:.2f} s, {len(self.times)} samples, loop={self.loop})"

    @property
    def total_time(self) -> float:
        return self.initial_wait + self.period

    def _tau(self, t) -> np.ndarray:
        tau = np.asarray(t, dtype=np.float64) - self.initial_wait
        if self.loop and self.period > 0:
            tau = np.where(tau >= 0, np.mod(tau, self.period), tau)
        return np.clip(tau, 0.0, self.period)

    def position(self, t) -> np.ndarray:
        tau = self._tau(t)
        flat = tau.reshape(-1)
        cols = [np.interp(flat, self.times, self.xyz[:, k]) for k in range(3)]
        cols.append(wrap_angle(np.interp(flat, self.times, self.yaw)))
        return np.stack(cols, axis=-1).reshape(tau.shape + (4,))

    def __call__(self, t) -> np.ndarray:
        return self.position(t)[..., [0, 1, 3]]

    def velocity(self, t) -> np.ndarray:
        """(..., 3) velocity (m/s) at time(s) ``t``: the slope of the sample interval, 0 outside the motion."""
        t = np.asarray(t, dtype=np.float64)
        if len(self.times) < 2:
            return np.zeros(t.shape + (3,))
        tau = t - self.initial_wait
        inside = (tau >= 0) & (self.loop | (tau < self.period))
        tau = self._tau(t)
        i = np.clip(np.searchsorted(self.times, tau, side="right") - 1, 0, len(self.times) - 2)
        v = (self.xyz[i + 1] - self.xyz[i]) / (self.times[i + 1] - self.times[i])[..., None]
        return np.where(inside[..., None], v, 0.0)

    def moving(self, t) -> np.ndarray:
        """Whether the robot moves faster than 2 cm/s at time(s) ``t``."""
        return np.linalg.norm(self.velocity(t), axis=-1) > 0.02


def flight_path(points, speed: float = 0.5, hover: float = 1.0, initial_wait: float = 1.0, loop: bool = False,
                yaw: float = 0.0, name: str = "flight") -> Path3D:
    """Straight flights at ``speed`` through 3-D ``points`` (x, y, z of the drone's lowest point),
    hovering ``hover`` s at each; a looping flight returns to the first point."""
    pts = [np.asarray(p, dtype=np.float64) for p in points]
    if len(pts) < 2:
        raise ValueError("a flight needs at least two points")
    if loop:
        pts.append(pts[0])
    times, xyz = [0.0], [pts[0]]
    for p in pts[1:]:
        d = float(np.linalg.norm(p - xyz[-1]))
        if d > 1e-9:
            times.append(times[-1] + d / speed)
            xyz.append(p)
        if hover > 0:
            times.append(times[-1] + hover)
            xyz.append(p)
    return Path3D(times, xyz, yaw, initial_wait, loop, name)


def random_flight_path(volume=((1.5, 1.5, 0.6), (4.5, 4.5, 2.2)), n_waypoints: int = 8, seed: int = 0,
                       speed: float = 0.6, initial_wait: float = 2.0, spacing: float = 0.02, yaw: float = 0.0,
                       name: str = "random_flight") -> Path3D:
    """Take off vertically from the floor, fly a smooth closed curve through ``n_waypoints`` random
    (seeded) points of ``volume`` ((x0, y0, z0), (x1, y1, z1)) at ``speed``, and land where it took off."""
    lo, hi = (np.asarray(v, dtype=np.float64) for v in volume)
    if np.any(hi <= lo) or n_waypoints < 3:
        raise ValueError("random_flight_path needs a non-empty volume and at least 3 waypoints")
    rng = np.random.default_rng(seed)
    margin = 0.1 * (hi - lo)
    way = random_waypoints(rng, lo + margin, hi - margin, n_waypoints, 0.35 * float(np.min(hi[:2] - lo[:2])))
    loop = np.clip(closed_spline(way, spacing), lo, hi)
    ground = np.array([loop[0, 0], loop[0, 1], 0.0])
    climb = resample_polyline(np.vstack([ground, loop[0]]), spacing)
    pts = np.vstack([climb[:-1], loop, climb[::-1][1:]])
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.r_[True, step > 1e-9]
    pts = pts[keep]
    times = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]) / speed
    return Path3D(times, pts, yaw, initial_wait, False, name)


# --- real flights from motion capture ------------------------------------------------------------------------


def default_realdata_root() -> pathlib.Path:
    """Where the real flight tracks are: ``$RPTRACK_REALDATA`` when set (never passed over for another place
    when it is missing), else ``shared/realdata`` beside the
    checkout the package was installed from in development (editable), else ``../shared/realdata`` or
    ``shared/realdata`` from the working directory (a checkout's root, as the tests and benchmarks run)."""
    import os

    import rptrack

    env = os.environ.get("RPTRACK_REALDATA")
    if env:
        return pathlib.Path(env)  # as set, even where it is missing: the flight scenarios then say so
    candidates = [
        pathlib.Path(rptrack.__file__).resolve().parents[2].parent / "shared" / "realdata",
        pathlib.Path.cwd().parent / "shared" / "realdata",
        pathlib.Path.cwd() / "shared" / "realdata",
    ]
    for c in candidates:
        if c.is_dir():
            return c
    return candidates[0]


def mocap_flights(root=None) -> list[pathlib.Path]:
    """The motion-capture CSVs available (``tiers_mocap_gt/*.csv`` under ``root``); empty when absent."""
    root = pathlib.Path(root) if root is not None else default_realdata_root()
    folder = root / "tiers_mocap_gt" if (root / "tiers_mocap_gt").is_dir() else root
    return sorted(folder.glob("*.csv")) if folder.is_dir() else []


def _mocap_file(source, root=None) -> pathlib.Path:
    path = pathlib.Path(source)
    if path.suffix == ".csv" and path.is_file():
        return path
    for f in mocap_flights(root):
        if f.stem == path.stem:
            return f
    raise FileNotFoundError(f"no motion-capture CSV {source!r} (looked under {root or default_realdata_root()})")


def load_mocap_csv(path) -> tuple[np.ndarray, np.ndarray]:
    """(times in s from the first sample, (N,3) x, y, z) of a motion-capture CSV with columns
    ``rosbagTimestamp`` (ns), ..., ``x``, ``y``, ``z``; sorted by time, repeated stamps dropped."""
    import csv

    with open(path, newline="") as f:
        header = next(csv.reader(f))
    names = [h.strip() for h in header]
    try:
        cols = [names.index("rosbagTimestamp"), names.index("x"), names.index("y"), names.index("z")]
    except ValueError as err:
        raise ValueError(f"{path}: expected columns rosbagTimestamp, x, y, z; got {names}") from err
    raw = np.loadtxt(path, delimiter=",", skiprows=1, usecols=cols, dtype=np.float64, ndmin=2)
    raw = raw[np.all(np.isfinite(raw), axis=1)]
    if len(raw) < 2:
        raise ValueError(f"{path}: fewer than two samples")
    stamps = np.asarray(raw[:, 0], dtype=np.float64)
    order = np.argsort(stamps, kind="stable")
    stamps, xyz = stamps[order], raw[order, 1:]
    t = (stamps - stamps[0]) * 1e-9
    keep = np.r_[True, np.diff(t) > 0]
    return t[keep], xyz[keep]


def fit_to_area(xyz: np.ndarray, work_area, fit: str = "scale") -> tuple[np.ndarray, dict]:
    """Move a trajectory into ``work_area`` ((x0, y0, z0), (x1, y1, z1)); z0 is the floor.

    The lowest sample is put on the floor when it is within 0.5 m of the recording's zero (a drone starts
    or ends landed), otherwise heights are kept. The horizontal bounding box is centred on the area's;
    with ``fit="scale"`` the trajectory is also turned by 90 degrees when that fits it better and shrunk
    (the same factor in x and y, another in z) until it fits. Returns the points and what was done.
    """
    if fit not in ("scale", "translate"):
        raise ValueError(f"fit must be 'scale' or 'translate', got {fit!r}")
    lo, hi = (np.asarray(v, dtype=np.float64) for v in work_area)
    p = np.asarray(xyz, dtype=np.float64).copy()
    floor = float(p[:, 2].min()) if p[:, 2].min() < 0.5 else 0.0
    p[:, 2] -= floor
    size = hi[:2] - lo[:2]
    ext = np.ptp(p[:, :2], axis=0)
    scale, rotated, scale_z = 1.0, False, 1.0
    if fit == "scale":
        straight = float(np.min(size / np.maximum(ext, 1e-9)))
        turned = float(np.min(size / np.maximum(ext[::-1], 1e-9)))
        if turned > straight:
            p[:, :2] = np.column_stack([-p[:, 1], p[:, 0]])
            rotated, straight = True, turned
        scale = min(1.0, straight)
        top = float(p[:, 2].max())
        scale_z = min(1.0, (hi[2] - lo[2]) / top) if top > 0 else 1.0
    mid = (p[:, :2].min(axis=0) + p[:, :2].max(axis=0)) / 2
    p[:, :2] = (lo[:2] + hi[:2]) / 2 + (p[:, :2] - mid) * scale
    p[:, 2] = lo[2] + p[:, 2] * scale_z
    return p, {"scale": scale, "scale_z": scale_z, "rotated": rotated, "floor": floor}


def mocap_flight_path(source="tello_track_1", rate_hz: float = 10.0,
                      work_area=((1.5, 1.5, 0.0), (4.5, 4.5, 2.5)), fit: str = "scale", yaw: float = 0.0,
                      root=None, initial_wait: float = 0.0, loop: bool = False, name: str | None = None) -> Path3D:
    """A real flight: a motion-capture CSV (a file, or a name like "tello_track_1" under ``root``, by
    default ``../shared/realdata/tiers_mocap_gt``) resampled to ``rate_hz`` and moved into ``work_area``.

    Resampling interpolates onto a 100 Hz grid (bridging tracking gaps with straight lines), averages over
    one output period (so jitter and duplicated stamps do not alias) and keeps one sample per period.
    See :func:`fit_to_area` for the placement; ``meta`` records it with the source file.
    """
    if not rate_hz > 0:
        raise ValueError("rate_hz must be positive")
    path = _mocap_file(source, root)
    t, xyz = load_mocap_csv(path)
    fine_hz = max(100.0, rate_hz)
    fine_t = np.arange(0.0, t[-1] + 1e-9, 1.0 / fine_hz)
    fine = np.column_stack([np.interp(fine_t, t, xyz[:, k]) for k in range(3)])
    width = int(round(fine_hz / rate_hz))
    if width > 1:
        kernel = np.ones(width) / width
        padded = np.pad(fine, ((width // 2, width - 1 - width // 2), (0, 0)), mode="edge")
        fine = np.column_stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(3)])
    out_t = np.arange(0.0, fine_t[-1] + 1e-9, 1.0 / rate_hz)
    out = np.column_stack([np.interp(out_t, fine_t, fine[:, k]) for k in range(3)])
    placed, info = fit_to_area(out, work_area, fit)
    info.update(source=str(path), rate_hz=float(rate_hz), duration=float(out_t[-1]))
    return Path3D(out_t, placed, yaw, initial_wait, loop, name or f"mocap_{path.stem}", info)


FLIGHTS = {
    "flight": flight_path,
    "random_flight": random_flight_path,
    "mocap": mocap_flight_path,
}
