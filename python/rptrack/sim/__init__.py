"""Scene simulator: ToF-camera frames of robots driving in a lab, with exact ground truth.

Used by the tests and the demo to produce recordings whose truth is known: ray-cast primitives
(:mod:`.shapes`), a room with furniture and a door (:mod:`.scene`), a pinhole ToF camera with range noise
and dropouts (:mod:`.camera`), robot paths (:mod:`.paths`) and scenarios played into recordings
(:mod:`.recording`).
"""

from rptrack.sim.camera import Hits, ToFCamera, look_at_rotation
from rptrack.sim.paths import (
    Path,
    PathBuilder,
    circle_path,
    leave_reenter_path,
    square_path,
    static_path,
    stop_and_go_path,
    waypoint_path,
)
from rptrack.sim.recording import (
    Recording,
    Scenario,
    SimFrame,
    box_robot_scenario,
    corner_camera,
    ground_truth,
    iter_frames,
    side_camera,
    simulate,
    turtlebot_scenario,
)
from rptrack.sim.scene import Actor, Door, Furniture, Robot, Room, Scene
from rptrack.sim.shapes import Box, Cylinder, Plane, Shape, nearest_hits

__all__ = [
    "Actor",
    "Box",
    "Cylinder",
    "Door",
    "Furniture",
    "Hits",
    "Path",
    "PathBuilder",
    "Plane",
    "Recording",
    "Robot",
    "Room",
    "Scenario",
    "Scene",
    "Shape",
    "SimFrame",
    "ToFCamera",
    "box_robot_scenario",
    "circle_path",
    "corner_camera",
    "ground_truth",
    "iter_frames",
    "leave_reenter_path",
    "look_at_rotation",
    "nearest_hits",
    "side_camera",
    "simulate",
    "square_path",
    "static_path",
    "stop_and_go_path",
    "turtlebot_scenario",
    "waypoint_path",
]
