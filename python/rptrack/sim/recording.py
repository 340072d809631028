"""Simulated recordings: a scenario (room, cameras, robots, paths, rate) played into frames plus ground truth.

A recording is what the tracker reads from a bag (world-frame clouds with stamps) together with what no
bag has: each tracked robot's true centre and yaw at every stamp and whether it could be seen at all,
taken from the ray caster's hit ids rather than guessed from geometry. Frames are deterministic in the
seed and each frame draws from its own generator, so :func:`iter_frames` (constant memory, for long
recordings) and :func:`simulate` give identical clouds.

A scenario tracks one robot (``robot`` on ``path``: robot 0) or several (``others`` adds
:class:`~rptrack.sim.scene.Actor` s: robots 1, 2, ...). The single-robot fields of frames and recordings
(``pose``, ``robot_mask``, ``visible``, ``ground_truth``) are robot 0's, so one-robot code reads them as
before; the per-robot ones (``poses``, ``robot_masks``, ``visible_robots``, ``ground_truths``) cover all.

The sensors can be any mix of ToF cameras and scanning LiDARs (:mod:`.lidar`): each message is cast at its
scene time (a rosette pattern moves on between messages), LiDAR messages carry per-point times, and a
LiDAR with ``motion_slices > 1`` sees the scene move while it scans. A scenario may hold distractors
(a walking person, a chair that is moved; :mod:`.distractors`: actors without ground truth) besides its
robots, and the library of ready-made scenarios is :mod:`.scenarios`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from rptrack.sim.camera import ToFCamera
from rptrack.sim.paths import PATHS, Path, static_path
from rptrack.sim.scene import Actor, Robot, Room, Scene
from rptrack.types import RobotModel

CAMERA_HEIGHT = 2.5
# Robot paths of the presets lie around this floor point, 1.5-3 m (3D: 2.8-4 m) from the corner camera.
WORK_AREA_CENTER = (1.7, 1.7)


def corner_camera(resolution=(352, 287), position=(0.1, 0.1, CAMERA_HEIGHT), target=(1.9, 1.9, 0.0),
                  **kwargs) -> ToFCamera:
    """A pico Monstar high in the room's south-west corner, looking down across the work area."""
    return ToFCamera.pico_monstar(position, target, resolution, name="tof_corner", **kwargs)


def side_camera(resolution=(352, 287), position=(0.1, 4.9, CAMERA_HEIGHT), target=(1.9, 1.6, 0.0),
                **kwargs) -> ToFCamera:
    """A second pico Monstar in the north-west corner giving a side view, as the paper's second sensor."""
    return ToFCamera.pico_monstar(position, target, resolution, name="tof_side", **kwargs)


