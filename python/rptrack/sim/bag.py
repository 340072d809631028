"""Writing a simulated scenario as a real recording: PointCloud2 per sensor in its own frame, /tf_static,
and the ground truth as TUM (one file per tracked robot), so that the whole reading path (bags, TF,
registration) can be exercised on data whose truth is known.

The sensor frames are camera optical frames (x right, y down, z forward), as a ToF camera driver
publishes them. The poses written to /tf_static can be made wrong on purpose (``tf_errors``) to test the
registration that refines them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rptrack.sim.recording import Scenario, ground_truth, iter_scans

FORMATS = ("mcap", "sqlite3", "ros1")


def _typestore(fmt: str):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if fmt != "ros1":
        return get_typestore(Stores.ROS2_HUMBLE)
    ts = get_typestore(Stores.ROS1_NOETIC)
    if "tf2_msgs/msg/TFMessage" not in ts.types:  # not in rosbags' noetic store: add it from its definition
        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    return ts


def pointcloud2(ts, points: np.ndarray, stamp: float, frame_id: str, ros1: bool, times: np.ndarray | None = None,
                time_field: str | None = None, grid: tuple[int, int, np.ndarray] | None = None):
    """A sensor_msgs/PointCloud2 of float32 x, y, z (little-endian), with a per-point time
    field as drivers write it when ``time_field`` is given: ``timestamp`` (float64, absolute ns, Livox) or
    ``t`` (uint32, ns after the header stamp, Ouster). ``times`` are seconds after ``stamp``. Unorganised,
    or with ``grid`` = (height, width, pixel of each point) organised as a ToF camera's driver publishes
    it: the whole image, NaN where a pixel returned nothing."""
    PointCloud2 = ts.types["sensor_msgs/msg/PointCloud2"]  # rosbags names ROS 1 types like ROS 2 ones
    PointField = ts.types["sensor_msgs/msg/PointField"]
    fields = [PointField(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")]
    n = len(points)
    if time_field == "timestamp":
        dtype = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("pad", "<u4"), ("timestamp", "<f8")])
        fields.append(PointField(name="timestamp", offset=16, datatype=8, count=1))
    elif time_field == "t":
        dtype = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("t", "<u4")])
        fields.append(PointField(name="t", offset=12, datatype=6, count=1))
    else:
        dtype = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    height, width, at = (1, n, slice(None)) if grid is None else grid
    rec = np.zeros(height * width, dtype)
    if grid is not None:
        for c in "xyz":
            rec[c] = np.nan
    for k, c in enumerate("xyz"):
        rec[c][at] = points[:, k]
    if time_field == "timestamp":
        rec["timestamp"][at] = (stamp + times) * 1e9
    elif time_field == "t":
        rec["t"][at] = np.round(times * 1e9).astype(np.uint32)
    data = rec.view(np.uint8).reshape(-1)
    return PointCloud2(header=_header(ts, stamp, frame_id, ros1), height=height, width=width, fields=fields,
                       is_bigendian=False, point_step=dtype.itemsize, row_step=dtype.itemsize * width, data=data,
                       is_dense=grid is None)


def time_field_of(camera) -> str | None:
    """How a real driver of this kind of sensor stamps its points: Livox, Ouster-like, or not at all."""
    kind = type(camera).__name__
    return {"RosetteLidar": "timestamp", "SpinningLidar": "t"}.get(kind)


def _header(ts, stamp: float, frame_id: str, ros1: bool):
    Header = ts.types["std_msgs/msg/Header"]
    sec, nsec = divmod(int(round(stamp * 1e9)), 1_000_000_000)
    t = ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
    return Header(seq=0, stamp=t, frame_id=frame_id) if ros1 else Header(stamp=t, frame_id=frame_id)


def tf_static(ts, transforms: Sequence[tuple[str, str, np.ndarray]], stamp: float, ros1: bool):
    """A tf2_msgs/TFMessage of (parent, child, 4x4 parent_T_child)."""
    from scipy.spatial.transform import Rotation

    g = "geometry_msgs/msg/"
    msgs = []
    for parent, child, t in transforms:
        q = Rotation.from_matrix(t[:3, :3]).as_quat()
        tr = ts.types[g + "Transform"](
            translation=ts.types[g + "Vector3"](x=float(t[0, 3]), y=float(t[1, 3]), z=float(t[2, 3])),
            rotation=ts.types[g + "Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        )
        msgs.append(ts.types[g + "TransformStamped"](header=_header(ts, stamp, parent, ros1), child_frame_id=child,
                                                     transform=tr))
    return ts.types["tf2_msgs/msg/TFMessage"](transforms=msgs)


def perturbation(translation_m: float, rotation_deg: float, seed: int = 0) -> np.ndarray:
    """A 4x4 error of the given size in a random direction about a random axis."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    t = np.eye(4)
    t[:3, :3] = Rotation.from_rotvec(np.radians(rotation_deg) * axis).as_matrix()
    t[:3, 3] = translation_m * direction
    return t


