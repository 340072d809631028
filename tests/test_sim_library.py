"""The simulator library: sensors (ToF with mixed pixels, rosette and spinning LiDARs), robots made of parts,
3-D and real flights, distractors and the scenario library must each do what they claim."""

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rptrack.sim import (
    SCENARIOS,
    Actor,
    Box,
    Capsule,
    Compound,
    Cylinder,
    Frustum,
    MovedObject,
    Path3D,
    Room,
    RosetteLidar,
    Scenario,
    Sphere,
    SpinningLidar,
    ToFCamera,
    WalkingPerson,
    describe,
    flight_path,
    forward_backward_path,
    ground_truth,
    iter_frames,
    iter_scans,
    load_mocap_csv,
    make_scenario,
    mocap_flight_path,
    mocap_flights,
    pepper,
    person_path,
    random_flight_path,
    random_path,
    simulate,
    slalom_path,
    tello,
    x500,
)
from rptrack.sim.flights import default_realdata_root
from rptrack.sim.paths import wrap_angle
from rptrack.sim.scenarios import FLIGHT_AREA, flight_room

REALDATA = default_realdata_root()
HAVE_MOCAP = bool(mocap_flights(REALDATA))
needs_mocap = pytest.mark.skipif(not HAVE_MOCAP, reason="../shared/realdata/tiers_mocap_gt is not here")


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def first_frames(scenario, n):
    frames = []
    for frame in iter_frames(scenario, info=True):
        frames.append(frame)
        if len(frames) == n:
            break
    return frames


# --- primitives -------------------------------------------------------------------------------------------


def test_sphere_frustum_capsule_distances():
    sphere = Sphere((3, 0, 0), 1.0)
    t = sphere.intersect((0, 0, 0), unit([[1, 0, 0], [0, 1, 0], [1, 0.3, 0]]))
    assert t[0] == pytest.approx(2.0) and np.isinf(t[1])
    assert t[2] == pytest.approx(3 * np.cos(np.arctan(0.3)) - np.sqrt(1 - (3 * np.sin(np.arctan(0.3))) ** 2))
    assert sphere.intersect((3, 0, 0), unit([[0, 0, 1]]))[0] == pytest.approx(1.0)  # from inside

    cone = Frustum((0, 0, 0.5), r_bottom=1.0, r_top=0.5, height=1.0)
    origins = np.array([[5, 0, 0.25], [0, 0, 5], [0.75, 0, 5], [0, 0, -5], [0.9, 0, 5]])
    t = cone.intersect(origins, unit([[-1, 0, 0], [0, 0, -1], [0, 0, -1], [0, 0, 1], [0, 0, -1]]))
    assert t[0] == pytest.approx(5 - 0.875)  # radius 0.875 at a quarter of the height
    assert t[1] == pytest.approx(4.0)  # top cap
    assert t[2] == pytest.approx(4.5)  # beside the top cap, onto the slanted side where r = 0.75
    assert t[3] == pytest.approx(5.0)  # bottom cap
    assert t[4] == pytest.approx(5 - 0.2)  # r = 0.9 at 0.2 m above the base

    capsule = Capsule((0, 0, 0), (0, 0, 1), 0.2)
    origins = np.array([[5, 0, 0.5], [0, 0, 5], [5, 0, 1.1], [5, 0, 1.3]])
    t = capsule.intersect(origins, unit([[-1, 0, 0], [0, 0, -1], [-1, 0, 0], [-1, 0, 0]]))
    assert t[0] == pytest.approx(4.8) and t[1] == pytest.approx(3.8)
    assert t[2] == pytest.approx(5 - np.sqrt(0.2**2 - 0.1**2))  # the round end
    assert np.isinf(t[3])


SHAPES = [
    Sphere((0.2, -0.1, 0.4), 0.3),
    Frustum((0.0, 0.1, 0.5), 0.4, 0.15, 0.8),
    Frustum((0.0, 0.0, 0.5), 0.3, 0.0, 0.6),  # a cone
    Capsule((-0.3, 0.0, 0.2), (0.4, 0.2, 0.9), 0.12),
    Compound((Box((0, 0, 0.3), (0.4, 0.2, 0.1), 0.5), Cylinder((0.3, 0, 0.35), 0.1, 0.3),
              Capsule((0, 0, 0.3), (-0.4, 0.3, 0.6), 0.05))),
]