@dataclass
class Scenario:
    """Everything that determines a recording. Time 0 of the paths is the first frame at ``start_stamp``.

    ``cameras`` are the sensors (ToF cameras or LiDARs, all sampled at ``rate_hz``); ``robot`` is anything
    with ``model``, ``height`` and ``posed`` (see :mod:`.robots`) and follows ``path``: robot 0.
    ``others`` are more tracked robots, each an :class:`~rptrack.sim.scene.Actor` (robot and path), robots
    1, 2, ... with ground truth and visibility of their own; robot names must differ, as they name the
    ground-truth files and the tracker's models. ``distractors`` are extra scene actors without ground
    truth; ``integrate`` is the integration window (s) recommended to a tracker for partial-scan sensors
    (None: track every message alone); ``description`` says in one line what the scenario shows.
    """

    room: Room = field(default_factory=Room)
    cameras: list[ToFCamera] = field(default_factory=lambda: [corner_camera()])
    robot: Robot = field(default_factory=Robot.turtlebot)
    path: Path = field(default_factory=lambda: static_path(*WORK_AREA_CENTER))
    rate_hz: float = 5.0
    duration: float = 30.0
    seed: int = 0
    start_stamp: float = 0.0
    min_visible_points: int = 20  # a frame shows a robot when at least this many of its points are returned
    name: str = "scenario"
    distractors: tuple = ()
    integrate: float | None = None
    description: str = ""
    others: tuple = ()

    def __post_init__(self):
        if not self.cameras:
            raise ValueError("a scenario needs at least one camera")
        if not (self.rate_hz > 0 and self.duration >= 0):
            raise ValueError("rate_hz must be positive and duration non-negative")
        if int(self.seed) < 0:
            raise ValueError("seed must be a non-negative integer")
        self.others = tuple(self.others)
        for other in self.others:
            if not (hasattr(other, "robot") and hasattr(other, "path")):
                raise TypeError(f"others must be Actor(robot, path) objects, got {type(other).__name__}")
        names = self.robot_names
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ValueError(f"tracked robots need distinct names, {repeated} is used more than once: {names}")

    @property
    def n_frames(self) -> int:
        return int(np.floor(self.duration * self.rate_hz + 1e-9))

    @property
    def stamps(self) -> np.ndarray:
        return self.start_stamp + np.arange(self.n_frames) / self.rate_hz

    @property
    def actors(self) -> list[Actor]:
        """The tracked robots with their paths: robot 0 (``robot`` on ``path``) first, then ``others``."""
        return [Actor(self.robot, self.path), *self.others]

    @property
    def n_robots(self) -> int:
        return 1 + len(self.others)

    @property
    def robot_names(self) -> list[str]:
        """The tracked robots' names (their models' names), in robot order."""
        return [model.name for model in self.models]

    @property
    def models(self) -> list[RobotModel]:
        """The tracker's model of each tracked robot, in robot order."""
        return [actor.robot.model for actor in self.actors]

    def robot_index(self, robot: int | str) -> int:
        """The index of a tracked robot given by index or by name."""
        if isinstance(robot, str):
            names = self.robot_names
            if robot not in names:
                raise ValueError(f"no robot named {robot!r} in scenario {self.name!r}; it has {names}")
            return names.index(robot)
        index = int(robot)
        if not 0 <= index < self.n_robots:
            raise ValueError(f"robot index {robot} out of range: scenario {self.name!r} has {self.n_robots}")
        return index

    def scene(self) -> Scene:
        """The room with the tracked robots first (robot i has hit id ``len(static) + i``), then the
        distractors."""
        return Scene.from_room(self.room, [*self.actors, *self.distractors])


def ground_truth(scenario: Scenario, stamps=None, robot: int | str = 0) -> np.ndarray:
    """(T,5) stamp, x, y, z, yaw of a robot's geometric centre at ``stamps`` (default: the frames').

    ``robot`` is the tracked robot's index (0: ``scenario.robot``) or name.
    """
    stamps = scenario.stamps if stamps is None else np.asarray(stamps, dtype=np.float64)
    actor = scenario.actors[scenario.robot_index(robot)]
    pose = actor.pose(stamps - scenario.start_stamp)
    return np.column_stack([stamps, pose.reshape(-1, 4)])


@dataclass
class SimFrame:
    """One simulated frame with what the simulator knows about it.

    ``ids`` gives per point the scene object it lies on (indices into ``Scene.static + actors``);
    ``times`` is each point's measurement time after ``stamp`` (0 for ToF cameras) and ``sensor`` the
    index of the camera it came from. Per tracked robot i: ``poses[i]`` its centre and yaw,
    ``robot_masks[i]`` its points (a (n_robots, N) bool array) and ``visible_robots[i]`` whether at
    least ``min_visible_points`` of them were returned. ``pose``, ``robot_mask`` and ``visible`` are robot
    0's; frames built with only those get one-robot ``poses``, ``robot_masks`` and ``visible_robots``.
    """

    points: np.ndarray  # (N,3) float32, world frame
    stamp: float
    pose: np.ndarray  # (4,) x, y, z, yaw of robot 0's centre
    ids: np.ndarray  # (N,) int32
    robot_mask: np.ndarray  # (N,) bool, robot 0's points
    visible: bool  # robot 0 is visible
    times: np.ndarray | None = None  # (N,) float64 s after the stamp
    sensor: np.ndarray | None = None  # (N,) int16
    poses: np.ndarray | None = None  # (n_robots, 4)
    robot_masks: np.ndarray | None = None  # (n_robots, N) bool
    visible_robots: np.ndarray | None = None  # (n_robots,) bool

    def __post_init__(self):
        if self.poses is None:
            self.poses = np.asarray(self.pose, dtype=np.float64)[None].copy()
        if self.robot_masks is None:
            self.robot_masks = np.asarray(self.robot_mask, dtype=bool)[None]
        if self.visible_robots is None:
            self.visible_robots = np.array([self.visible], dtype=bool)

    @property
    def robot_points(self) -> int:
        """Robot 0's returned points."""
        return int(self.robot_mask.sum())

    @property
    def robot_counts(self) -> np.ndarray:
        """(n_robots,) returned points per tracked robot."""
        return self.robot_masks.sum(axis=1).astype(np.int64)


