"""The flying-pixel filter and the range gate (rptrack.pipeline.flying_pixels, rust/flying_pixels.rs): the
kernel against a slow reference of its rule, on simulated ToF frames whose true surfaces are known, through
the readers that keep an organised cloud's image grid, and on whole simulated recordings."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from rptrack import TrackerConfig, _core
from rptrack.io import RecordingWarning
from rptrack.io.frames import Frame, PixelGrid
from rptrack.pipeline.flying_pixels import RawFilter
from rptrack.sim.camera import RAW_MIXED_PIXELS, ToFCamera
from rptrack.sim.scenarios import TOF_MIXED_PIXELS, make_scenario

PARAMS = dict(max_incidence=50.0, noise_rel=0.005, noise_abs=0.005, noise_sigmas=2.0, min_support=3, passes=2)
DIRS = [(-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1)]  # d and d + 4 are opposite


def reference_grid(points, pixels, width, height, origin, max_incidence, noise_rel, noise_abs, noise_sigmas,
                   min_support, passes):
    """The rule of rust/flying_pixels.rs written out pixel by pixel (slow, float64): keep-mask."""
    p = np.asarray(points, np.float64) - np.asarray(origin, np.float64)
    r = np.linalg.norm(p, axis=1)
    u = p / r[:, None]
    image = {int(px): i for i, px in enumerate(pixels)}
    tan = np.tan(np.radians(max_incidence))

    def same(i, j):
        phi = np.linalg.norm(u[i] - u[j])
        rm = min(r[i], r[j])
        return abs(r[i] - r[j]) <= rm * phi * tan + noise_sigmas * np.sqrt(2) * (noise_rel * rm + noise_abs)

    alive = np.ones(len(p), bool)
    for _ in range(passes):
        dropped = []
        for i, px in enumerate(pixels):
            if not alive[i]:
                continue
            y, x = divmod(int(px), width)
            agree, disagree = [False] * 8, False
            for d, (dy, dx) in enumerate(DIRS):
                j = image.get((y + dy) * width + (x + dx)) if 0 <= y + dy < height and 0 <= x + dx < width else None
                if j is None or not alive[j]:
                    continue
                if same(i, j):
                    agree[d] = True
                else:
                    disagree = True
            pair = any(agree[d] and agree[d + 4] for d in range(4))
            if disagree and not pair and sum(agree) < min_support:
                dropped.append(i)
        if not dropped:
            break
        alive[dropped] = False
    return alive


def box_and_wall(rng, width=24, height=18, holes=0.05, mixed=0.4):
    """A camera at (0.3, -0.2, 0.1) looking along +z at a wall 3-4 m away and a box 1.5-2.5 m away, some
    pixels missing, some edge pixels moved along their rays to ranges in between: (points, pixels, origin)."""
    origin = np.array([0.3, -0.2, 0.1])
    step = 0.006
    far, near = rng.uniform(3, 4), rng.uniform(1.5, 2.5)
    x0, x1 = sorted(rng.integers(3, width - 3, 2))
    y0, y1 = sorted(rng.integers(3, height - 3, 2))
    ys, xs = np.divmod(np.arange(width * height), width)
    inside = (xs >= x0) & (xs <= x1) & (ys >= y0) & (ys <= y1)
    tilt = rng.uniform(-0.3, 0.3)  # the wall turned about the vertical axis
    ax, ay = (xs - width / 2) * step, (ys - height / 2) * step
    rays = np.stack([np.tan(ax), np.tan(ay), np.ones_like(ax)], axis=1)
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    depth_far = far / (1 + tilt * np.tan(ax))
    rng_far = depth_far / rays[:, 2]
    rng_near = near / rays[:, 2]
    ranges = np.where(inside, rng_near, rng_far) + rng.normal(0, 0.005 * 2 + 0.005, len(ax)) * 0.5
    edge = np.zeros(len(ax), bool)
    for dy, dx in DIRS:
        shifted = np.roll(np.roll(inside.reshape(height, width), dy, 0), dx, 1).reshape(-1)
        edge |= shifted != inside
    moved = edge & (rng.random(len(ax)) < mixed)
    ranges[moved] = rng_near[moved] + rng.random(moved.sum()) * (rng_far[moved] - rng_near[moved])
    keep = rng.random(len(ax)) >= holes
    pts = (rays * ranges[:, None])[keep] + origin
    return pts.astype(np.float32), np.flatnonzero(keep).astype(np.int64), origin


@pytest.mark.parametrize("seed", range(12))
def test_grid_kernel_is_its_rule(seed):
    rng = np.random.default_rng(seed)
    pts, pixels, origin = box_and_wall(rng)
    for params in (PARAMS, {**PARAMS, "passes": 1, "min_support": 2}, {**PARAMS, "max_incidence": 70.0}):
        keep = _core.flying_pixel_mask_grid(pts, pixels, 24, 18, tuple(origin), **params)
        want = reference_grid(pts, pixels, 24, 18, origin, **params)
        np.testing.assert_array_equal(keep, want)


def test_grid_kernel_flags_interpolated_pixels_only():
    rng = np.random.default_rng(7)
    clean, pixels, origin = box_and_wall(rng, holes=0.0, mixed=0.0)
    keep = _core.flying_pixel_mask_grid(clean, pixels, 24, 18, tuple(origin), **PARAMS)
    assert keep.all()  # a box before a wall, noise only: nothing to drop
    pts = clean.copy()
    d = pts - origin
    # Four edge pixels of the box pushed halfway to the wall along their rays.
    box = np.linalg.norm(d, axis=1) < 2.8
    edge = [i for i in np.flatnonzero(box) if not box[[i - 1, i + 1]].all()][:4]
    pts[edge] = (origin + d[edge] * 1.4).astype(np.float32)
    keep = _core.flying_pixel_mask_grid(pts, pixels, 24, 18, tuple(origin), **PARAMS)
    assert set(np.flatnonzero(~keep)) == set(edge)


def test_kernels_refuse_bad_input():
    pts = np.array([[0, 0, 1], [0, 0.01, 1]], np.float32)
    px = np.array([0, 1], np.int64)
    ok = dict(PARAMS)
    with pytest.raises(ValueError, match="points must have finite coordinates, row 1"):
        _core.flying_pixel_mask_grid(np.array([[0, 0, 1], [np.nan, 0, 1]], np.float32), px, 2, 2, (0, 0, 0), **ok)
    with pytest.raises(ValueError, match="points must have finite coordinates"):
        _core.flying_pixel_mask_rays(np.array([[0, 0, 1], [np.inf, 0, 1]], np.float32), (0, 0, 0), **ok)
    with pytest.raises(ValueError, match="origin must be finite"):
        _core.flying_pixel_mask_rays(pts, (0, np.nan, 0), **ok)
    with pytest.raises(ValueError, match=r"pixels\[1\] is 1, the pixel of point 0"):
        _core.flying_pixel_mask_grid(pts, np.array([1, 1], np.int64), 2, 2, (0, 0, 0), **ok)
    with pytest.raises(ValueError, match=r"pixels\[1\] is 4, outside the 2 x 2 image"):
        _core.flying_pixel_mask_grid(pts, np.array([0, 4], np.int64), 2, 2, (0, 0, 0), **ok)
    with pytest.raises(ValueError, match=r"pixels\[0\] is negative"):
        _core.flying_pixel_mask_grid(pts, np.array([-1, 0], np.int64), 2, 2, (0, 0, 0), **ok)
    with pytest.raises(ValueError, match="pixels has 1 entries for 2 points"):
        _core.flying_pixel_mask_grid(pts, np.array([0], np.int64), 2, 2, (0, 0, 0), **ok)
    for key, value in (("max_incidence", 90.0), ("max_incidence", float("nan")), ("noise_rel", -1.0),
                       ("noise_sigmas", 0.0), ("min_support", 9), ("passes", 0)):
        with pytest.raises(ValueError, match=key):
            _core.flying_pixel_mask_grid(pts, px, 2, 2, (0, 0, 0), **{**ok, key: value})


def test_rays_kernel_any_order_any_origin_and_like_the_grid():
    rng = np.random.default_rng(3)
    pts, pixels, origin = box_and_wall(rng, width=40, height=30, holes=0.0)
    grid = _core.flying_pixel_mask_grid(pts, pixels, 40, 30, tuple(origin), **PARAMS)
    rays = _core.flying_pixel_mask_rays(pts, tuple(origin), **PARAMS)
    assert (~grid).sum() > 5
    # The eight nearest view directions of a pinhole grid are its eight image neighbours (but at the image's
    # border, where the nearest reach one pixel further).
    ys, xs = np.divmod(pixels, 40)
    inner = (xs > 0) & (xs < 39) & (ys > 0) & (ys < 29)
    np.testing.assert_array_equal(rays[inner], grid[inner])
    order = rng.permutation(len(pts))
    np.testing.assert_array_equal(_core.flying_pixel_mask_rays(pts[order], tuple(origin), **PARAMS), rays[order])
    shift = np.array([5.0, -2.0, 1.0])
    moved = (pts.astype(np.float64) + shift).astype(np.float32)
    assert (_core.flying_pixel_mask_rays(moved, tuple(origin + shift), **PARAMS) == rays).mean() > 0.995


def simulated_frame(mixed: float, resolution=(176, 144), k=3):
    """One frame of the ToF lab's corner camera (world frame), its truth and its pixel grid."""
    sc = make_scenario("tof_turtlebot_square", duration=2.0, resolution=resolution)
    cam = sc.cameras[0].raw(mixed)
    scene = sc.scene()
    t = k / sc.rate_hz
    base = cam.cast(scene.static)
    hits = cam.cast(scene.dynamic_at(t), base)
    scan = cam.scan(scene.dynamic_at(t), np.random.default_rng(k), base=base, t=t)
    true = cam.origin + cam.rays_world[scan.index] * hits.dist[scan.index][:, None]
    return cam, scan, true, len(scene.static)


