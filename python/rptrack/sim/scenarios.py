"""The library of ready-made scenarios: sensors, robots, motions and distractors put together.

``make_scenario(name, duration=None, seed=0, **kw)`` builds one by name; ``SCENARIOS`` maps each name to
its factory and ``describe(name)`` gives its one-line description (the factory's first docstring line).
Every scenario carries the tracker's model of each robot it tracks (``scenario.models``, in robot order;
robot 0 is ``scenario.robot``, ``scenario.robot.model`` its model) and, for partial-scan LiDARs, the
recommended integration window (``scenario.integrate``, seconds; None otherwise). Most scenarios track one
robot; ``tof_two_robots`` tracks two (a Turtlebot and Pepper on crossing loops), each with its own ground
truth and visibility (:mod:`.recording`).

Two labs are used: the ToF lab (:class:`~rptrack.sim.scene.Room`, 6 x 5 x 2.8 m, a pico Monstar high in
its south-west corner looking across a work area around (1.7, 1.7)) and a flight lab (8 x 6 x 3.5 m, a
Livox Avia on a tripod at the west wall looking east over a 4 x 3 m flight area). Real flights come from
``../shared/realdata/tiers_mocap_gt`` (``root=`` names another folder, and ``$RPTRACK_REALDATA`` another
default; :func:`~rptrack.sim.flights.default_realdata_root`); where no flight is found the flight scenarios
fall back to a seeded random flight and say so in their description (:data:`MOCAP_ABSENT`), which
``rptrack simulate`` prints.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from rptrack.sim.camera import PICO_MONSTAR_RESOLUTION, ToFCamera
from rptrack.sim.distractors import MovedObject, WalkingPerson, person_path
from rptrack.sim.flights import (
    Path3D,
    default_realdata_root,
    flight_path,
    mocap_flight_path,
    mocap_flights,
    random_flight_path,
)
from rptrack.sim.lidar import RosetteLidar, SpinningLidar
from rptrack.sim.paths import (
    PATHS,
    TURTLEBOT_SPEED,
    Path,
    PathBuilder,
    static_path,
    waypoint_path,
)
from rptrack.sim.recording import CAMERA_HEIGHT, WORK_AREA_CENTER, Scenario
from rptrack.sim.robots import pepper, tello, x500
from rptrack.sim.scene import Actor, Door, Furniture, Robot, Room, default_furniture

TOF_MIXED_PIXELS = 0.05  # probability that a pixel on a depth edge returns a mixed range (after the
# driver's flying-pixel filter, which pmd's Royale applies by default; raw data has many more)
TOF_DROPOUT = 0.01
CART_DIMS = (0.7, 0.4, 0.3)  # a rectangular ground robot: length, width, height (m)
FLIGHT_ROOM_SIZE = (8.0, 6.0, 3.5)
FLIGHT_AREA = ((2.5, 1.5, 0.0), (6.5, 4.5, 2.5))  # x, y of the flight area and heights of the drone's bottom
AVIA_POSITION = (0.25, 3.0, 1.6)
AVIA_TARGET = (4.5, 3.0, 1.0)
AVIA_INTEGRATE = 0.2  # s: two Avia messages cover about 60 % of the field of view
TELLO_FLIGHT = "tello_track_1"
X500_FLIGHT = "HolybroStdn02"
TWO_ROBOT_RADII = (0.6, 0.45)  # m: the Turtlebot's loop and Pepper's (driven twice per Turtlebot lap)
TWO_ROBOT_SEPARATION = 0.8  # m between the loops' centres: they cross, and the robots pass 0.65 m apart
MOCAP_ABSENT = "motion-capture flight not found"  # in the description of a flight scenario that fell back


def pico_monstar(position, target, resolution=PICO_MONSTAR_RESOLUTION, name: str = "tof", rate_hz: float = 5.0,
                 mixed_pixels: float = TOF_MIXED_PIXELS, dropout: float = TOF_DROPOUT, **kwargs) -> ToFCamera:
    """A pico Monstar as the library uses it: 352 x 287 pixels, 100 x 85 degrees, 0.5 % + 5 mm range noise,
    1 % dropouts and mixed pixels at depth edges."""
    return ToFCamera.pico_monstar(position, target, resolution, name=name, rate_hz=rate_hz,
                                  mixed_pixels=mixed_pixels, dropout=dropout, **kwargs)


def tof_corner(resolution=PICO_MONSTAR_RESOLUTION, **kwargs) -> ToFCamera:
    """The ToF lab's main camera, high in the south-west corner (as :func:`~rptrack.sim.corner_camera`)."""
    return pico_monstar((0.1, 0.1, CAMERA_HEIGHT), (1.9, 1.9, 0.0), resolution, name="tof_corner", **kwargs)