def iter_scans(scenario: Scenario, frame: str = "world") -> Iterator[tuple[int, float, list]]:
    """Yield ``(k, stamp, scans)`` per frame: one :class:`~rptrack.sim.camera.Scan` per camera (points in
    the world or each sensor's own frame, hit ids, per-point times, ray indices).

    The static room is cast once per camera (and recast per message only for sensors whose rays change
    with time); each frame only casts the robots and the distractors. Frame ``k`` draws its noise from
    ``default_rng([seed, k])`` for every camera in turn, so the world- and sensor-frame clouds of a frame
    are the same measurement.
    """
    scene = scenario.scene()
    bases = [camera.cast(scene.static) for camera in scenario.cameras]
    for k, stamp in enumerate(scenario.stamps):
        rng = np.random.default_rng([int(scenario.seed), k])
        tau = float(stamp - scenario.start_stamp)
        dynamic = scene.dynamic_at(tau)
        scans = []
        for camera, base in zip(scenario.cameras, bases, strict=True):
            objects = scene.dynamic_at if getattr(camera, "motion_slices", 1) > 1 else dynamic
            scans.append(camera.scan(objects, rng, base=base, frame=frame, t=tau))
        yield k, float(stamp), scans


def ground_truths(scenario: Scenario, stamps=None) -> np.ndarray:
    """(n_robots, T, 5): :func:`ground_truth` of every tracked robot, in robot order."""
    return np.stack([ground_truth(scenario, stamps, i) for i in range(scenario.n_robots)])


def iter_frames(scenario: Scenario, info: bool = False) -> Iterator:
    """Yield the frames one by one: ``(points, stamp)`` tuples, or :class:`SimFrame` with ``info``.

    The static room is cast once per camera; each frame only casts the robots, so a frame costs little
    more than drawing its noise. The clouds of several cameras are concatenated in camera order.
    """
    robot_ids = len(scenario.scene().static) + np.arange(scenario.n_robots)
    truth = ground_truths(scenario)
    for k, stamp, scans in iter_scans(scenario):
        points = scans[0].points if len(scans) == 1 else np.concatenate([s.points for s in scans])
        if not info:
            yield points, stamp
            continue
        ids = scans[0].ids if len(scans) == 1 else np.concatenate([s.ids for s in scans])
        times = np.concatenate([s.times for s in scans])
        sensor = np.concatenate([np.full(len(s.ids), i, dtype=np.int16) for i, s in enumerate(scans)])
        masks = ids[None, :] == robot_ids[:, None]
        visible = masks.sum(axis=1) >= scenario.min_visible_points
        poses = truth[:, k, 1:].copy()
        yield SimFrame(points, stamp, poses[0].copy(), ids, masks[0], bool(visible[0]), times, sensor,
                       poses=poses, robot_masks=masks, visible_robots=visible)