def test_simulated_raw_tof_frame():
    """Of the points a raw camera returns more than 3 noise sigmas (plus 2 cm) away from every true
    surface point, the filter drops most; of the robot's true points hardly any."""
    from scipy.spatial import cKDTree

    for mixed, least in ((RAW_MIXED_PIXELS, 0.9), (TOF_MIXED_PIXELS, 0.8)):
        cam, scan, true, robot_id = simulated_frame(mixed)
        r = np.linalg.norm(true - cam.origin, axis=1)
        off = cKDTree(true).query(scan.points)[0] > 3 * (0.005 * r + 0.005) + 0.02
        raw = RawFilter(TrackerConfig().input)
        keep = raw.mask(scan.points, cam.origin, PixelGrid(cam.height, cam.width, scan.index.astype(np.int64)))
        assert off.sum() > (100 if mixed == RAW_MIXED_PIXELS else 10)
        assert (~keep[off]).mean() >= least, (mixed, (~keep[off]).mean())
        robot = (scan.ids == robot_id) & ~off  # about 120 points, some next to interpolated ones
        assert robot.sum() > 100 and keep[robot].mean() > 0.95
        assert raw.stats.flying == (~keep).sum() and raw.stats.organised == 1 and raw.stats.points == len(keep)


def test_raw_filter_frames_gate_and_counts():
    raw = RawFilter(TrackerConfig().input)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-3, 3, (100, 3)).astype(np.float32)
    pts[:5] = [1e30, 0, 0]
    pts[5] = [0, 200.0, 0]  # beyond 100 m
    pts[6] = [0, 99.0, 0]
    times = np.arange(100.0)
    out = raw.frame(Frame(pts, 1.0, "f", "/t", times))
    assert len(out) == 94 and out.times[0] == 6.0 and out.grid is None  # unorganised: no flying-pixel test
    assert raw.stats.out_of_range == 6 and raw.stats.flying == 0 and raw.stats.unorganised == 0
    same = Frame(pts[6:], 2.0, "f", "/t")
    assert raw.frame(same) is same
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert raw.frame(Frame(pts[:6], 3.0, "f", "/t")) is None
    assert raw.stats.emptied == 1
    line = raw.stats.line(raw.config)
    assert line.startswith("raw data: ") and "beyond 100 m dropped" in line and "1 message(s) left empty" in line
    # An organised frame keeps its grid through the filter, subset like its points.
    cam, scan, _, _ = simulated_frame(RAW_MIXED_PIXELS)
    sensor = cam.to_sensor(scan.points)
    frame = Frame(sensor, 0.5, "cam", "/c", scan.times, grid=PixelGrid(cam.height, cam.width, scan.index))
    out = raw.frame(frame)
    assert 0 < len(out) < len(frame) and len(out.grid.pixels) == len(out) == len(out.times)
    kept = np.isin(scan.index, out.grid.pixels)
    np.testing.assert_array_equal(out.points, sensor[kept])
    assert "organised message(s) on their image grid" in raw.stats.line(raw.config)