@settings(max_examples=150, deadline=None)
@given(which=st.integers(0, len(SHAPES) - 1),
       direction=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1),
       jitter=st.tuples(*[st.floats(-0.05, 0.05)] * 3))
def test_hits_enter_the_solid(which, direction, jitter):
    """A ray from outside aimed near a solid's centre: just before the hit it is outside, just after inside."""
    shape = SHAPES[which]
    lo, hi = shape.aabb()
    center = (lo + hi) / 2 + np.asarray(jitter)
    d = unit(direction)
    origin = center - 5 * d
    t = shape.intersect(origin, d[None])[0]
    if not shape.contains(center[None])[0]:
        return  # the jittered aim may pass beside a thin part
    assert t < 5
    p = origin + t * d
    assert not shape.contains((p - 1e-6 * d)[None])[0]
    assert shape.contains((p + 1e-6 * d)[None])[0]


def test_placed_moves_and_yaws_every_primitive():
    for shape in SHAPES:
        moved = shape.placed(1.0, 2.0, 0.5, np.pi / 2)
        pts = np.random.default_rng(0).uniform(-0.6, 1.0, (2000, 3))
        c, s = 0.0, 1.0
        world = pts @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + (1.0, 2.0, 0.5)
        assert np.array_equal(shape.contains(pts), moved.contains(world))


# --- ToF camera: mixed pixels -----------------------------------------------------------------------------


def edge_scene(mixed):
    wall = Box.from_bounds((4, -5, -5), (4.1, 5, 5))
    block = Box.from_bounds((2, -0.4, -0.4), (2.2, 0.4, 0.4))
    cam = ToFCamera.looking_at((0, 0, 0), (1, 0, 0), width=120, height=100, noise_rel=0, noise_abs=0,
                               mixed_pixels=mixed)
    return cam, [wall, block]


def test_mixed_pixels_return_ranges_between_the_two_surfaces():
    counts = {}
    for mixed in (0.0, 0.5, 1.0):
        cam, objects = edge_scene(mixed)
        pts = cam.capture(objects, rng=1).astype(np.float64)
        x = pts[:, 0]
        between = (x > 2.0 + 1e-4) & (x < 4.0 - 1e-4)
        counts[mixed] = int(between.sum())
        if mixed:
            # Mixed points lie on rays through the block's outline, between its face and the wall.
            y, z = pts[between, 1] / x[between], pts[between, 2] / x[between]
            near_edge = np.minimum(np.abs(np.abs(y) - 0.2), np.abs(np.abs(z) - 0.2)) < 0.03
            assert near_edge.all()
    assert counts[0.0] == 0
    assert counts[1.0] > 100
    assert counts[0.5] == pytest.approx(counts[1.0] / 2, rel=0.25)


def test_tof_times_are_zero_and_rate_is_kept():
    cam, objects = edge_scene(0.0)
    pts, ids, times = cam.capture(objects, rng=0, return_ids=True, return_times=True)
    assert len(pts) == len(ids) == len(times) and not np.any(times)
    assert cam.rate_hz == 5.0


# --- rosette LiDAR ----------------------------------------------------------------------------------------