def tof_side(resolution=PICO_MONSTAR_RESOLUTION, **kwargs) -> ToFCamera:
    """The ToF lab's second camera, in the north-west corner (as :func:`~rptrack.sim.side_camera`)."""
    return pico_monstar((0.1, 4.9, CAMERA_HEIGHT), (1.9, 1.6, 0.0), resolution, name="tof_side", **kwargs)


def avia(**kwargs) -> RosetteLidar:
    """The flight lab's Livox Avia on a tripod at the west wall, looking east and slightly down."""
    return RosetteLidar.avia(AVIA_POSITION, AVIA_TARGET, **kwargs)


def flight_room() -> Room:
    """The flight lab: 8 x 6 x 3.5 m, a door in the south wall, a table and a cabinet by the walls."""
    furniture = (
        Furniture("table", (1.2, 5.2), (1.2, 0.8, 0.75), 0.0, "table"),
        Furniture("cabinet", (7.6, 0.8), (0.5, 1.0, 1.9), 0.0, "box"),
    )
    return Room(FLIGHT_ROOM_SIZE, door=Door("south", 5.0), furniture=furniture)


def _ground_duration(path, duration):
    if duration is not None:
        return float(duration)
    return path.total_time + 2.0 if path.period > 0 else 10.0


def _tof_turtlebot(name: str, motion: str, duration, seed, resolution, rate_hz, n_cameras: int = 1,
                   distractors=(), room: Room | None = None, robot=None, path=None, **path_kwargs) -> Scenario:
    path = PATHS[motion](**path_kwargs) if path is None else path
    cameras = [tof_corner(resolution, rate_hz=rate_hz), tof_side(resolution, rate_hz=rate_hz)][:n_cameras]
    return Scenario(room=room or Room(), cameras=cameras, robot=robot or Robot.turtlebot(), path=path,
                    rate_hz=rate_hz, duration=_ground_duration(path, duration), seed=seed, name=name,
                    distractors=tuple(distractors), description=describe(name))


def tof_turtlebot_square(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                         **path_kwargs) -> Scenario:
    """Turtlebot 2 driving 1 m squares in the ToF lab, seen by one pico Monstar in the corner (5 Hz)."""
    return _tof_turtlebot("tof_turtlebot_square", "square", duration, seed, resolution, rate_hz, **path_kwargs)


def tof_dual_turtlebot(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                       **path_kwargs) -> Scenario:
    """Turtlebot 2 driving 1 m squares, seen by two pico Monstars (south-west and north-west corners)."""
    return _tof_turtlebot("tof_dual_turtlebot", "square", duration, seed, resolution, rate_hz, n_cameras=2,
                          **path_kwargs)


def tof_pepper_random(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                      path_seed: int | None = None, **path_kwargs) -> Scenario:
    """A Pepper-like humanoid (1.21 m) on a smooth random loop through the ToF lab's work area."""
    path = PATHS["random"](seed=seed if path_seed is None else path_seed, **path_kwargs)
    return _tof_turtlebot("tof_pepper_random", "random", duration, seed, resolution, rate_hz, robot=pepper(),
                          path=path)


def tof_stop_and_go(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                    **path_kwargs) -> Scenario:
    """Turtlebot 2 on a square with a 12 s stop, long enough to fade into a background model (ToF lab)."""
    return _tof_turtlebot("tof_stop_and_go", "stop_and_go", duration, seed, resolution, rate_hz, **path_kwargs)


def tof_leave_reenter(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                      **path_kwargs) -> Scenario:
    """Turtlebot 2 leaving the ToF lab through the door, staying away 8 s and coming back, repeatedly."""
    return _tof_turtlebot("tof_leave_reenter", "leave_reenter", duration, seed, resolution, rate_hz,
                          **path_kwargs)


def tof_forward_backward(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                         **path_kwargs) -> Scenario:
    """Turtlebot 2 driving 1.4 m towards the corner ToF camera and backing away, repeatedly."""
    return _tof_turtlebot("tof_forward_backward", "forward_backward", duration, seed, resolution, rate_hz,
                          **path_kwargs)


