"""Mesh robot models (issue 11.3): files the test writes itself (a cube as ASCII and binary STL, OBJ, PLY),
their bounding boxes and centring, ``_core.Mesh.closest`` against a slow NumPy search and against a box's
analytic nearest points, ``--model NAME=cube.stl`` on the command line, and the errors for bad input."""

from __future__ import annotations

import importlib.util
import pickle
import sys

import numpy as np
import pytest

from rptrack import _core
from rptrack.mesh import MeshShape, load_mesh
from rptrack.models import parse_model, parse_models
from rptrack.types import RobotModel

needs_trimesh = pytest.mark.skipif(importlib.util.find_spec("trimesh") is None,
                                   reason="reading mesh files needs the mesh extra (trimesh)")

# A cube's corners: bit k of the index is the sign on axis k.
CORNERS = np.array([[(i >> k) & 1 for k in range(3)] for i in range(8)], dtype=np.float64)
# Its faces as quads, counter-clockwise seen from outside (-x, +x, -y, +y, -z, +z).
QUADS = np.array([[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]])
TRIANGLES = np.concatenate([QUADS[:, [0, 1, 2]], QUADS[:, [0, 2, 3]]])


def box_corners(size, centre):
    return (CORNERS - 0.5) * np.asarray(size, dtype=np.float64) + np.asarray(centre, dtype=np.float64)


def write_stl_ascii(path, v, t):
    lines = ["solid cube"]
    for tri in t:
        lines += ["  facet normal 0 0 0", "    outer loop"]
        lines += [f"      vertex {x:.17g} {y:.17g} {z:.17g}" for x, y, z in v[tri]]
        lines += ["    endloop", "  endfacet"]
    path.write_text("\n".join([*lines, "endsolid cube", ""]))


def write_stl_binary(path, v, t):
    rec = np.zeros(len(t), dtype=[("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attr", "<u2")])
    rec["corners"] = v[t]
    path.write_bytes(b"binary cube".ljust(80, b" ") + np.uint32(len(t)).tobytes() + rec.tobytes())


def write_obj(path, v, quads):
    lines = ["# a cube of quads", "o cube"] + [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in v]
    lines += ["f " + " ".join(str(i + 1) for i in q) for q in quads]
    path.write_text("\n".join(lines) + "\n")


def write_ply(path, v, quads, binary):
    fmt = "binary_little_endian" if binary else "ascii"
    header = (f"ply\nformat {fmt} 1.0\nelement vertex {len(v)}\nproperty double x\nproperty double y\n"
              f"property double z\nelement face {len(quads)}\nproperty list uchar int vertex_indices\nend_header\n")
    if binary:
        faces = np.zeros(len(quads), dtype=[("n", "u1"), ("idx", "<i4", 4)])
        faces["n"], faces["idx"] = 4, quads
        path.write_bytes(header.encode() + v.astype("<f8").tobytes() + faces.tobytes())
    else:
        rows = [" ".join(f"{x:.17g}" for x in p) for p in v] + ["4 " + " ".join(map(str, q)) for q in quads]
        path.write_text(header + "\n".join(rows) + "\n")


SIZE_MM, CENTRE_MM = (360.0, 354.0, 200.0), (1200.0, -40.0, 100.0)  # a Turtlebot-like box, base on the floor


@pytest.fixture(params=["stl_ascii", "stl_binary", "obj", "ply_ascii", "ply_binary"])
def cube_file(request, tmp_path):
    v = box_corners(SIZE_MM, CENTRE_MM)
    kind = request.param
    path = tmp_path / f"cube.{kind.split('_')[0]}"
    if kind == "stl_ascii":
        write_stl_ascii(path, v, TRIANGLES)
    elif kind == "stl_binary":
        write_stl_binary(path, v, TRIANGLES)
    elif kind == "obj":
        write_obj(path, v, QUADS)
    else:
        write_ply(path, v, QUADS, binary=kind == "ply_binary")
    return path


