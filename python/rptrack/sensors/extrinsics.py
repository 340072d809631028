"""Sensor poses given by the user: a YAML file with one pose per frame_id.

    frame: world                 # the frame the poses are in (reported with the trajectory)
    sensors:
      pico_front:                # a cloud's header frame_id
        translation: [0.1, 0.1, 2.5]
        quaternion: [0, 0, 0, 1] # x y z w; or  rpy_deg: [roll, pitch, yaw]
      pico_side:
        translation: [0.1, 4.9, 2.5]
        rpy_deg: [0, 35, -60]

`--save-extrinsics` writes the same format (quaternions), with the refinement's fitness as a comment.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rptrack.sensors.transforms import make_transform, quaternion_of


class ExtrinsicsError(ValueError):
    """A malformed extrinsics file (the message names the file and the entry)."""


@dataclass
class Extrinsics:
    frame: str = "world"
    poses: dict[str, np.ndarray] = field(default_factory=dict)  # frame_id -> 4x4 world_T_sensor
    notes: dict[str, str] = field(default_factory=dict)

    @classmethod
    def load(cls, path: str | Path) -> Extrinsics:
        import yaml

        path = Path(path)
        if not path.is_file():
            raise ExtrinsicsError(f"{path}: no such extrinsics file")
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except (yaml.YAMLError, UnicodeDecodeError) as e:
            raise ExtrinsicsError(f"{path}: not valid YAML ({str(e).splitlines()[0]})") from None
        if not isinstance(data, dict) or not isinstance(data.get("sensors"), dict) or not data["sensors"]:
            raise ExtrinsicsError(f"{path}: expected a 'sensors:' mapping of frame_id -> pose")
        out = cls(frame=str(data.get("frame", "world")))
        for name, entry in data["sensors"].items():
            out.poses[str(name).lstrip("/")] = _pose_of(path, str(name), entry)
        return out

    def save(self, path: str | Path):
        lines = [f"frame: {self.frame}", "sensors:"]
        for name, t in self.poses.items():
            if name in self.notes:
                lines.append(f"  # {self.notes[name]}")
            q = quaternion_of(t)
            lines.append(f"  {name}:")
            lines.append("    translation: [" + ", ".join(f"{v:.6f}" for v in t[:3, 3]) + "]")
            lines.append("    quaternion: [" + ", ".join(f"{v:.9f}" for v in q) + "]")
        Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def _pose_of(path: Path, name: str, entry) -> np.ndarray:
    where = f"{path}: sensor {name!r}"
    if not isinstance(entry, dict):
        raise ExtrinsicsError(f"{where}: expected translation and quaternion or rpy_deg")
    try:
        t = np.asarray(entry.get("translation", [0, 0, 0]), np.float64)
        if t.shape != (3,) or not np.isfinite(t).all():
            raise ValueError
    except (TypeError, ValueError):
        raise ExtrinsicsError(f"{where}: translation must be three numbers") from None
    if "quaternion" in entry:
        q = np.asarray(entry["quaternion"], np.float64)
        if q.shape != (4,) or not np.isfinite(q).all() or np.linalg.norm(q) < 1e-9:
            raise ExtrinsicsError(f"{where}: quaternion must be four numbers x y z w, not all zero")
        return make_transform(t, q)
    if "rpy_deg" in entry:
        r = np.asarray(entry["rpy_deg"], np.float64)
        if r.shape != (3,) or not np.isfinite(r).all():
            raise ExtrinsicsError(f"{where}: rpy_deg must be three numbers (roll, pitch, yaw in degrees)")
        from scipy.spatial.transform import Rotation  # lazily: 0.7 s of start-up (see sensors.transforms)

        return make_transform(t, rotation=Rotation.from_euler("xyz", r, degrees=True).as_matrix())
    raise ExtrinsicsError(f"{where}: give quaternion [x, y, z, w] or rpy_deg [roll, pitch, yaw]")