def tof_left_right(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                   **path_kwargs) -> Scenario:
    """Turtlebot 2 driving 1.4 m left and right across the corner ToF camera's view, repeatedly."""
    return _tof_turtlebot("tof_left_right", "left_right", duration, seed, resolution, rate_hz, **path_kwargs)


def tof_slalom(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
               **path_kwargs) -> Scenario:
    """Turtlebot 2 weaving a slalom past four cones and back, seen by the corner ToF camera."""
    return _tof_turtlebot("tof_slalom", "slalom", duration, seed, resolution, rate_hz, **path_kwargs)


def tof_person_distractor(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                          person_speed: float = 1.2, **path_kwargs) -> Scenario:
    """Turtlebot 2 on 1 m squares while a person walks through the ToF lab at 1.2 m/s, in and out of the door."""
    person = WalkingPerson(person_path(speed=person_speed))
    return _tof_turtlebot("tof_person_distractor", "square", duration, seed, resolution, rate_hz,
                          distractors=(person,), **path_kwargs)


def tof_chair_moved(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                    t_move: float = 10.0, move_duration: float = 1.0, **path_kwargs) -> Scenario:
    """Turtlebot 2 on 1 m squares while a chair in view is moved once, at 10 s, to another place in view."""
    room = Room(furniture=tuple(f for f in default_furniture() if f.name != "chair"))
    chair = MovedObject.chair(t_move=t_move, move_duration=move_duration)
    return _tof_turtlebot("tof_chair_moved", "square", duration, seed, resolution, rate_hz, room=room,
                          distractors=(chair,), **path_kwargs)


def circle_lap(center, radius: float, start_angle: float, ccw: bool, speed: float, initial_wait: float,
               name: str = "circle") -> Path:
    """Laps of a circle from its point at ``start_angle`` (rad about the centre), facing along the tangent;
    unlike :func:`~rptrack.sim.paths.circle_path` the start can be anywhere, which sets a robot's phase."""
    cx, cy = map(float, center)
    turn = 1.0 if ccw else -1.0
    b = PathBuilder(cx + radius * np.cos(start_angle), cy + radius * np.sin(start_angle),
                    start_angle + turn * np.pi / 2, speed)
    b.arc(cx, cy, turn * 2 * np.pi)
    return b.build(initial_wait, loop=True, name=name)


def crossing_loops(center=WORK_AREA_CENTER, separation: float = TWO_ROBOT_SEPARATION,
                   direction: float = -np.pi / 2, radii=TWO_ROBOT_RADII, speed: float = TURTLEBOT_SPEED,
                   initial_wait: float = 1.0) -> tuple[Path, Path]:
    """Two crossing circular loops that two robots drive without ever meeting: (first's path, second's).

    The first robot drives the larger loop (``radii[0]``) counter-clockwise at ``speed``; the second the
    smaller one clockwise, twice per lap of the first, its centre ``separation`` m away in ``direction``.
    The loops cross at two points, and because the second laps exactly twice as often in the opposite sense,
    the pair's relative motion repeats every lap of the first, so what holds over one lap (no collision)
    holds for any duration. With the defaults the robots pass each other three times a lap, each time
    0.65 m apart (centres; ``separation + radii[1] - radii[0]``), and are within 0.8 m about a third of the time.
    Both stand ``initial_wait`` s first, as far apart as they ever get (1.85 m). The loops' joint extent
    along ``direction`` is centred on ``center``.
    """
    big, small = (float(r) for r in radii)
    u = np.array([np.cos(direction), np.sin(direction)])
    first = np.asarray(center, dtype=np.float64) - (separation + small - big) / 2 * u
    second = first + separation * u
    small_speed = 2 * speed / big * small  # twice the first's angular rate
    return (circle_lap(first, big, direction + np.pi, True, speed, initial_wait, "crossing_loop_ccw"),
            circle_lap(second, small, direction, False, small_speed, initial_wait, "crossing_loop_cw"))


def tof_pepper_person(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                      person_speed: float = 1.2, path_seed: int | None = None, **path_kwargs) -> Scenario:
    """A Pepper-like humanoid on a random loop while a person, taller but of similar build, walks past it."""
    path = PATHS["random"](seed=seed if path_seed is None else path_seed, **path_kwargs)
    person = WalkingPerson(person_path(speed=person_speed))
    return _tof_turtlebot("tof_pepper_person", "random", duration, seed, resolution, rate_hz, robot=pepper(),
                          path=path, distractors=(person,))