@needs_trimesh
def test_each_format_loads_the_cube_in_metres(cube_file):
    v, t = load_mesh(cube_file, scale=0.001)
    assert v.dtype == np.float64 and t.dtype == np.uint32 and t.shape == (12, 3)
    # STL repeats corners per triangle: merged, so that the triangles share edges and the cube is closed.
    assert len(v) == 8
    np.testing.assert_allclose(v.min(axis=0), [1.02, -0.217, 0.0], atol=1e-7)
    np.testing.assert_allclose(v.max(axis=0), [1.38, 0.137, 0.2], atol=1e-7)
    mesh = _core.Mesh(v, t)
    assert mesh.closed and mesh.area == pytest.approx(2 * (0.36 * 0.354 + 0.36 * 0.2 + 0.354 * 0.2), rel=1e-6)


@needs_trimesh
def test_a_mesh_model_is_centred_on_its_bounding_box(cube_file):
    model = RobotModel.from_mesh("bot", cube_file, scale=0.001)
    np.testing.assert_allclose(model.dims, [0.36, 0.354, 0.2], atol=1e-7)
    lo, hi = model.mesh.bounds()
    np.testing.assert_allclose(lo, -hi, atol=1e-7)
    np.testing.assert_allclose(hi, [0.18, 0.177, 0.1], atol=1e-7)
    # Outward normals whatever order the file's triangles are in: the +z face's normal is +z.
    _, normals, dist = model.mesh.surface.closest(np.array([[0.01, 0.02, 0.5]]))
    np.testing.assert_allclose(normals[0], [0, 0, 1], atol=1e-12)
    assert dist[0] == pytest.approx(0.4)


def test_closed_meshes_get_outward_normals_from_any_winding():
    rng = np.random.default_rng(0)
    v = box_corners((2.0, 1.0, 0.5), (0, 0, 0))
    t = TRIANGLES.copy()
    flip = rng.random(len(t)) < 0.5
    t[flip] = t[flip][:, ::-1]
    normals = _core.Mesh(v, t).normals
    centres = v[t].mean(axis=1)
    # Each face's centre is along its outward normal from the cube's centre.
    assert np.all(np.einsum("ij,ij->i", normals, centres) > 0)
    # An open surface (one face missing) keeps the file's winding, reversed here.
    open_mesh = _core.Mesh(v, TRIANGLES[1:, ::-1])
    assert not open_mesh.closed
    assert np.all(np.einsum("ij,ij->i", open_mesh.normals, v[TRIANGLES[1:]].mean(axis=1)) < 0)


def slow_closest(q, tris):
    """Nearest point on every triangle (foot of the perpendicular if inside, else the nearest edge point),
    then the nearest of them: (point, distance) per query."""
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    best_p, best_d = [], []
    for p in q:
        e1, e2, d = b - a, c - a, p - a
        g11, g12, g22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
        r1, r2 = (d * e1).sum(1), (d * e2).sum(1)
        det = g11 * g22 - g12 * g12
        u, w = (r1 * g22 - r2 * g12) / det, (r2 * g11 - r1 * g12) / det
        inside = (u >= 0) & (w >= 0) & (u + w <= 1)
        cands = [np.where(inside[:, None], a + u[:, None] * e1 + w[:, None] * e2, np.inf)]
        for s0, s1 in ((a, b), (b, c), (c, a)):
            seg = s1 - s0
            tt = np.clip(((p - s0) * seg).sum(1) / (seg * seg).sum(1), 0, 1)
            cands.append(s0 + tt[:, None] * seg)
        pts = np.concatenate(cands)
        dist = np.linalg.norm(pts - p, axis=1)
        k = np.nanargmin(np.where(np.isfinite(dist), dist, np.inf))
        best_p.append(pts[k])
        best_d.append(dist[k])
    return np.array(best_p), np.array(best_d)


