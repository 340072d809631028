"""Scene simulator: ToF-camera and LiDAR frames of robots and drones in a lab, with exact ground truth.

Used by the tests and the demo to produce recordings whose truth is known: ray-cast primitives
(:mod:`.shapes`), a room with furniture and a door (:mod:`.scene`), a pinhole ToF camera with range noise,
dropouts and mixed pixels (:mod:`.camera`), a rosette and a spinning LiDAR with per-point times
(:mod:`.lidar`), robots made of parts -- humanoid, quadrotors (:mod:`.robots`), ground paths and 3-D
flights including replayed motion capture (:mod:`.paths`), a walking person and a moved chair
(:mod:`.distractors`), scenarios played into recordings (:mod:`.recording`) and a library of ready-made
scenarios (:mod:`.scenarios`).
"""

from rptrack.sim.camera import Hits, Scan, ToFCamera, look_at_rotation
from rptrack.sim.distractors import MovedObject, WalkingPerson, chair_parts, person_path
from rptrack.sim.flights import (
    Path3D,
    flight_path,
    load_mocap_csv,
    mocap_flight_path,
    mocap_flights,
    random_flight_path,
)
from rptrack.sim.lidar import RosetteLidar, ScanningLidar, SpinningLidar, lidar_rotation
from rptrack.sim.paths import (
    Path,
    PathBuilder,
    circle_path,
    curve_path,
    forward_backward_path,
    leave_reenter_path,
    left_right_path,
    random_path,
    slalom_path,
    square_path,
    static_path,
    stop_and_go_path,
    waypoint_path,
)
from rptrack.sim.primitives import Capsule, Compound, Frustum, Sphere
from rptrack.sim.raycasting import nearest_hits
from rptrack.sim.recording import (
    Recording,
    Scenario,
    SimFrame,
    box_robot_scenario,
    corner_camera,
    ground_truth,
    iter_frames,
    iter_scans,
    side_camera,
    simulate,
    turtlebot_scenario,
)
from rptrack.sim.robots import ROBOTS, PartsRobot, make_robot, pepper, tello, x500
from rptrack.sim.scenarios import SCENARIOS, describe, make_scenario
from rptrack.sim.scene import Actor, Door, Furniture, Robot, Room, Scene
from rptrack.sim.shapes import Box, Cylinder, Plane, Shape

__all__ = [
    "Actor",
    "Box",
    "Capsule",
    "Compound",
    "Cylinder",
    "Door",
    "Frustum",
    "Furniture",
    "Hits",
    "MovedObject",
    "PartsRobot",
    "Path",
    "Path3D",
    "PathBuilder",
    "Plane",
    "ROBOTS",
    "Recording",
    "Robot",
    "Room",
    "RosetteLidar",
    "SCENARIOS",
    "Scan",
    "ScanningLidar",
    "Scenario",
    "Scene",
    "Shape",
    "SimFrame",
    "Sphere",
    "SpinningLidar",
    "ToFCamera",
    "WalkingPerson",
    "box_robot_scenario",
    "chair_parts",
    "circle_path",
    "corner_camera",
    "curve_path",
    "describe",
    "flight_path",
    "forward_backward_path",
    "ground_truth",
    "iter_frames",
    "iter_scans",
    "leave_reenter_path",
    "left_right_path",
    "lidar_rotation",
    "load_mocap_csv",
    "look_at_rotation",
    "make_robot",
    "make_scenario",
    "mocap_flight_path",
    "mocap_flights",
    "nearest_hits",
    "pepper",
    "person_path",
    "random_flight_path",
    "random_path",
    "side_camera",
    "simulate",
    "slalom_path",
    "square_path",
    "static_path",
    "stop_and_go_path",
    "tello",
    "turtlebot_scenario",
    "waypoint_path",
    "x500",
]