def tof_cart_square(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                    **path_kwargs) -> Scenario:
    """A 0.7 x 0.4 x 0.3 m cart (a rectangular robot, whose box shows its heading) driving 1 m squares."""
    return _tof_turtlebot("tof_cart_square", "square", duration, seed, resolution, rate_hz,
                          robot=Robot.box(CART_DIMS, "cart"), **path_kwargs)


def tof_two_robots(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                   **loop_kwargs) -> Scenario:
    """A Turtlebot 2 and a Pepper-like humanoid crossing paths in the ToF lab, seen by the corner pico Monstar (5 Hz).

    Robot 0, the Turtlebot, drives a 0.6 m-radius loop counter-clockwise at 0.25 m/s; robot 1, Pepper,
    a 0.45 m-radius loop 0.8 m south of it, clockwise at 0.375 m/s (see :func:`crossing_loops`, whose
    parameters ``loop_kwargs`` set). Pepper, nearer the camera on its loop, sometimes hides the Turtlebot.
    ``duration`` defaults to one Turtlebot lap after the initial wait, plus 2 s.
    """
    turtlebot_path, pepper_path = crossing_loops(**loop_kwargs)
    return Scenario(room=Room(), cameras=[tof_corner(resolution, rate_hz=rate_hz)], robot=Robot.turtlebot(),
                    path=turtlebot_path, others=(Actor(pepper(), pepper_path),), rate_hz=rate_hz,
                    duration=_ground_duration(turtlebot_path, duration), seed=seed, name="tof_two_robots",
                    description=describe("tof_two_robots"))


def passing_lanes(center=WORK_AREA_CENTER, separation: float = 0.55, length: float = 1.4, count: int = 2,
                  speed: float = TURTLEBOT_SPEED, initial_wait: float = 1.0) -> tuple[Path, ...]:
    """``count`` straight lanes ``separation`` m apart (centre to centre), driven back and forth in
    alternating directions, all robots starting together: neighbours pass each other in the middle of their
    lanes twice a lap (going and coming back), ``separation`` m apart."""
    cx, cy = map(float, center)
    half = length / 2
    paths = []
    for k in range(count):
        y = cy + (k - (count - 1) / 2) * separation
        ends = [(cx - half, y), (cx + half, y)]
        if k % 2:
            ends.reverse()
        paths.append(waypoint_path(ends, speed=speed, initial_wait=initial_wait, name=f"lane_{k + 1}"))
    return tuple(paths)


def tof_turtlebot_pass(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                       count: int = 2, separation: float = 0.55) -> Scenario:
    """Identical Turtlebots (turtlebot_1, turtlebot_2, ...) on parallel lanes 0.55 m apart, passing each other
    head-on twice a lap, seen by the corner pico Monstar (5 Hz): only motion tells them apart."""
    paths = passing_lanes(separation=separation, count=count)
    robots = [Robot("cylinder", Robot.turtlebot().dims, f"turtlebot_{k + 1}") for k in range(count)]
    others = tuple(Actor(r, p) for r, p in zip(robots[1:], paths[1:], strict=True))
    return Scenario(room=Room(), cameras=[tof_corner(resolution, rate_hz=rate_hz)], robot=robots[0],
                    path=paths[0], others=others, rate_hz=rate_hz, duration=_ground_duration(paths[0], duration),
                    seed=seed, name="tof_turtlebot_pass", description=describe("tof_turtlebot_pass"))


def tof_three_turtlebots_pass(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION,
                              rate_hz: float = 5.0) -> Scenario:
    """Three identical Turtlebots on parallel lanes 0.55 m apart, the middle one passing both others head-on
    at once, twice a lap, seen by the corner pico Monstar (5 Hz)."""
    sc = tof_turtlebot_pass(duration, seed, resolution, rate_hz, count=3)
    return dataclasses.replace(sc, name="tof_three_turtlebots_pass", description=describe("tof_three_turtlebots_pass"))