def test_closest_matches_a_slow_numpy_search():
    rng = np.random.default_rng(1)
    v = rng.uniform(-1, 1, size=(1500, 3))
    t = np.arange(1500).reshape(-1, 3)
    mesh = _core.Mesh(v, t.astype(np.int64))
    q = rng.uniform(-1.5, 1.5, size=(300, 3))
    pts, normals, dist = mesh.closest(q)
    want_p, want_d = slow_closest(q, v[t])
    np.testing.assert_allclose(dist, want_d, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pts, want_p, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(pts - q, axis=1), dist, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    # Non-contiguous queries read the same rows.
    np.testing.assert_array_equal(mesh.closest(np.asfortranarray(q))[2], dist)


def test_a_mesh_cube_gives_the_box_analytic_nearest_points():
    size = np.array([0.36, 0.354, 0.2])
    half = size / 2
    mesh = _core.Mesh(box_corners(size, (0, 0, 0)), TRIANGLES.astype(np.uint32))
    q = np.random.default_rng(2).uniform(-0.4, 0.4, size=(3000, 3))
    pts, normals, dist = mesh.closest(q)
    inside = np.all(np.abs(q) < half, axis=1)
    # Outside: the box's point is the query clamped to it.
    want = np.clip(q, -half, half)
    # Inside: the nearest face, the axis with the least room left.
    axis = np.argmin(half - np.abs(q), axis=1)
    rows = np.nonzero(inside)[0]
    want[rows, axis[rows]] = np.copysign(half[axis[rows]], q[rows, axis[rows]])
    np.testing.assert_allclose(pts, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dist, np.linalg.norm(want - q, axis=1), rtol=0, atol=1e-12)
    n_in = np.zeros((len(rows), 3))
    n_in[np.arange(len(rows)), axis[rows]] = np.sign(q[rows, axis[rows]])
    np.testing.assert_array_equal(normals[rows], n_in)
    assert 0 < inside.sum() < len(q)


def test_models_with_meshes_are_values():
    v = box_corners((0.5, 0.4, 0.3), (2.0, 1.0, 0.15))
    a = RobotModel.from_triangles("bot", v, TRIANGLES)
    b = RobotModel.from_triangles("bot", v.copy(), TRIANGLES.astype(np.int64))
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    assert a.dims.tolist() == pytest.approx([0.5, 0.4, 0.3])
    assert a != RobotModel("bot", *a.dims)  # the box alone is another model
    assert RobotModel("bot", 0.5, 0.4, 0.3) == RobotModel("bot", 0.5, 0.4, 0.3)  # box models as before
    back = pickle.loads(pickle.dumps(a))
    assert back == a and back.mesh.surface.closed
    assert not a.mesh.vertices.flags.writeable
    with pytest.raises(ValueError, match="flat along z"):
        RobotModel.from_triangles("sheet", v * [1, 1, 0], TRIANGLES)


@needs_trimesh
def test_model_specs_name_mesh_files(tmp_path):
    path = tmp_path / "cube.stl"
    write_stl_binary(path, box_corners(SIZE_MM, CENTRE_MM), TRIANGLES)
    for spec, name in ((f"bot={path}@mm", "bot"), (f"{path}@0.001", "cube"), (f"bot={path}@MM", "bot")):
        m = parse_model(spec)
        assert m.name == name and m.mesh is not None
        np.testing.assert_allclose(m.dims, [0.36, 0.354, 0.2], atol=1e-7)
    fleet = parse_models([f"bot={path}@mm:2"])
    assert [m.name for m in fleet] == ["bot_1", "bot_2"] and fleet[0].mesh == fleet[1].mesh
    with pytest.raises(ValueError, match=r"cube.stl: its bounding box is 360 x 354 x 200 m.*cube.stl@mm$"):
        parse_model(f"bot={path}")  # millimetres read as metres
    with pytest.raises(ValueError, match=r"nothere.stl: no such mesh file"):
        parse_model(f"bot={tmp_path / 'nothere.stl'}")
    with pytest.raises(ValueError, match="mesh scale 'ft'"):
        parse_model(f"bot={path}@ft")
    with pytest.raises(ValueError, match="STL, OBJ or PLY"):
        parse_model("bot=robot.dae")
    (tmp_path / "junk.ply").write_bytes(b"not a mesh at all")
    with pytest.raises(ValueError, match=r"junk.ply: not a readable PLY mesh \(") as e:
        parse_model(str(tmp_path / "junk.ply"))
    assert "\n" not in str(e.value)
    (tmp_path / "points.ply").write_text("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty "
                                         "float y\nproperty float z\nend_header\n0 0 0\n1 1 1\n")
    with pytest.raises(ValueError, match="points.ply: no triangles in it"):
        parse_model(str(tmp_path / "points.ply"))
    # A mesh that trimesh reads but whose triangles have no area.
    write_obj(tmp_path / "line.obj", np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0], [3, 0, 0]]), [[0, 1, 2, 3]])
    with pytest.raises(ValueError, match="line.obj: "):
        parse_model(str(tmp_path / "line.obj"))


