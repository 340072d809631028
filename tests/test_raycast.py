"""The native ray caster (``rptrack._core.raycast_nearest``) against the NumPy one, primitive by primitive
and on whole simulated scenes, plus a printed (not asserted) speed comparison."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from rptrack.sim import make_scenario, raycasting
from rptrack.sim.primitives import Capsule, Compound, Frustum, Sphere
from rptrack.sim.raycasting import encode_shapes, nearest_hits
from rptrack.sim.shapes import Box, Cylinder, Plane, Shape

try:
    from rptrack import _core

    HAVE_NATIVE = hasattr(_core, "raycast_nearest") and os.environ.get("RPTRACK_NATIVE_RAYCAST", "1") != "0"
except ImportError:  # pragma: no cover - the extension is not built
    _core, HAVE_NATIVE = None, False

pytestmark = pytest.mark.skipif(not HAVE_NATIVE, reason="rptrack._core has no raycast_nearest")

PRIMITIVES = {
    "plane": [Plane(), Plane((0.0, 0.0, 1.0), (0.3, -0.2, 1.0)), Plane((0.5, 0.0, 0.0), (1.0, 0.0, 0.0))],
    "box": [Box((0.0, 0.0, 0.0), (1.0, 2.0, 0.5)), Box((0.3, -0.2, 0.1), (0.8, 0.4, 1.2), 0.7),
            Box.from_bounds((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0)), Box((0, 0, 0), (1.0, 1.0, 0.0), -2.0)],
    "cylinder": [Cylinder((0.0, 0.0, 0.0), 0.5, 1.0), Cylinder((0.2, -0.3, 0.4), 0.2, 2.0),
                 Cylinder((0, 0, 0), 0.7, 0.0)],
    "sphere": [Sphere(), Sphere((0.4, -0.1, 0.3), 0.2)],
    "frustum": [Frustum(), Frustum((0.1, 0.2, 0.0), 0.5, 0.0, 1.5), Frustum((0, 0, 0), 0.0, 0.6, 1.0),
                Frustum((0, 0, 0), 0.4, 0.4, 0.8)],
    "capsule": [Capsule(), Capsule((0.3, -0.2, 0.0), (-0.4, 0.5, 0.3), 0.25), Capsule((0, 0, 0), (0, 0, 0), 0.3)],
}


def _random_rays(rng, n: int, spread: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    origins = rng.uniform(-spread, spread, size=(n, 3))
    dirs = rng.normal(size=(n, 3))
    # Some rays along the axes and in the axis planes (exact zeros in the slab and cap divisions).
    dirs[: n // 8, rng.integers(0, 3)] = 0.0
    m = n // 4 - n // 8
    dirs[n // 8: n // 4] = np.eye(3)[rng.integers(0, 3, size=m)] * rng.choice([-1, 1], (m, 1))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    return origins, dirs


def _assert_same(shapes, origins, dirs):
    want_d, want_i = nearest_hits(shapes, origins, dirs, backend="numpy")
    got_d, got_i = nearest_hits(shapes, origins, dirs, backend="rust")
    assert got_d.dtype == np.float64 and got_i.dtype == np.int32
    assert got_d.shape == want_d.shape and got_i.shape == want_i.shape
    np.testing.assert_array_equal(np.isfinite(got_d), np.isfinite(want_d))
    np.testing.assert_array_equal(got_i, want_i)
    hit = np.isfinite(want_d)
    np.testing.assert_allclose(got_d[hit], want_d[hit], rtol=1e-6, atol=0)
    # Both evaluate the same float64 formulas in the same order: the distances agree to the bit.
    np.testing.assert_array_equal(got_d, want_d)
    return got_d, got_i


@pytest.mark.parametrize("kind", sorted(PRIMITIVES))
def test_each_primitive_matches_numpy(kind):
    rng = np.random.default_rng(sorted(PRIMITIVES).index(kind))
    for shape in PRIMITIVES[kind]:
        origins, dirs = _random_rays(rng, 4000)
        dist, _ = _assert_same([shape], origins, dirs)  # one origin per ray, some inside the solid
        assert np.isfinite(dist).any()
        _assert_same([shape], origins[0], dirs)  # one origin for all rays
        _assert_same([shape], np.array([0.0, 0.0, 3.0]), dirs)  # from outside


def test_placed_compounds_and_mixed_scene_match_numpy():
    rng = np.random.default_rng(7)
    body = Compound((Cylinder((0, 0, 0.4), 0.2, 0.8), Sphere((0, 0, 1.0), 0.15),
                     Capsule((0.2, 0, 0.6), (0.5, 0.1, 0.3), 0.05), Frustum((0, 0, 0.05), 0.25, 0.2, 0.1)), "robot")
    nested = Compound((body.placed(1.0, -0.5, 0.0, 0.4), Box((2.0, 1.0, 0.5), (0.5, 0.5, 1.0), 0.2)), "pair")
    shapes = [Plane(), Box((0.0, 3.0, 1.0), (6.0, 0.1, 2.0)), body.placed(-1.0, 0.5, 0.0, 1.1), nested,
              Sphere((0.5, 0.5, 1.5), 0.3), Capsule((-2, -2, 0), (-2, -2, 2), 0.1)]
    origins, dirs = _random_rays(rng, 20000, spread=3.0)
    origins[:, 2] = np.abs(origins[:, 2])
    _, ids = _assert_same(shapes, origins, dirs)
    assert set(np.unique(ids)) >= {-1, 0, 1, 2, 3}
    _assert_same(shapes, np.array([0.0, -2.0, 1.2]), dirs)
    # No shapes: every ray misses.
    dist, ids = nearest_hits([], origins, dirs, backend="rust")
    assert np.all(np.isinf(dist)) and np.all(ids == -1)


def test_compound_parts_share_the_compound_id():
    params, kinds, ids = encode_shapes([Plane(), Compound((Sphere(), Box(), Capsule()))])
    assert params.shape == (4, 8)
    np.testing.assert_array_equal(kinds, [0, 3, 1, 5])
    np.testing.assert_array_equal(ids, [0, 1, 1, 1])


def _sensor_setup(scenario, t):
    sc = make_scenario(scenario, duration=2.0)
    sensor = sc.cameras[0]
    dirs = sensor.rays_world if hasattr(sensor, "rays_world") else sensor._rays(t)[1]
    return sensor, sc.scene(), dirs


@pytest.mark.parametrize("scenario, t", [("tof_person_distractor", 0.7), ("tof_pepper_random", 1.3),
                                         ("avia_random_flight", 0.4)])
def test_sensor_casts_are_the_same_in_numpy_and_native(scenario, t, monkeypatch):
    sensor, scene, dirs = _sensor_setup(scenario, t)
    objects = scene.objects_at(t)
    native = sensor.cast(objects, None, t)
    static = sensor.cast(list(scene.static), None, t)
    chained = sensor.cast(scene.dynamic_at(t), static, t)
    with monkeypatch.context() as m:
        m.setattr(raycasting, "_NATIVE", False)  # NumPy, with the sensors' bounding-cone culling
        numpy_hits = sensor.cast(objects, None, t)
        brute = nearest_hits(objects, sensor.origin, dirs)
    for hits in (native, chained):
        np.testing.assert_array_equal(hits.ids, numpy_hits.ids)
        np.testing.assert_array_equal(hits.dist, numpy_hits.dist)
    np.testing.assert_array_equal(brute[0], numpy_hits.dist)
    assert len(np.unique(native.ids)) > 3


class _Odd(Shape):
    """A shape without a native form: a sphere of radius 1 about the origin, cast in NumPy."""

    def intersect(self, origins, dirs):
        return Sphere((0, 0, 0), 1.0).intersect(origins, dirs)


class _BigBox(Box):
    """A subclass may intersect differently, so it is not encoded as its base class."""


def test_shapes_without_native_form_fall_back_to_numpy():
    rng = np.random.default_rng(3)
    origins, dirs = _random_rays(rng, 500)
    for odd in (_Odd(), _BigBox(), Compound((Sphere(), _Odd()))):
        assert encode_shapes([Plane(), odd]) is None
        want = nearest_hits([Plane(), odd], origins, dirs, backend="numpy")
        got = nearest_hits([Plane(), odd], origins, dirs)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
        with pytest.raises(ValueError, match="native"):
            nearest_hits([Plane(), odd], origins, dirs, backend="rust")
    with pytest.raises(ValueError, match="backend"):
        nearest_hits([Plane()], origins, dirs, backend="gpu")


def test_bad_native_arguments_raise_value_error():
    o = np.zeros((1, 3))
    d = np.tile([[0.0, 0.0, -1.0]], (4, 1))
    params, kinds, ids = encode_shapes([Sphere(), Plane((0, 0, -1), (0, 0, 1))])
    dist, hit = _core.raycast_nearest(o, d, params, kinds, ids)
    np.testing.assert_allclose(dist, 0.5)
    np.testing.assert_array_equal(hit, 0)
    with pytest.raises(ValueError, match="origins"):
        _core.raycast_nearest(np.zeros((2, 3)), d, params, kinds, ids)
    with pytest.raises(ValueError, match="dirs"):
        _core.raycast_nearest(o, np.zeros((4, 2)), params, kinds, ids)
    with pytest.raises(ValueError, match="params"):
        _core.raycast_nearest(o, d, params[:, :7], kinds, ids)
    with pytest.raises(ValueError, match="kind codes"):
        _core.raycast_nearest(o, d, params, kinds[:1], ids)
    with pytest.raises(ValueError, match="kind code 9"):
        _core.raycast_nearest(o, d, params, np.array([3, 9], dtype=np.int32), ids)
    # Non-contiguous inputs are copied, not misread.
    dist2, _ = _core.raycast_nearest(o, np.asfortranarray(d), params, kinds, ids)
    np.testing.assert_array_equal(dist2, dist)


def _best_of(fn, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


@pytest.mark.parametrize("scenario, what", [("tof_person_distractor", "352x287 ToF frame"),
                                            ("avia_random_flight", "Avia message")])
def test_speed_comparison_printed(scenario, what, capsys, monkeypatch):
    sensor, scene, dirs = _sensor_setup(scenario, 0.5)
    objects = scene.objects_at(0.5)
    t_rust = _best_of(lambda: sensor.cast(objects, None, 0.5))
    with monkeypatch.context() as m:
        m.setattr(raycasting, "_NATIVE", False)
        t_cast = _best_of(lambda: sensor.cast(objects, None, 0.5))
        t_numpy = _best_of(lambda: nearest_hits(objects, sensor.origin, dirs))
    with capsys.disabled():
        print(f"\n{what}: {len(dirs)} rays, {len(objects)} objects ({len(encode_shapes(objects)[1])} primitives): "
              f"sensor cast NumPy (culled) {t_cast * 1e3:.1f} ms, NumPy brute force {t_numpy * 1e3:.1f} ms, "
              f"native {t_rust * 1e3:.1f} ms -> {t_cast / t_rust:.1f}x / {t_numpy / t_rust:.1f}x")