def crossing_lanes(center=WORK_AREA_CENTER, closest: float = 0.5, length: float = 1.4,
                   speed: float = TURTLEBOT_SPEED, initial_wait: float = 1.0) -> tuple[Path, Path]:
    """Two straight lanes crossing at right angles in their middles, driven back and forth at ``speed``:
    the second robot starts ``closest * sqrt(2) / speed`` s after the first, so that each time they cross
    their centres come no closer than ``closest`` m (the relative motion is the same on every crossing)."""
    cx, cy = map(float, center)
    half = length / 2
    lag = closest * np.sqrt(2.0) / speed
    first = waypoint_path([(cx - half, cy), (cx + half, cy)], speed=speed, initial_wait=initial_wait,
                          name="cross_x")
    second = waypoint_path([(cx, cy - half), (cx, cy + half)], speed=speed, initial_wait=initial_wait + lag,
                           name="cross_y")
    return first, second


def _turtlebot_fleet(paths, name: str, duration, seed, resolution, rate_hz) -> Scenario:
    robots = [Robot("cylinder", Robot.turtlebot().dims, f"turtlebot_{k + 1}") for k in range(len(paths))]
    others = tuple(Actor(r, p) for r, p in zip(robots[1:], paths[1:], strict=True))
    return Scenario(room=Room(), cameras=[tof_corner(resolution, rate_hz=rate_hz)], robot=robots[0],
                    path=paths[0], others=others, rate_hz=rate_hz, duration=_ground_duration(paths[0], duration),
                    seed=seed, name=name, description=describe(name))


def tof_turtlebots_close_pass(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION,
                              rate_hz: float = 5.0) -> Scenario:
    """Two identical Turtlebots on lanes 0.45 m apart (10 cm between their bodies), passing head-on twice a
    lap, seen by the corner pico Monstar (5 Hz): their clusters merge at every pass."""
    return _turtlebot_fleet(passing_lanes(separation=0.45), "tof_turtlebots_close_pass", duration, seed,
                            resolution, rate_hz)


def tof_turtlebots_cross(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION,
                         rate_hz: float = 5.0) -> Scenario:
    """Two identical Turtlebots on lanes crossing at right angles, the second 2.8 s behind, so that they
    pass 0.5 m apart at every crossing (corner pico Monstar, 5 Hz)."""
    return _turtlebot_fleet(crossing_lanes(closest=0.5), "tof_turtlebots_cross", duration, seed, resolution, rate_hz)


def tof_three_turtlebots_close(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION,
                               rate_hz: float = 5.0) -> Scenario:
    """Three identical Turtlebots on lanes 0.5 m apart, the middle one passing both others head-on at once,
    twice a lap (corner pico Monstar, 5 Hz)."""
    return _turtlebot_fleet(passing_lanes(separation=0.5, count=3), "tof_three_turtlebots_close", duration, seed,
                            resolution, rate_hz)


TELLO_PAIR_HEIGHT = 1.2  # m: the drones' lowest points while they fly


def avia_tello_pair(duration=None, seed: int = 0, rate_hz: float = 10.0, closest: float = 0.4,
                    speed: float = 0.4) -> Scenario:
    """Two identical Tello-sized drones flying lines that cross at right angles at one height, the second
    behind the first so that their centres pass 0.4 m apart, back and forth, under the Livox Avia
    (10 Hz rosette, --integrate 0.2)."""
    cx, cy, z, half = 3.8, 3.0, TELLO_PAIR_HEIGHT, 0.7  # where the rosette covers the drones best
    lag = closest * np.sqrt(2.0) / speed
    first = flight_path([(cx - half, cy, z), (cx + half, cy, z)], speed=speed, hover=0.5, initial_wait=1.0, loop=True,
                        name="tello_x")
    second = flight_path([(cx, cy - half, z), (cx, cy + half, z)], speed=speed, hover=0.5, initial_wait=1.0 + lag,
                         loop=True, name="tello_y")
    drones = [tello("tello_1"), tello("tello_2")]
    return Scenario(room=flight_room(), cameras=[avia(rate_hz=rate_hz)], robot=drones[0], path=first,
                    others=(Actor(drones[1], second),), rate_hz=rate_hz,
                    duration=float(duration) if duration is not None else 2 * first.period + 2.0, seed=seed,
                    name="avia_tello_pair", integrate=AVIA_INTEGRATE,
                    description=describe("avia_tello_pair"))


def spinning_turtlebot_circle(duration=None, seed: int = 0, rate_hz: float = 10.0, **path_kwargs) -> Scenario:
    """Turtlebot 2 driving 0.6 m circles around a spinning 32-beam LiDAR on a 0.55 m stand (10 Hz, 1024 columns)."""
    path = PATHS["circle"](**path_kwargs)
    lidar = SpinningLidar.upright((3.0, 1.7, 0.55), yaw=0.0, rate_hz=rate_hz)
    return Scenario(room=Room(), cameras=[lidar], robot=Robot.turtlebot(), path=path, rate_hz=rate_hz,
                    duration=_ground_duration(path, duration), seed=seed, name="spinning_turtlebot_circle",
                    description=describe("spinning_turtlebot_circle"))