@dataclass
class Recording:
    """A simulated recording: frames as the tracker takes them, plus the truth about each.

    ``ground_truth`` is (T,5): stamp, x, y, z, yaw of robot 0's geometric centre (z = height / 2);
    ``visible`` says whether at least ``scenario.min_visible_points`` robot 0 points were returned;
    ``robot_points`` counts them; ``robot_masks`` marks them in each frame's cloud. The same per tracked
    robot: ``ground_truths`` (n_robots, T, 5), ``visible_robots`` (T, n_robots) and ``robot_counts``
    (T, n_robots); left out, they are filled from robot 0's fields (a one-robot recording).
    """

    frames: list[tuple[np.ndarray, float]]
    ground_truth: np.ndarray
    visible: np.ndarray
    scenario: Scenario
    robot_points: np.ndarray
    robot_masks: list[np.ndarray]
    ground_truths: np.ndarray | None = None
    visible_robots: np.ndarray | None = None
    robot_counts: np.ndarray | None = None

    def __post_init__(self):
        if self.ground_truths is None:
            self.ground_truths = np.asarray(self.ground_truth)[None]
        if self.visible_robots is None:
            self.visible_robots = np.asarray(self.visible, dtype=bool)[:, None]
        if self.robot_counts is None:
            self.robot_counts = np.asarray(self.robot_points, dtype=np.int64)[:, None]

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def stamps(self) -> np.ndarray:
        return self.ground_truth[:, 0].copy()


def simulate(scenario: Scenario) -> Recording:
    """Play a scenario into a :class:`Recording` held in memory (see :func:`iter_frames` for long ones)."""
    frames, visible, counts, masks = [], [], [], []
    for frame in iter_frames(scenario, info=True):
        frames.append((frame.points, frame.stamp))
        visible.append(frame.visible_robots)
        counts.append(frame.robot_counts)
        masks.append(frame.robot_mask)
    n = scenario.n_robots
    visible = np.array(visible, dtype=bool).reshape(-1, n)
    counts = np.array(counts, dtype=np.int64).reshape(-1, n)
    truths = ground_truths(scenario)
    return Recording(
        frames=frames,
        ground_truth=truths[0].copy(),
        visible=visible[:, 0].copy(),
        scenario=scenario,
        robot_points=counts[:, 0].copy(),
        robot_masks=masks,
        ground_truths=truths,
        visible_robots=visible,
        robot_counts=counts,
    )


def turtlebot_scenario(path: str = "square", duration: float | None = None, resolution=(176, 144),
                       seed: int = 0, rate_hz: float = 5.0, shape: str = "cylinder", n_cameras: int = 1,
                       dropout: float = 0.0, start_stamp: float = 0.0, **path_kwargs) -> Scenario:
    """A Turtlebot in the default room seen by the corner camera (plus the side camera for two).

    ``path`` is "square", "circle", "stop_and_go", "leave_reenter" or "static"; ``path_kwargs`` go to its
    constructor in :mod:`rptrack.sim.paths`. ``shape="box"`` uses the 0.36 x 0.354 x 0.354 m box robot.
    ``duration`` defaults to one full lap (or cycle) after the initial wait, plus 2 s.
    """
    if path == "static":
        motion = static_path(*path_kwargs.pop("position", WORK_AREA_CENTER), path_kwargs.pop("yaw", 0.0))
        if path_kwargs:
            raise TypeError(f"static path takes position and yaw, not {sorted(path_kwargs)}")
    elif path in PATHS:
        motion = PATHS[path](**path_kwargs)
    else:
        raise ValueError(f"unknown path {path!r}; choose from {sorted([*PATHS, 'static'])}")
    if duration is None:
        duration = motion.total_time + 2.0 if motion.period > 0 else 10.0
    robot = Robot.turtlebot() if shape == "cylinder" else Robot.box() if shape == "box" else None
    if robot is None:
        raise ValueError(f"shape must be 'cylinder' or 'box', got {shape!r}")
    makers = [corner_camera, side_camera]
    if not 1 <= n_cameras <= len(makers):
        raise ValueError(f"n_cameras must be 1 or 2, got {n_cameras}")
    cameras = [make(resolution, dropout=dropout) for make in makers[:n_cameras]]
    return Scenario(
        room=Room(),
        cameras=cameras,
        robot=robot,
        path=motion,
        rate_hz=rate_hz,
        duration=float(duration),
        seed=seed,
        start_stamp=start_stamp,
        name=f"{robot.name}_{path}",
    )


def box_robot_scenario(path: str = "square", **kwargs) -> Scenario:
    """:func:`turtlebot_scenario` with the box robot (0.36 x 0.354 x 0.354 m)."""
    return turtlebot_scenario(path, shape="box", **kwargs)
