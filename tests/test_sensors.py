"""Sensor poses (extrinsics files, TF trees, floor alignment), scan integration and multi-sensor merging."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rptrack import _core
from rptrack.sensors.extrinsics import Extrinsics, ExtrinsicsError
from rptrack.sensors.floor import floor_alignment
from rptrack.sensors.integration import ScanIntegrator
from rptrack.sensors.rig import SensorRig
from rptrack.sensors.transforms import TfTree, apply, make_transform, rotation_angle_deg
from rptrack.sim import corner_camera, side_camera
from rptrack.sim.bag import camera_pose, perturbation
from rptrack.sim.scene import Room


def test_tf_tree_composes_to_the_root():
    a = make_transform([1, 0, 0], Rotation.from_euler("z", 90, degrees=True).as_quat())
    b = make_transform([0, 2, 0], [0, 0, 0, 1])
    tree = TfTree([("world", "base", a[:3, 3], Rotation.from_matrix(a[:3, :3]).as_quat()),
                   ("/base", "/cam", b[:3, 3], [0, 0, 0, 1])])
    assert tree.root_of("cam") == "world"
    # cam origin: base is rotated 90 deg, so base's +y (2 m) is world -x: (1 - 2, 0, 0)
    np.testing.assert_allclose(tree.to_root("cam")[:3, 3], [-1.0, 0.0, 0.0], atol=1e-12)
    assert "cam" in tree and "world" in tree and "nowhere" not in tree
    tree.add("cam", "base", np.eye(4))
    with pytest.raises(ValueError, match="cycle"):
        tree.to_root("cam")


def test_extrinsics_round_trip_and_errors(tmp_path):
    f = tmp_path / "ext.yaml"
    f.write_text("frame: map\nsensors:\n  cam_a:\n    translation: [1, 2, 3]\n    rpy_deg: [0, 0, 90]\n"
                 "  cam_b:\n    translation: [0, 0, 1]\n    quaternion: [0, 0, 0, 2]\n")
    ext = Extrinsics.load(f)
    assert ext.frame == "map"
    np.testing.assert_allclose(ext.poses["cam_a"][:3, 3], [1, 2, 3])
    np.testing.assert_allclose(ext.poses["cam_a"][:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(ext.poses["cam_b"][:3, :3], np.eye(3), atol=1e-12)  # normalised
    out = tmp_path / "saved.yaml"
    ext.save(out)
    again = Extrinsics.load(out)
    for k in ext.poses:
        np.testing.assert_allclose(again.poses[k], ext.poses[k], atol=1e-6)
    bad = {
        "missing.yaml": None,
        "notyaml.yaml": "sensors: [\n",
        "nosensors.yaml": "frame: map\n",
        "badq.yaml": "sensors:\n  c:\n    quaternion: [0, 0, 0, 0]\n",
        "badt.yaml": "sensors:\n  c:\n    translation: [1, 2]\n    rpy_deg: [0, 0, 0]\n",
        "norot.yaml": "sensors:\n  c:\n    translation: [1, 2, 3]\n",
    }
    for name, text in bad.items():
        p = tmp_path / name
        if text is not None:
            p.write_text(text)
        with pytest.raises(ExtrinsicsError, match=name):
            Extrinsics.load(p)


def _room_cloud(camera):
    room = Room()
    return camera.capture(room.objects, np.random.default_rng(0), frame="sensor")


def test_floor_alignment_recovers_the_camera_height_and_tilt():
    cam = corner_camera((176, 144))
    pts = _room_cloud(cam)
    floor_t_sensor = floor_alignment(pts)  # no frame id: the floor is found whatever the mounting
    assert floor_t_sensor is not None
    world_t_sensor = camera_pose(cam)
    # Height of the sensor above the floor and the direction of up agree with the truth.
    assert floor_t_sensor[2, 3] == pytest.approx(world_t_sensor[2, 3], abs=0.01)
    up_in_sensor_true = world_t_sensor[:3, :3].T @ [0, 0, 1]
    up_in_sensor = floor_t_sensor[:3, :3].T @ [0, 0, 1]
    assert np.degrees(np.arccos(np.clip(up_in_sensor @ up_in_sensor_true, -1, 1))) < 0.5
    # Origin below the sensor: x, y of the sensor are zero in the floor frame.
    np.testing.assert_allclose(floor_t_sensor[:2, 3], [0, 0], atol=1e-9)
    # In the aligned frame the floor is z = 0 (its points scatter about it by the range noise).
    world = apply(floor_t_sensor, pts)
    assert abs(np.median(world[np.abs(world[:, 2]) < 0.08, 2])) < 0.005


def test_integration_window_overlaps_and_stamps_at_the_measurement_time():
    integ = ScanIntegrator(0.2)
    pts = [np.full((10, 3), i, np.float32) for i in range(5)]
    out = []
    for i, p in enumerate(pts):
        t = 0.1 * i
        times = t + np.linspace(0, 0.1, 10, endpoint=False)  # each message covers the next 0.1 s
        out.append(integ.push(p, t, times))
    merged, stamp = out[3]
    assert len(merged) == 20 and set(np.unique(merged)) == {2.0, 3.0}  # messages 2 and 3: 0.2 s window
    assert stamp == pytest.approx(np.mean(np.r_[0.2 + np.linspace(0, 0.1, 10, endpoint=False),
                                                0.3 + np.linspace(0, 0.1, 10, endpoint=False)]))
    # Without per-point times: the middle of the span the messages cover (header stamps start sweeps).
    integ = ScanIntegrator(0.2)
    assert integ.push(pts[0], 0.0) is None  # held until the message period is known
    for i in range(1, 4):
        merged, stamp = integ.push(pts[i], 0.1 * i)
    assert stamp == pytest.approx(0.5 * (0.2 + 0.3 + 0.1))
    with pytest.raises(ValueError):
        ScanIntegrator(0)


def test_second_sensor_off_by_5cm_and_3deg_is_registered_within_1cm_and_half_a_degree():
    cams = [corner_camera((176, 144)), side_camera((176, 144))]
    room = Room()
    clouds = [c.capture(room.objects, np.random.default_rng(i), frame="sensor") for i, c in enumerate(cams)]
    true = [camera_pose(c) for c in cams]
    err = perturbation(0.05, 3.0, seed=1)
    rig = SensorRig(["/a", "/b"], {"/a": true[0], "/b": err @ true[1]})
    assert rig.push("/b", clouds[1], 0.0) == []
    ((merged, stamp),) = rig.push("/a", clouds[0], 0.01)
    assert len(merged) == len(clouds[0]) + len(clouds[1]) and stamp == 0.01
    (ref,) = rig.refinements
    residual = np.linalg.inv(true[1]) @ rig.poses["/b"]
    assert np.linalg.norm(residual[:3, 3]) < 0.01, ref.describe()
    assert rotation_angle_deg(residual) < 0.5, ref.describe()
    assert ref.fitness > 0.5 and ref.converged
    # The main message waits for the other sensor's, whichever comes first.
    assert rig.push("/a", clouds[0], 0.5) == []
    ((merged, stamp),) = rig.push("/b", clouds[1], 0.52)
    assert len(merged) == len(clouds[0]) + len(clouds[1]) and stamp == 0.5
    # Messages further apart than the tolerance are not merged: the main one goes out alone once the
    # recording is past its window, or at the end.
    assert rig.push("/a", clouds[0], 2.0) == []
    ((merged, _),) = rig.push("/b", clouds[1], 2.3)
    assert len(merged) == len(clouds[0])
    assert rig.push("/a", clouds[0], 3.0) == []
    ((merged, stamp),) = rig.flush()
    assert len(merged) == len(clouds[0]) and stamp == 3.0


def test_register_binding_refuses_bad_arguments():
    pts = np.random.default_rng(0).uniform(0, 1, (100, 3)).astype(np.float32)
    with pytest.raises(ValueError, match="4x4"):
        _core.register(pts, pts, np.eye(3))
    with pytest.raises(ValueError, match="method"):
        _core.register(pts, pts, np.eye(4), method="ndt")
    assert _core.register(pts[:2], pts[:2], np.eye(4)) is None