def test_profiles():
    assert TrackerConfig(profile="paper").input.flying_pixels == "off"
    assert TrackerConfig().input.flying_pixels == "organised"
    assert TrackerConfig(profile="paper").input.max_range == TrackerConfig().input.max_range == 100.0
    off = RawFilter(TrackerConfig(input={"max_range": None}, profile="paper").input)
    frame = Frame(np.array([[1e30, 0, 0]], np.float32), 0.0)
    assert not off.active and off.frame(frame) is frame


def test_raw_tof_recording_is_tracked_with_the_filter(tmp_path):
    """A raw ToF recording, organised as the camera's driver publishes it, read back from an mcap bag:
    with the default profile's filter the robot is tracked in every frame at the driver-filtered accuracy;
    without it, fewer poses and several times the error."""
    from rptrack.io.tum import read_tum
    from rptrack.offline import track_recording
    from rptrack.sim import ground_truth
    from rptrack.sim.bag import write_bag

    sc = make_scenario("tof_turtlebot_square", duration=8.0, resolution=(176, 144))
    sc.cameras = [c.raw() if isinstance(c, ToFCamera) else c for c in sc.cameras]
    write_bag(sc, tmp_path / "raw", "mcap", organised=True)
    results = {}
    for name, cfg in (("filter", TrackerConfig()), ("off", TrackerConfig(input={"flying_pixels": "off"}))):
        out = tmp_path / f"{name}.tum"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RecordingWarning)
            summary = track_recording(tmp_path / "raw", [sc.robot.model], out, config=cfg, velocity=None)
        rows = read_tum(out)
        err = np.linalg.norm(rows[:, 1:4] - ground_truth(sc, rows[:, 0])[:, 1:4], axis=1)
        results[name] = (len(rows), float(np.sqrt(np.mean(err**2))), summary)
    n, rmse, summary = results["filter"]
    assert n == summary.merged_frames == 40 and rmse < 0.02, results
    assert "removed as flying pixels (40 organised message(s) on their image grid)" in summary.raw
    assert summary.raw in summary.lines()
    n_off, rmse_off, _ = results["off"]
    assert n_off < n or rmse_off > 1.8 * rmse, results