def coverage(sensor, duration, cell_deg=1.0):
    """Fraction of field-of-view cells hit by the rays of ``duration`` seconds of messages from t = 0."""
    n_msgs = int(round(duration * sensor.rate_hz))
    dirs = np.concatenate([sensor.pattern(k / sensor.rate_hz)[0] for k in range(n_msgs)])
    az = np.degrees(np.arctan2(dirs[:, 1], dirs[:, 0]))
    el = np.degrees(np.arcsin(dirs[:, 2]))
    ha, hv = sensor.hfov_deg / 2, sensor.vfov_deg / 2
    ca = np.arange(-ha, ha, cell_deg) + cell_deg / 2
    ce = np.arange(-hv, hv, cell_deg) + cell_deg / 2
    grid_a, grid_e = np.meshgrid(ca, ce, indexing="ij")
    inside = (grid_a / ha) ** 2 + (grid_e / hv) ** 2 <= 1
    hit = np.zeros(inside.shape, dtype=bool)
    hit[((az + ha) // cell_deg).astype(int).clip(0, len(ca) - 1),
        ((el + hv) // cell_deg).astype(int).clip(0, len(ce) - 1)] = True
    return (hit & inside).sum() / inside.sum(), az, el


def test_rosette_coverage_grows_with_integration_and_stays_in_the_fov():
    avia = RosetteLidar()
    fractions = []
    for duration in (0.1, 0.2, 0.5, 1.0):
        frac, az, el = coverage(avia, duration)
        fractions.append(frac)
        assert np.all((az / 35.2) ** 2 + (el / 38.6) ** 2 <= 1 + 1e-9)
    assert np.all(np.diff(fractions) > 0.02), fractions
    assert fractions[0] < 0.6 and fractions[-1] > 0.95
    # It spans the whole stated field of view.
    _, az, el = coverage(avia, 0.2)
    assert az.max() == pytest.approx(35.2, abs=0.2) and az.min() == pytest.approx(-35.2, abs=0.2)
    assert el.max() == pytest.approx(38.6, abs=0.2) and el.min() == pytest.approx(-38.6, abs=0.2)


def test_rosette_pattern_continues_across_messages():
    avia = RosetteLidar()
    assert avia.points_per_message == 24_000 and avia.rate_hz == 10.0
    d0, t0 = avia.pattern(0.0)
    d1, t1 = avia.pattern(0.1)
    assert np.array_equal(t0, t1)  # times are relative to each message
    assert not np.allclose(d0, d1)  # the pattern does not restart
    az, el = avia.deflection(0.1 + t1)
    assert np.allclose(d1[:, 1] / d1[:, 0], np.tan(az)) and np.allclose(d1[:, 2], np.sin(el))
    # The step from the last ray of one message to the first of the next is an ordinary step.
    step = np.linalg.norm(np.diff(d0, axis=0), axis=1)
    seam = np.linalg.norm(d1[0] - d0[-1])
    assert seam <= step.max() + 1e-12


@pytest.mark.parametrize("sensor", [
    RosetteLidar.avia((0, 0, 0), (1, 0, 0)),
    SpinningLidar.upright((0, 0, 0)),
])
def test_point_times_are_monotone_and_inside_the_message(sensor):
    enclosure = [Sphere((0, 0, 0), 8.0)]  # every ray returns, from inside
    for t in (0.0, 0.1, 12.3):
        pts, times = sensor.capture(enclosure, np.random.default_rng(0), return_times=True, t=t)
        assert len(pts) == sensor.n_rays
        assert np.all(np.diff(times) >= 0)
        assert times.min() >= 0 and times.max() < 1 / sensor.rate_hz
        assert times.max() > 0.95 / sensor.rate_hz  # the message spans its whole period
        assert np.allclose(np.linalg.norm(pts, axis=1), 8.0, atol=0.1)
    assert np.array_equal(sensor.point_times(0.0), sensor.point_times(5.0))


def test_rosette_sees_a_room_and_recasts_the_room_per_message():
    room = Room(size=(8, 6, 3.5))
    avia = RosetteLidar.avia((0.3, 3.0, 1.5), (4.0, 3.0, 1.0), noise_abs=0.0)
    base = avia.cast(room.objects)
    later = avia.capture([], 0, base=base, t=0.7)
    fresh = avia.capture(room.objects, 0, t=0.7)
    assert np.array_equal(later, fresh)  # the static cast of t = 0 is recast for t = 0.7
    assert len(fresh) == 24_000
    lo, hi = fresh.min(axis=0), fresh.max(axis=0)
    assert np.all(lo > -0.11) and np.all(hi < np.array([8.11, 6.11, 3.61]))
    sensor = avia.capture(room.objects, 0, t=0.7, frame="sensor")
    assert np.allclose(avia.to_sensor(fresh), sensor, atol=1e-4)
    assert np.all(sensor[:, 0] > 0)  # x forward


# --- spinning LiDAR ---------------------------------------------------------------------------------------


def test_spinning_lidar_has_32_rings_at_the_stated_elevations():
    lidar = SpinningLidar.upright((1.0, 2.0, 0.5), yaw=0.3, noise_abs=0.0)
    scan = lidar.scan([Sphere((1.0, 2.0, 0.5), 10.0)], rng=0, frame="sensor")
    p = scan.points.astype(np.float64)
    el = np.degrees(np.arcsin(p[:, 2] / np.linalg.norm(p, axis=1)))
    rings = np.unique(np.round(el, 2))
    assert len(rings) == 32
    assert np.allclose(rings, np.linspace(-16.6, 16.6, 32), atol=0.01)
    assert np.allclose(el, np.linspace(-16.6, 16.6, 32)[lidar.ring_of(scan.index)], atol=1e-3)
    assert len(p) == 32 * 1024
    az = np.arctan2(p[:, 1], p[:, 0])
    assert len(np.unique(np.round(az, 4))) == 1024
    # Column by column, clockwise seen from above, time rising with the column.
    cols = lidar.column_of(scan.index)
    assert np.all(np.diff(cols) >= 0)
    assert np.allclose(scan.times, cols / (1024 * 10.0))
    turn = np.unwrap(az[::32])
    assert np.all(np.diff(turn) < 0)


def test_lidar_sees_the_scene_move_during_a_message():
    """With motion slices, a fast object is posed at each ray's time; without, at the message start."""
    class Sled:
        def shape_at(self, t):
            return Box((3.0, -1.0 + 5.0 * t, 0.0), (0.3, 0.3, 0.6))

    def robot_times_and_y(slices):
        lidar = RosetteLidar.avia((0, 0, 0), (1, 0, 0), noise_abs=0.0, motion_slices=slices)

        def scene(t):
            return [Sled().shape_at(t)]

        pts, times = lidar.capture(scene, 0, return_times=True, t=0.0)
        return times, pts[:, 1]

    times, y = robot_times_and_y(1)
    assert len(y) > 100 and np.ptp(y) < 0.31  # one pose
    times, y = robot_times_and_y(16)
    assert np.ptp(y) > 0.6  # smeared along the 0.5 m it moves in a message
    assert np.corrcoef(times, y)[0, 1] > 0.7  # the 0.3 m width blurs what the 0.5 m of motion shows
    assert np.all(np.abs(y - (-1.0 + 5.0 * times)) < 0.15 + 5.0 * 0.1 / 16 / 2 + 1e-3)


# --- robots -----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("make,dims", [(pepper, (0.425, 0.48, 1.21)), (tello, (0.18, 0.17, 0.04)),
                                       (x500, (0.5, 0.5, 0.3))])
def test_robot_hits_land_on_its_surface_and_truth_is_its_geometric_centre(make, dims):
    robot = make()
    assert robot.model.dims == pytest.approx(dims)
    assert robot.extents == pytest.approx(dims, abs=1e-9)  # the solid fills the datasheet box
    flying = robot.flying
    path = Path3D([0, 10], [(1.5, 2.0, 0.8), (2.5, 2.5, 1.2)], yaw=[0.3, 1.2]) if flying else \
        random_path(seed=1)
    reach = 4 * max(dims)
    actor = Actor(robot, path)
    truth = Scenario(robot=robot, path=path, duration=10, rate_hz=1).scene()  # the scene builds
    assert truth.actors[0].robot is robot
    for t in (0.0, 4.3, 9.0):
        pose = actor.pose(t)
        ref = path.position(t)
        assert pose[2] == pytest.approx(ref[2] + robot.height / 2)
        solid = actor.shape_at(t)
        lo, hi = solid.aabb()
        # Taken back into the body frame, the solid's bounds are centred on the truth and are the datasheet box.
        body_lo, body_hi = solid.placed(-pose[0], -pose[1], -pose[2], 0.0).placed(0, 0, 0, -pose[3]).aabb()
        assert np.allclose((body_lo + body_hi) / 2, 0.0, atol=1e-9)
        assert np.allclose(body_hi - body_lo, dims, atol=1e-9)
        assert lo[2] == pytest.approx(ref[2], abs=1e-9)  # its lowest point is the path's height
        for view in ([-0.6, -0.5, 0.6], [0.8, 0.6, 0.05], [0.001, 0.0, 1.0]):
            eye = pose[:3] + reach * unit(view)
            cam = ToFCamera.looking_at(eye, pose[:3], width=160, height=120, hfov_deg=40, vfov_deg=30,
                                       noise_rel=0, noise_abs=0, min_range=0.01)
            pts, ids = cam.capture([solid], rng=0, return_ids=True)
            pts = pts.astype(np.float64)
            assert len(pts) > 30
            d = unit(pts - cam.origin)
            assert not solid.contains(pts - 1e-4 * d).any()
            assert solid.contains(pts + 1e-4 * d).mean() > 0.97  # float32 points on thin props may sit a hair out
            assert np.all(pts >= lo - 1e-4) and np.all(pts <= hi + 1e-4)


def test_humanoid_is_tapered_not_a_box():
    body = pepper().body()
    lo, hi = body.aabb()
    z = np.linspace(lo[2] + 0.01, hi[2] - 0.01, 60)
    widths = []
    for zi in z:
        grid = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 80), np.linspace(lo[1], hi[1], 80), [zi]), -1)
        inside = body.contains(grid.reshape(-1, 3))
        widths.append(inside.mean())
    widths = np.array(widths)
    assert widths.max() > 0.5 and widths.min() < 0.1  # wide base, thin neck
    assert widths[z > hi[2] - 0.1].max() < widths[z < lo[2] + 0.1].max() / 2  # head much narrower than base