def test_without_trimesh_the_error_names_the_extra(tmp_path, monkeypatch):
    path = tmp_path / "cube.stl"
    write_stl_binary(path, box_corners(SIZE_MM, CENTRE_MM), TRIANGLES)
    monkeypatch.setitem(sys.modules, "trimesh", None)  # import trimesh now raises ImportError
    with pytest.raises(ImportError, match=r"pip install 'rptrack\[mesh\]'"):
        load_mesh(path)
    with pytest.raises(ValueError, match=r"rptrack\[mesh\]"):
        parse_model(f"bot={path}@mm")


def test_bad_arrays_are_value_errors():
    v, t = box_corners((1, 1, 1), (0, 0, 0)), TRIANGLES
    for verts, tris, why in (
        (v[:, :2], t, r"\(N, 3\) float64"),
        (v.astype(np.float32), t, "float64 array, got a 2-d float32"),
        (v, t.astype(np.float64), r"\(T, 3\) integer array"),
        (v, t - 1, "negative"),
        (v, t + 1, r"triangle 1 is \(2, 4, 8\) but there are 8 vertices"),
        (np.where(np.arange(8)[:, None] == 3, np.nan, v), t, "vertices must have finite coordinates, row 3"),
        (np.zeros((3, 3)), np.array([[0, 1, 2]]), "zero area"),
        (v, np.zeros((0, 3), dtype=np.uint32), "needs vertices and triangles"),
        ("cube", t, "numpy array, got str"),
    ):
        with pytest.raises(ValueError, match=why):
            _core.Mesh(verts, tris)
    mesh = _core.Mesh(v, t)
    with pytest.raises(ValueError, match="points must have finite coordinates, row 1"):
        mesh.closest(np.array([[0, 0, 0], [np.inf, 0, 0]], dtype=np.float64))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        mesh.closest(np.zeros((4, 2)))
    assert mesh.closest(np.zeros((0, 3)))[2].shape == (0,)
    with pytest.raises(ValueError, match="integer vertex indices"):
        MeshShape(v, t.astype(float))


@needs_trimesh
def test_track_with_a_mesh_model_on_the_command_line(tmp_path):
    """``--model tb=turtlebot.stl@mm`` tracks as the box model of the mesh's bounding box does: the mesh is a
    box, so the model fit of its triangles and of the box agree to within the difference of their residuals
    (point-to-plane on the nearest triangle, point-to-edge beyond a box face) on a round robot's points."""
    from typer.testing import CliRunner

    from rptrack.cli import app
    from rptrack.sim.bag import write_bag
    from rptrack.sim.scenarios import make_scenario

    write_bag(make_scenario("tof_turtlebot_square", duration=4.0, seed=0), tmp_path / "rec", "mcap")
    write_stl_ascii(tmp_path / "turtlebot.stl", box_corners((360, 354, 354), (0, 0, 177)), TRIANGLES)
    runs = {}
    for label, spec in (("mesh", f"tb={tmp_path / 'turtlebot.stl'}@mm"), ("box", "tb=0.36,0.354,0.354")):
        out = tmp_path / f"{label}.tum"
        res = CliRunner().invoke(app, ["track", str(tmp_path / "rec"), "--all-topics", "--model", spec,
                                       "--out", str(out)])
        assert res.exit_code == 0, res.output
        runs[label] = np.loadtxt(out, ndmin=2)
    assert len(runs["mesh"]) > 5
    np.testing.assert_allclose(runs["mesh"][:, :4], runs["box"][:, :4], atol=0.01)
    res = CliRunner().invoke(app, ["track", str(tmp_path / "rec"), "--model", f"tb={tmp_path / 'gone.stl'}"])
    assert res.exit_code != 0
    assert "gone.stl: no such mesh file" in res.output and "Traceback" not in res.output