def ring_cloud(rings=16, columns=360, stagger=True, column_major=False):
    """An organised spinning-LiDAR cloud in a 6 m round room: rings 2 degrees apart, columns 1 degree apart,
    each ring's azimuths offset by up to 3 degrees (Ouster-style staggering)."""
    elev = np.radians(np.linspace(-15, 15, rings))
    az = np.radians(np.arange(columns) * 360.0 / columns)
    offset = np.radians(np.linspace(-3, 3, rings)) if stagger else np.zeros(rings)
    e, a = np.meshgrid(elev, az, indexing="ij")
    a = a + offset[:, None]
    pts = np.stack([6 * np.cos(a), 6 * np.sin(a), 6 * np.tan(e)], axis=-1).reshape(-1, 3).astype(np.float32)
    if column_major:  # stored column by column, read as a rings x columns image
        pts = pts.reshape(rings, columns, 3).transpose(1, 0, 2).reshape(-1, 3)
    return pts, PixelGrid(rings, columns, np.arange(rings * columns))


def test_only_camera_images_are_filtered_on_their_grid():
    from rptrack.pipeline.flying_pixels import camera_like

    cam, scan, _, _ = simulated_frame(RAW_MIXED_PIXELS)
    assert camera_like(scan.points, PixelGrid(cam.height, cam.width, scan.index), cam.origin)
    for stagger, column_major in ((True, False), (False, True), (False, False)):
        pts, grid = ring_cloud(stagger=stagger, column_major=column_major)
        assert not camera_like(pts, grid, (0, 0, 0)), (stagger, column_major)
        raw = RawFilter(TrackerConfig().input)
        for _ in range(3):
            assert raw.frame(Frame(pts, 0.0, "lidar", "/points", grid=grid)) is not None
        assert raw.stats.not_camera == 3 and raw.stats.flying == 0 and raw.stats.organised == 0
        assert "3 organised message(s) left alone: their grid is no camera image" in raw.stats.line(raw.config)
        everything = RawFilter(TrackerConfig(input={"flying_pixels": "all"}).input)
        everything.mask(pts, grid=grid)
        assert everything.stats.unorganised == 1  # "all": by view direction instead


def test_real_ouster_cloud_is_left_alone():
    from pathlib import Path

    from rptrack.io import open_recording

    path = Path(__file__).parents[1].parent / "shared" / "realdata" / "pointcloudset_test_mcap" / "test.mcap"
    if not path.is_file():
        pytest.skip(f"{path} is not here")
    raw = RawFilter(TrackerConfig().input)
    with open_recording(path) as rec:
        frames = list(rec)
    assert all(f.grid is not None for f in frames)
    assert [raw.frame(f) for f in frames] == frames and raw.stats.not_camera == 2 and raw.stats.flying == 0