def spinning_far_turtlebot(duration=None, seed: int = 0, rate_hz: float = 10.0, **path_kwargs) -> Scenario:
    """Turtlebot 2 driving 0.5 m circles 4-6 m from a spinning 32-beam LiDAR on a 0.55 m stand: a few beams on it."""
    path = PATHS["circle"](center=(4.3, 3.3), radius=0.5, **path_kwargs)
    lidar = SpinningLidar.upright((0.6, 0.6, 0.55), yaw=0.6, rate_hz=rate_hz)
    return Scenario(room=Room(), cameras=[lidar], robot=Robot.turtlebot(), path=path, rate_hz=rate_hz,
                    duration=_ground_duration(path, duration), seed=seed, name="spinning_far_turtlebot",
                    description=describe("spinning_far_turtlebot"))


def tof_standing_start(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 5.0,
                       **path_kwargs) -> Scenario:
    """Turtlebot 2 standing in view for the first 5 s, then driving 1 m squares (corner pico Monstar, 5 Hz)."""
    return _tof_turtlebot("tof_standing_start", "square", duration, seed, resolution, rate_hz,
                          **{"initial_wait": 5.0, **path_kwargs})


def tof_never_moves(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION,
                    rate_hz: float = 5.0) -> Scenario:
    """Turtlebot 2 standing in the work area for the whole recording (corner pico Monstar, 5 Hz)."""
    path = static_path(*WORK_AREA_CENTER, 0.4)
    cameras = [tof_corner(resolution, rate_hz=rate_hz)]
    return Scenario(room=Room(), cameras=cameras, robot=Robot.turtlebot(), path=path, rate_hz=rate_hz,
                    duration=20.0 if duration is None else float(duration), seed=seed, name="tof_never_moves",
                    description=describe("tof_never_moves"))


def tof_spinning_mixed(duration=None, seed: int = 0, resolution=PICO_MONSTAR_RESOLUTION, rate_hz: float = 10.0,
                       **path_kwargs) -> Scenario:
    """Turtlebot 2 on 1 m squares seen at once by the corner ToF camera and a spinning LiDAR, both at 10 Hz."""
    path = PATHS["square"](**path_kwargs)
    cameras = [tof_corner(resolution, rate_hz=rate_hz), SpinningLidar.upright((3.2, 1.7, 0.55), rate_hz=rate_hz)]
    return Scenario(room=Room(), cameras=cameras, robot=Robot.turtlebot(), path=path, rate_hz=rate_hz,
                    duration=_ground_duration(path, duration), seed=seed, name="tof_spinning_mixed",
                    description=describe("tof_spinning_mixed"))


def _flight(name: str, robot, flight: str | None, duration, seed, rate_hz, root, min_visible: int,
            integrate: float | None, fallback_speed: float) -> Scenario:
    description = describe(name)
    path: Path3D
    if flight is not None and (root is not None or mocap_flights()) and _has_flight(flight, root):
        path = mocap_flight_path(flight, rate_hz=rate_hz, work_area=FLIGHT_AREA, root=root)
        description += f" [{path.meta['source'].rsplit('/', 1)[-1]}, scaled {path.meta['scale']:.2f}]"
    else:
        path = random_flight_path(FLIGHT_AREA, seed=seed, speed=fallback_speed)
        if flight is not None:
            where = root if root is not None else default_realdata_root()
            description += (f" [{MOCAP_ABSENT}: no {flight}.csv under {where} (tiers_mocap_gt/); flying a "
                            f"seeded random path instead]")
    if duration is None:
        duration = path.total_time + 1.0
    return Scenario(room=flight_room(), cameras=[avia(rate_hz=rate_hz)], robot=robot, path=path, rate_hz=rate_hz,
                    duration=float(duration), seed=seed, name=name, min_visible_points=min_visible,
                    integrate=integrate, description=description)


def _has_flight(flight: str, root) -> bool:
    return any(f.stem == flight for f in mocap_flights(root))