# --- paths ------------------------------------------------------------------------------------------------


def test_new_ground_paths():
    fb = forward_backward_path(center=(1.7, 1.7), length=1.4, heading=np.pi / 4, reverse=True)
    t = np.linspace(0, fb.total_time, 3000)
    xy = fb(t)
    v = np.gradient(xy[:, :2], t, axis=0)
    moving = np.linalg.norm(v, axis=1) > 0.2
    forward = np.cos(xy[:, 2]) * v[:, 0] + np.sin(xy[:, 2]) * v[:, 1]
    assert np.any(forward[moving] > 0.2) and np.any(forward[moving] < -0.2)  # drives forwards and backs up
    assert np.allclose(wrap_angle(xy[moving, 2] - np.pi / 4), 0, atol=1e-9)  # never turns round
    assert np.allclose(fb.position(t)[:, 2], 0)

    sl = slalom_path(start=(1.0, 1.7), end=(2.6, 1.7), amplitude=0.3, cones=4)
    t = np.linspace(sl.initial_wait, sl.total_time, 4000)
    p = sl(t)
    assert np.ptp(p[:, 1]) == pytest.approx(0.6, abs=0.02)
    crossings = np.sum(np.diff(np.sign(p[:, 1] - 1.7)) != 0)
    assert 6 <= crossings <= 10  # three crossings between four cones, out and back
    speed = np.linalg.norm(np.gradient(p[:, :2], t, axis=0), axis=1)
    assert np.max(speed) == pytest.approx(0.25, rel=0.02)

    area = ((1.1, 1.1), (2.5, 2.5))
    a, b, c = random_path(area, seed=5), random_path(area, seed=5), random_path(area, seed=6)
    t = np.linspace(0, 60, 3000)
    assert np.array_equal(a(t), b(t)) and not np.allclose(a(t), c(t))
    pa = a(t)
    assert np.all(pa[:, :2] >= 1.1 - 1e-9) and np.all(pa[:, :2] <= 2.5 + 1e-9)
    assert np.ptp(pa[:, 0]) > 0.5 and np.ptp(pa[:, 1]) > 0.5
    assert a.distance(a.initial_wait + a.period) == pytest.approx(a.length)
    part = a.initial_wait + 0.4 * a.period
    assert a.distance(part + 2 * a.period) == pytest.approx(2 * a.length + a.distance(part))
    travelled = a.distance(t)
    assert np.all(np.diff(travelled) >= 0) and travelled[0] == 0


