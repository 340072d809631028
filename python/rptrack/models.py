"""The built-in robot model library, and parsing of ``--model NAME|L,W,H|MESH``.

Dimensions are datasheet length, width and height in metres. The first six are the reference's examples
(DESIGN.md section 4); the rest are common lab platforms, from their makers' datasheets.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

from rptrack.types import RobotModel

_NAME = re.compile(r"[A-Za-z0-9_.-]+")
MIN_DIM, MAX_DIM = 0.01, 10.0  # m: the sizes a robot's datasheet box can have (a Crazyflie is 0.029 m tall)

_LIBRARY: dict[str, tuple[float, float, float, str]] = {
    # name: (length, width, height, what it is)
    "turtlebot": (0.360, 0.354, 0.354, "TurtleBot 2 (Kobuki base), reference model"),
    # The reference lists Pepper as 1.208, 0.48, 0.424: its height first. Its errors compare sorted
    # dimensions, so the order is ours to fix; model-aware centring needs the height as the height.
    "pepper": (0.424, 0.48, 1.208, "SoftBank Pepper, reference model (reordered to L, W, H)"),
    "tello": (0.176, 0.17, 0.043, "DJI/Ryze Tello quadrotor, reference model"),
    "holybro_x500": (0.5, 0.5, 0.5, "Holybro X500 quadrotor, reference model"),
    "autel_evo": (0.373, 0.282, 0.084, "Autel EVO II, reference model"),
    "dji_mini3": (0.245, 0.171, 0.062, "DJI Mini 3, reference model"),
    "turtlebot2": (0.354, 0.354, 0.420, "TurtleBot 2 with standard plates"),
    "turtlebot3_burger": (0.138, 0.178, 0.192, "TurtleBot 3 Burger"),
    "turtlebot3_waffle": (0.281, 0.306, 0.141, "TurtleBot 3 Waffle Pi"),
    "turtlebot4": (0.342, 0.339, 0.351, "TurtleBot 4"),
    "turtlebot4_lite": (0.342, 0.339, 0.192, "TurtleBot 4 Lite"),
    "jackal": (0.508, 0.430, 0.250, "Clearpath Jackal"),
    "husky": (0.990, 0.670, 0.390, "Clearpath Husky"),
    "spot": (1.100, 0.500, 0.610, "Boston Dynamics Spot, standing"),
    "crazyflie": (0.092, 0.092, 0.029, "Bitcraze Crazyflie 2.1"),
    "dji_mini2": (0.245, 0.289, 0.056, "DJI Mini 2, unfolded with propellers"),
}


# Round robots (a Kobuki or Create 3 base): the model fit places a cylinder, not a box, against their points.
_ROUND = {"turtlebot", "turtlebot2", "turtlebot4", "turtlebot4_lite"}


def library() -> dict[str, RobotModel]:
    """Every built-in model by name."""
    return {name: RobotModel(name, ln, w, h, shape="cylinder" if name in _ROUND else "box")
            for name, (ln, w, h, _) in _LIBRARY.items()}


def describe(name: str) -> str:
    return _LIBRARY[name][3]


# A mesh file, optionally with its unit: robot.stl, robot.stl@mm, robot.stl@0.001.
_MESH = re.compile(r"^(?P<path>.+\.(?:stl|obj|ply))(?:@(?P<scale>[^@]+))?$", re.IGNORECASE)


def _mesh_model(spec: str, name: str | None, path: str, scale_text: str | None) -> RobotModel:
    """A ``--model`` mesh spec's model; one-line errors naming the file."""
    from rptrack.mesh import parse_scale

    scale = 1.0 if scale_text is None else parse_scale(scale_text)
    if name is None:
        stem = Path(path).stem
        name = stem if _NAME.fullmatch(stem) else "robot"
    try:
        model = RobotModel.from_mesh(name, path, scale)
    except ImportError as e:
        raise ValueError(f"model {spec!r}: {e}") from e
    dims = model.dims
    if not all(MIN_DIM <= v <= MAX_DIM for v in dims):
        unit = "" if scale_text is not None else f"; a file in millimetres is {path}@mm"
        raise ValueError(f"{path}: its bounding box is {dims[0]:g} x {dims[1]:g} x {dims[2]:g} m, outside "
                         f"{MIN_DIM:g} to {MAX_DIM:g} m for a robot{unit}")
    return model