def camera_pose(camera) -> np.ndarray:
    """world_T_sensor of a simulated camera (its optical frame)."""
    t = np.eye(4)
    t[:3, :3] = np.asarray(camera.rotation, np.float64)
    t[:3, 3] = camera.origin
    return t


def ground_truth_names(scenario: Scenario) -> list[str]:
    """The stem of each tracked robot's ground-truth file: ``ground_truth`` for a one-robot scenario (as
    always), ``ground_truth_<name>`` per robot when there are several."""
    names = scenario.robot_names
    return ["ground_truth"] if len(names) == 1 else [f"ground_truth_{name}" for name in names]


def ground_truth_paths(scenario: Scenario, out: str | Path, fmt: str = "mcap") -> list[Path]:
    """Where :func:`write_bag` puts each robot's ground truth, in robot order: inside a ROS 2 bag folder
    (``out/ground_truth.tum``), beside a ROS 1 bag (``<stem>_ground_truth.tum``); with several robots the
    names end in ``_<robot name>``."""
    out = Path(out)
    if fmt == "ros1":
        return [out.parent / f"{out.stem}_{stem}.tum" for stem in ground_truth_names(scenario)]
    return [out / f"{stem}.tum" for stem in ground_truth_names(scenario)]


def write_bag(scenario: Scenario, out: str | Path, fmt: str = "mcap", topics: Sequence[str] | None = None,
              frame_ids: Sequence[str] | None = None, tf_errors: dict[int, np.ndarray] | None = None,
              world_frame: str = "world", organised: bool = False) -> dict:
    """Writes ``scenario`` to ``out`` (a folder for ROS 2 formats, a .bag file for ROS 1).

    ``organised``: ToF cameras' clouds as their image (height x width, NaN for no return), as their drivers
    publish them, instead of the returned points only.

    Returns a description: topics, frame ids, the true and the written sensor poses, and the ground-truth
    TUM files written beside the recording (:func:`ground_truth_paths`): ``ground_truth`` is robot 0's,
    ``ground_truths`` maps every tracked robot's name to its file, in robot order.
    """
    from rptrack.io.tum import write_tum

    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
    out = Path(out)
    ros1 = fmt == "ros1"
    ts = _typestore(fmt)
    n = len(scenario.cameras)
    topics = list(topics or [f"/sensor{i}/points" for i in range(n)])
    frame_ids = list(frame_ids or [f"sensor{i}_optical_frame" for i in range(n)])
    true_poses = [camera_pose(c) for c in scenario.cameras]
    written = [(tf_errors or {}).get(i, np.eye(4)) @ p for i, p in enumerate(true_poses)]
    truth = ground_truth(scenario)
    pc_type = "sensor_msgs/msg/PointCloud2"
    tf_type = "tf2_msgs/msg/TFMessage"
    serialize = ts.serialize_ros1 if ros1 else ts.serialize_cdr
    time_fields = [time_field_of(c) for c in scenario.cameras]

    if ros1:
        from rosbags.rosbag1 import Writer

        writer = Writer(out)
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
        writer = Writer(out, version=9, storage_plugin=plugin)
    with writer:
        if ros1:
            tf_conn = writer.add_connection("/tf_static", tf_type, typestore=ts, latching=1)
        else:
            tf_conn = writer.add_connection("/tf_static", tf_type, typestore=ts)
        conns = [writer.add_connection(t, pc_type, typestore=ts) for t in topics]
        t0 = float(truth[0, 0])
        tf = tf_static(ts, [(world_frame, f, p) for f, p in zip(frame_ids, written, strict=True)], t0, ros1)
        writer.write(tf_conn, int(round(t0 * 1e9)), serialize(tf, tf_type))
        for _, stamp, scans in iter_scans(scenario, frame="sensor"):
            for scan, cam, conn, fid, tfield in zip(scans, scenario.cameras, conns, frame_ids, time_fields,
                                                    strict=True):
                grid = (cam.height, cam.width, scan.index) if organised and hasattr(cam, "n_pixels") else None
                msg = pointcloud2(ts, scan.points, stamp, fid, ros1, scan.times, tfield, grid)
                writer.write(conn, int(round(stamp * 1e9)), serialize(msg, pc_type))
    gt_paths = ground_truth_paths(scenario, out, fmt)
    for i, gt_path in enumerate(gt_paths):
        write_tum(gt_path, truth if i == 0 else ground_truth(scenario, robot=i))
    return {"topics": topics, "frame_ids": frame_ids, "true_poses": true_poses, "written_poses": written,
            "ground_truth": gt_paths[0], "ground_truths": dict(zip(scenario.robot_names, gt_paths, strict=True)),
            "world_frame": world_frame}