def avia_tello_flight(duration=None, seed: int = 0, rate_hz: float = 10.0, flight: str = TELLO_FLIGHT,
                      root=None) -> Scenario:
    """A Tello-sized quadrotor replaying a real motion-capture flight, seen by a Livox Avia (10 Hz rosette)."""
    return _flight("avia_tello_flight", tello(), flight, duration, seed, rate_hz, root, 20, AVIA_INTEGRATE, 0.5)


def avia_tello_flight_fast(duration=None, seed: int = 0, rate_hz: float = 10.0, flight: str = TELLO_FLIGHT,
                           root=None) -> Scenario:
    """The Tello flight tracked with --integrate 0.1 (one Avia message: a third of the field of view)."""
    return _flight("avia_tello_flight_fast", tello(), flight, duration, seed, rate_hz, root, 20, 0.1, 0.5)


def avia_tello_flight_dense(duration=None, seed: int = 0, rate_hz: float = 10.0, flight: str = TELLO_FLIGHT,
                            root=None) -> Scenario:
    """The Tello flight tracked with --integrate 0.5 (dense clouds, the drone smeared over its motion)."""
    return _flight("avia_tello_flight_dense", tello(), flight, duration, seed, rate_hz, root, 20, 0.5, 0.5)


def avia_x500_flight(duration=None, seed: int = 0, rate_hz: float = 10.0, flight: str = X500_FLIGHT,
                     root=None) -> Scenario:
    """A Holybro X500-sized quadrotor replaying a real motion-capture flight, seen by a Livox Avia (10 Hz)."""
    return _flight("avia_x500_flight", x500(), flight, duration, seed, rate_hz, root, 20, AVIA_INTEGRATE, 0.6)


def avia_random_flight(duration=None, seed: int = 0, rate_hz: float = 10.0) -> Scenario:
    """A Tello-sized quadrotor on a seeded smooth random 3-D flight, seen by a Livox Avia (no data needed)."""
    return _flight("avia_random_flight", tello(), None, duration, seed, rate_hz, None, 20, AVIA_INTEGRATE, 0.5)


SCENARIOS: dict[str, Callable[..., Scenario]] = {
    "tof_turtlebot_square": tof_turtlebot_square,
    "tof_dual_turtlebot": tof_dual_turtlebot,
    "tof_pepper_random": tof_pepper_random,
    "tof_stop_and_go": tof_stop_and_go,
    "tof_leave_reenter": tof_leave_reenter,
    "tof_forward_backward": tof_forward_backward,
    "tof_left_right": tof_left_right,
    "tof_slalom": tof_slalom,
    "tof_person_distractor": tof_person_distractor,
    "tof_chair_moved": tof_chair_moved,
    "tof_two_robots": tof_two_robots,
    "tof_turtlebot_pass": tof_turtlebot_pass,
    "tof_standing_start": tof_standing_start,
    "tof_never_moves": tof_never_moves,
    "spinning_far_turtlebot": spinning_far_turtlebot,
    "avia_tello_flight_fast": avia_tello_flight_fast,
    "avia_tello_flight_dense": avia_tello_flight_dense,
    "tof_three_turtlebots_pass": tof_three_turtlebots_pass,
    "tof_turtlebots_close_pass": tof_turtlebots_close_pass,
    "tof_turtlebots_cross": tof_turtlebots_cross,
    "tof_three_turtlebots_close": tof_three_turtlebots_close,
    "avia_tello_pair": avia_tello_pair,
    "tof_pepper_person": tof_pepper_person,
    "tof_cart_square": tof_cart_square,
    "spinning_turtlebot_circle": spinning_turtlebot_circle,
    "tof_spinning_mixed": tof_spinning_mixed,
    "avia_tello_flight": avia_tello_flight,
    "avia_x500_flight": avia_x500_flight,
    "avia_random_flight": avia_random_flight,
}


def describe(name: str) -> str:
    """The one-line description of a library scenario."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose from {sorted(SCENARIOS)}")
    return (SCENARIOS[name].__doc__ or name).strip().splitlines()[0]


def make_scenario(name: str, duration: float | None = None, seed: int = 0, **kwargs) -> Scenario:
    """Build the library scenario ``name``; ``duration`` defaults to one full lap or flight (plus a little),
    ``kwargs`` go to its factory (e.g. ``resolution`` for ToF scenarios, path parameters, ``flight``)."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose from {sorted(SCENARIOS)}")
    return SCENARIOS[name](duration=duration, seed=seed, **kwargs)