def parse_model(spec: str) -> RobotModel:
    """A model from a library name, ``L,W,H`` in metres, or ``NAME=L,W,H`` to name custom dimensions, or a
    mesh file of the robot's surface (``.stl``, ``.obj``, ``.ply``, ``NAME=robot.stl``), in metres unless
    ``@mm``, ``@cm`` or ``@SCALE`` (metres per file unit) follows it."""
    text = spec.strip()
    name = None
    if "=" in text:
        name, text = (s.strip() for s in text.split("=", 1))
        if not _NAME.fullmatch(name):
            raise ValueError(f"model {spec!r}: a robot's name names its output files; use letters, digits, '_', "
                             "'-' and '.'")
    mesh = _MESH.match(text)
    if mesh is not None:
        return _mesh_model(spec, name, mesh["path"], mesh["scale"])
    if re.search(r"\.(dae|glb|gltf|3mf|off|fbx|step|stp)$", text, re.IGNORECASE):
        raise ValueError(f"model {spec!r}: mesh files must be STL, OBJ or PLY; convert {Path(text).suffix} first")
    if "," in text:
        parts = [p.strip() for p in text.split(",")]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if len(values) != 3:
            raise ValueError(f"model {spec!r}: give three numbers L,W,H in metres, e.g. 0.36,0.354,0.354")
        if not all(MIN_DIM <= v <= MAX_DIM for v in values):
            # A box of centimetres read as metres still matches small cube-like clusters (Eq. 5 compares
            # shapes, not sizes) and the model-aware centre then lays the huge box against them: poses
            # metres off, with no other sign of the mistake.
            raise ValueError(f"model {spec!r}: L,W,H are metres, each between {MIN_DIM:g} and {MAX_DIM:g} for a "
                             f"robot (centimetres? 36,35.4,35.4 cm is 0.36,0.354,0.354)")
        return RobotModel(name or "robot", *values)
    models = library()
    key = text.lower().replace("-", "_").replace(" ", "_")
    if key not in models:
        raise ValueError(f"unknown robot model {text!r}; see `rptrack models`, or give L,W,H in metres")
    m = models[key]
    return RobotModel(name or m.name, m.length, m.width, m.height, shape=m.shape)


_FLEET = re.compile(r"^(?P<spec>.+?):(?P<count>\d+)$")
MAX_FLEET = 64


def parse_models(specs) -> list[RobotModel]:
    """Models from ``--model`` specs (see :func:`parse_model`), where ``SPEC:N`` is a fleet of ``N`` robots of
    one model, named ``NAME_1`` .. ``NAME_N`` (``turtlebot:3``, ``bot=0.5,0.4,0.3:2``, ``bot=bot.stl:2``, the
mesh read once). Identical robots are
    told apart only by their motion; the tracker gives the names in the order it finds them."""
    out: list[RobotModel] = []
    for spec in specs:
        match = _FLEET.match(spec.strip())
        if match is None:
            out.append(parse_model(spec))
            continue
        count = int(match["count"])
        if not 1 <= count <= MAX_FLEET:
            raise ValueError(f"model {spec!r}: a fleet has 1 to {MAX_FLEET} robots, got {count}")
        base = parse_model(match["spec"])
        out += [dataclasses.replace(base, name=f"{base.name}_{k + 1}") for k in range(count)]
    names = [m.name for m in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"each robot needs its own name, and {', '.join(dup)} is given twice: use NAME=SPEC or "
                         "SPEC:N for several of one model")
    return out