def test_flights_and_their_ground_truth():
    f = flight_path([(2, 2, 0), (2, 2, 1.5), (3, 2.5, 1.5)], speed=0.5, hover=1.0, initial_wait=1.0)
    robot = tello()
    sc = Scenario(room=flight_room(), cameras=[RosetteLidar.avia((0.25, 3, 1.6), (4.5, 3, 1))], robot=robot,
                  path=f, rate_hz=10, duration=f.total_time + 1)
    gt = ground_truth(sc)
    assert gt[0, 3] == pytest.approx(robot.height / 2)  # standing on the floor
    top = gt[:, 3].max()
    assert top == pytest.approx(1.5 + robot.height / 2)
    climbing = (gt[:, 0] > 1.2) & (gt[:, 0] < 3.8)
    vz = np.gradient(gt[:, 3], gt[:, 0])
    assert np.allclose(vz[climbing], 0.5, atol=1e-6)
    assert np.allclose(f(gt[:, 0])[:, :2], gt[:, 1:3])  # the ground-path view of a flight
    rf = random_flight_path(FLIGHT_AREA, seed=2)
    q = rf.position(np.linspace(0, rf.total_time, 2000))
    assert q[0, 2] == 0 and q[-1, 2] == pytest.approx(0)  # takes off and lands
    lo, hi = np.asarray(FLIGHT_AREA)
    assert np.all(q[:, :3] >= lo - 1e-9) and np.all(q[:, :3] <= hi + 1e-9)
    speed = np.linalg.norm(rf.velocity(np.linspace(rf.initial_wait, rf.total_time - 0.01, 500)), axis=1)
    assert np.allclose(speed, 0.6, rtol=0.02)


def test_mocap_loader_resamples_and_recentres(tmp_path):
    """A synthetic CSV in the dataset's layout: jittered duplicate stamps, a gap, an offset far away."""
    t = np.r_[np.arange(0, 5, 0.01), np.arange(7, 10, 0.01)]
    t = np.sort(np.r_[t, t[::7] + 4e-6])  # near-duplicate stamps as in the real files
    x = 30 + 2 * np.cos(0.5 * t)
    y = -20 + 4 * np.sin(0.5 * t)
    z = np.clip(t - 1, 0, 1.8) - 0.02
    lines = ["rosbagTimestamp,header,seq,stamp,secs,nsecs,frame_id,pose,position,x,y,z"]
    for ti, xi, yi, zi in zip(t, x, y, z, strict=True):
        ns = int(1_690_000_000e9 + ti * 1e9)
        lines.append(f'{ns},,1,,{ns // 10**9},{ns % 10**9},"""world""",,,{xi},{yi},{zi}')
    csv = tmp_path / "synthetic_track.csv"
    csv.write_text("\n".join(lines) + "\n")
    times, xyz = load_mocap_csv(csv)
    assert np.all(np.diff(times) > 0) and times[-1] == pytest.approx(t[-1], abs=1e-6)
    area = ((1.5, 1.5, 0.0), (5.5, 3.5, 2.5))
    path = mocap_flight_path(csv, rate_hz=10.0, work_area=area)
    assert np.allclose(np.diff(path.times), 0.1)
    q = path.position(path.times)
    assert np.all(q[:, :3] >= np.asarray(area[0]) - 1e-9) and np.all(q[:, :3] <= np.asarray(area[1]) + 1e-9)
    assert q[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # landed at the start
    assert path.meta["rotated"] and path.meta["scale"] == pytest.approx(0.5, rel=0.02)  # 4 x 8 m into 4 x 2 m
    unscaled = mocap_flight_path(csv, rate_hz=10.0, work_area=((0, 0, 0), (20, 20, 3)))
    v = np.linalg.norm(unscaled.velocity(unscaled.times[10:45])[:, :2], axis=1)
    assert np.allclose(v, np.hypot(np.sin(0.5 * (unscaled.times[10:45] + 0.05)), 2 * np.cos(0.5 * (
        unscaled.times[10:45] + 0.05))), atol=0.05)  # the real speed, when it fits unscaled


@needs_mocap
@pytest.mark.parametrize("flight", ["tello_track_1", "HolybroStdn02", "holybro_track_6"])
def test_real_mocap_flight_loads_and_stays_inside_the_room(flight):
    room = flight_room()
    path = mocap_flight_path(flight, rate_hz=10.0, work_area=FLIGHT_AREA)
    assert path.period > 20 and path.meta["source"].endswith(f"{flight}.csv")
    assert mocap_flight_path(path.meta["source"], work_area=FLIGHT_AREA).period == pytest.approx(path.period)
    q = path.position(np.linspace(0, path.total_time + 5, 3000))
    size = np.asarray(room.size)
    assert np.all(q[:, :3] >= np.asarray(FLIGHT_AREA[0]) - 1e-9)
    assert np.all(q[:, :3] <= np.asarray(FLIGHT_AREA[1]) + 1e-9)
    assert np.all(q[:, 2] + 0.3 < size[2])
    speed = np.linalg.norm(path.velocity(path.times), axis=1)
    assert 0.05 < np.median(speed[speed > 0.02]) < 2.0 and speed.max() < 5.0  # a drone, not mocap glitches
    assert np.ptp(q[:, 2]) > 0.5  # it flies


# --- distractors ------------------------------------------------------------------------------------------


def test_person_walks_at_the_set_speed_and_swings_the_legs():
    for speed in (1.2, 0.8):
        person = WalkingPerson(person_path(speed=speed))
        t = np.linspace(0, 40, 8001)
        pose = person.pose(t)
        v = np.linalg.norm(np.gradient(pose[:, :2], t, axis=0), axis=1)
        walking = person.path.moving(t) & (v > 0.1)
        assert np.median(v[walking]) == pytest.approx(speed, rel=0.01)
        assert walking.mean() > 0.5
    person = WalkingPerson(person_path())
    legs = []
    for ti in np.linspace(6.0, 8.0, 9):  # walking (it stands 2 s, then 3 s outside the door)
        body = person.shape_at(ti)
        head = [p for p in body.parts if p.name == "head"][0]
        assert np.allclose(head.center[:2], person.pose(ti)[:2])
        lo, hi = body.aabb()
        assert hi[2] == pytest.approx(1.75, abs=1e-6) and lo[2] >= -1e-9
        feet = [p.p1 for p in body.parts if p.name == "leg"]
        legs.append(np.subtract(*feet))
    spread = np.linalg.norm(np.array(legs)[:, :2], axis=1)
    assert spread.max() - spread.min() > 0.3  # the feet pass each other while walking
    still = person.shape_at(0.5)  # standing before the walk starts
    feet = [p.p1 for p in still.parts if p.name == "leg"]
    apart = np.subtract(*feet)
    heading = person.pose(0.5)[3]
    assert np.linalg.norm(apart) == pytest.approx(0.2)  # side by side, across the heading
    assert abs(apart[0] * np.cos(heading) + apart[1] * np.sin(heading)) < 1e-9


def test_chair_moves_once_at_the_given_time():
    sc = make_scenario("tof_chair_moved", duration=16.0, resolution=(176, 144), t_move=8.0, move_duration=0.0)
    chair = sc.distractors[0]
    assert isinstance(chair, MovedObject)
    chair_id = len(sc.scene().static) + 1  # the robot first, then the distractors
    centres, stamps = [], []
    for frame in iter_frames(sc, info=True):
        pts = frame.points[frame.ids == chair_id]
        assert len(pts) > 50  # in view before and after the move
        centres.append(pts.mean(axis=0))
        stamps.append(frame.stamp)
    centres, stamps = np.array(centres), np.array(stamps)
    jumps = np.linalg.norm(np.diff(centres[:, :2], axis=0), axis=1)
    moved = np.flatnonzero(jumps > 0.3)
    assert len(moved) == 1 and stamps[moved[0] + 1] == pytest.approx(8.0)
    assert np.all(np.delete(jumps, moved) < 0.1)  # still otherwise (noise and the robot passing by)
    t = np.array([0.0, 7.99, 8.0, 15.0])
    assert np.allclose(chair.pose(t[:2]), chair.start) and np.allclose(chair.pose(t[2:]), chair.end)
    slid = MovedObject.chair(t_move=5.0, move_duration=2.0)
    assert np.allclose(slid.pose(6.0)[:2], (np.add(slid.start[:2], slid.end[:2])) / 2)
    assert not slid.moving(4.99) and slid.moving(5.5) and not slid.moving(7.0)


# --- the scenario library ---------------------------------------------------------------------------------


REQUIRED = ["tof_turtlebot_square", "tof_dual_turtlebot", "tof_pepper_random", "avia_tello_flight",
            "avia_x500_flight", "spinning_turtlebot_circle", "tof_person_distractor", "tof_stop_and_go",
            "tof_chair_moved"]


def test_library_has_the_required_scenarios():
    assert set(REQUIRED) <= set(SCENARIOS)
    for name in SCENARIOS:
        line = describe(name)
        assert line and "\n" not in line and len(line) < 160
    with pytest.raises(ValueError):
        make_scenario("no_such_scenario")


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_library_scenario_builds_and_simulates_two_frames(name):
    sc = make_scenario(name, duration=1.0)
    assert sc.name == name and sc.description.startswith(describe(name))
    model = sc.robot.model
    assert np.all(model.dims > 0)
    lidar = any(isinstance(c, RosetteLidar) for c in sc.cameras)
    assert (sc.integrate is not None) == lidar
    frames = first_frames(sc, 2)
    assert len(frames) == 2 and frames[1].stamp - frames[0].stamp == pytest.approx(1 / sc.rate_hz)
    for frame in frames:
        assert frame.points.dtype == np.float32 and len(frame.points) > 1000
        assert np.all(np.isfinite(frame.points))
        assert len(frame.times) == len(frame.points) == len(frame.sensor)
        assert set(np.unique(frame.sensor)) == set(range(len(sc.cameras)))
    gt = ground_truth(sc)
    assert np.allclose(gt[:2, 1:], [f.pose for f in frames])


def test_library_robots_are_seen():
    """Over a stretch of each kind of scenario the robot is mostly visible."""
    for name, duration, frac in [("tof_pepper_random", 10.0, 0.95), ("spinning_turtlebot_circle", 5.0, 0.95),
                                 ("avia_x500_flight", 30.0, 0.6)]:
        rec = simulate(make_scenario(name, duration=duration))
        assert rec.visible.mean() >= frac, name


def test_several_sensor_kinds_in_one_scenario():
    sc = make_scenario("tof_spinning_mixed", duration=0.3, resolution=(88, 72))
    frame = first_frames(sc, 1)[0]
    tof, spin = frame.sensor == 0, frame.sensor == 1
    assert tof.sum() > 1000 and spin.sum() > 10000
    assert not np.any(frame.times[tof]) and frame.times[spin].max() > 0.09
    assert frame.robot_mask[tof].sum() > 20 and frame.robot_mask[spin].sum() > 20
    k, stamp, scans = next(iter_scans(sc, frame="sensor"))
    assert k == 0 and stamp == frame.stamp
    assert [len(s.points) for s in scans] == [tof.sum(), spin.sum()]
    assert np.allclose(sc.cameras[1].to_sensor(frame.points[spin]), scans[1].points, atol=1e-4)


@pytest.mark.parametrize("name", ["avia_tello_flight", "tof_person_distractor", "tof_pepper_random"])
def test_library_scenarios_repeat_with_their_seed(name):
    kw = {"resolution": (88, 72)} if name.startswith("tof") else {}
    a = first_frames(make_scenario(name, duration=1.0, seed=3, **kw), 3)
    b = first_frames(make_scenario(name, duration=1.0, seed=3, **kw), 3)
    c = first_frames(make_scenario(name, duration=1.0, seed=4, **kw), 3)
    for fa, fb in zip(a, b, strict=True):
        assert np.array_equal(fa.points, fb.points) and np.array_equal(fa.times, fb.times)
    assert not np.array_equal(a[0].points, c[0].points)


def test_avia_scenario_is_fast():
    """60 s of the Avia scenario are 600 messages of 24k rays; 50 of them must take well under 5 s."""
    sc = make_scenario("avia_x500_flight", duration=5.0)
    start = time.perf_counter()
    n = sum(1 for _ in iter_frames(sc))
    elapsed = time.perf_counter() - start
    assert n == 50 and elapsed < 5.0, elapsed
