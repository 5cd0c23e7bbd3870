"""The cell-geometry file: the robot's surroundings and its tool, for the collision check.

A TOML file (format in ``docs/collision.md``); every key is checked, and an unknown key, a
missing field, a wrong type or a mesh that cannot be read is refused with a
:class:`CellGeometryError` that names the file and the dotted key (exit 2)::

    allow = [["base", "floor"], ["tool", "sheet"]]   # pairs never checked (fnmatch patterns)

    [frames]                                          # named frames in the robot base
    part = [2432.5, 0, 300, 0, 0, 180]

    [tool]
    radius_mm = 20                                    # the default tool: flange to TCP

    [[body]]
    name = "table"
    shape = "box"
    size_mm = [800, 800, 40]
    frame = [0, 0, 62, 0, 0, 0]                       # X, Y, Z mm, A, B, C deg in `parent`
    parent = "part"                                   # default: the robot base

Reading is the only file access; :func:`postproc.collision.check_collisions` is pure.
"""

from __future__ import annotations

from dataclasses import dataclass
from fnmatch import fnmatchcase
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from postproc.collision.shapes import SHAPES, MeshError, Shape, load_mesh, primitive
from postproc.errors import InputError
from postproc.kinematics.frames import pose_from_xyzabc
from postproc.tomlreader import TomlReader, load_toml

#: Radius (mm) of the default tool, a cylinder from the flange to the TCP.
DEFAULT_TOOL_RADIUS_MM = 20.0

#: Format 2: tool bodies on the flange are in the controller's flange frame (KUKA $FLANGE, Z out).
#: Format 1 (the default when absent) is read only without such bodies.
GEOMETRY_FORMAT = 2
FORMAT_1_TOOL_CONVERSION = (
    "a tool body on the flange needs format = 2: before format 2 its frame was in a KUKA flange frame with X "
    "out of the flange (KUKA's $FLANGE has Z out). Convert a KUKA robot's frame T -> Ry(-90 deg)·T (a point "
    "(x, y, z) -> (-z, y, x)); then write format = 2 (another vendor's file only needs that line)"
)
_TOP = {"format", "name", "allow", "frames", "robot", "tool", "body"}
_ROBOT = {"check_base"}
_TOOL = {"radius_mm", "body"}
_BODY = {"name", "shape", "frame", "parent", "size_mm", "radius_mm", "length_mm", "file", "scale"}
_SHAPE_KEYS = {
    "box": {"size_mm"},
    "cylinder": {"radius_mm", "length_mm"},
    "capsule": {"radius_mm", "length_mm"},
    "sphere": {"radius_mm"},
    "plane": set(),
    "mesh": {"file", "scale"},
}
_SHAPE_NEED = {"box": ("size_mm",), "cylinder": ("radius_mm", "length_mm"), "capsule": ("radius_mm", "length_mm"),
               "sphere": ("radius_mm",), "plane": (), "mesh": ("file",)}  # fmt: skip
_TOOL_PARENTS = ("flange", "tcp")


class CellGeometryError(InputError):
    """A cell-geometry file that is invalid (names the file and the key)."""


@dataclass(frozen=True, eq=False)
class Body:
    """A named rigid shape. ``shape2parent`` (4, 4) mm places the shape in its parent frame:
    the robot base for cell bodies; ``"flange"`` or ``"tcp"`` for tool bodies."""

    name: str
    shape: Shape
    shape2parent: NDArray[np.float64]
    parent: str = "robot"


@dataclass(frozen=True, eq=False)
class CellGeometry:
    """What the robot must not touch, and its tool.

    ``bodies``: cell bodies, ``shape2parent`` in the robot base frame (mm). ``tool``: tool bodies
    (parent ``"flange"`` or ``"tcp"``); when empty, the check uses a cylinder of
    ``tool_radius_mm`` from the flange origin to the TCP of each motion. ``allow``: pairs of
    fnmatch patterns (case-sensitive) over body, tool and link names that are never checked.
    ``check_base``: whether the robot's fixed base link is checked against the cell.
    """

    bodies: tuple[Body, ...] = ()
    tool: tuple[Body, ...] = ()
    allow: tuple[tuple[str, str], ...] = ()
    tool_radius_mm: float = DEFAULT_TOOL_RADIUS_MM
    check_base: bool = False
    name: str = ""
    path: Path | None = None

    def allowed(self, a: str, b: str) -> bool:
        """True when the pair (a, b), in either order, matches an ``allow`` entry."""
        for p, q in self.allow:
            if (fnmatchcase(a, p) and fnmatchcase(b, q)) or (fnmatchcase(a, q) and fnmatchcase(b, p)):
                return True
        return False

    @property
    def body_names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.bodies)

    @property
    def tool_names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.tool) or ("tool",)


class _Reader(TomlReader):
    """Typed access to the file's tables; errors name the file and the dotted key."""

    error = CellGeometryError


def _body(rd: _Reader, t: dict, where: str, frames: dict[str, NDArray[np.float64]], tool: bool) -> Body:
    rd.keys(t, _BODY, where)
    name = rd.text(t, "name", where)
    kind = rd.text(t, "shape", where)
    if kind not in SHAPES:
        raise rd.fail(f"{where}.shape", f"must be one of {', '.join(SHAPES)}, got {kind!r}")
    if tool and kind == "plane":
        raise rd.fail(f"{where}.shape", "a tool cannot be a plane")
    used = _SHAPE_KEYS[kind] | {"name", "shape", "frame", "parent"}
    for k in t:
        if k not in used:
            raise rd.fail(f"{where}.{k}", f"not used by shape {kind!r} (keys: {', '.join(sorted(used))})")
    for k in _SHAPE_NEED[kind]:
        rd.get(t, k, where)
    if kind == "box":
        shape = primitive("box", tuple(rd.vec(t, "size_mm", where, 3, positive=True)))
    elif kind in ("cylinder", "capsule"):
        shape = primitive(kind, (rd.num(t, "radius_mm", where, positive=True), rd.num(t, "length_mm", where, positive=True)))
    elif kind == "sphere":
        shape = primitive("sphere", (rd.num(t, "radius_mm", where, positive=True),))
    elif kind == "plane":
        shape = primitive("plane", ())
    else:
        file = rd.text(t, "file", where)
        scale = rd.num(t, "scale", where, 1.0, positive=True)
        try:
            shape = load_mesh((rd.path.parent / file).resolve(), scale)
        except MeshError as exc:
            raise rd.fail(f"{where}.file", str(exc)) from None
    T = pose_from_xyzabc(rd.vec(t, "frame", where, 6, [0.0] * 6))
    if tool:
        parent = rd.text(t, "parent", where, "flange")
        if parent not in _TOOL_PARENTS:
            raise rd.fail(f"{where}.parent", f"a tool body's parent must be 'flange' or 'tcp', got {parent!r}")
    else:
        parent = rd.text(t, "parent", where, "robot")
        if parent != "robot":
            if parent not in frames:
                known = ", ".join(["robot", *sorted(frames)])
                raise rd.fail(f"{where}.parent", f"unknown frame {parent!r} (frames: {known})")
            T = frames[parent] @ T
            parent = "robot"
    T.setflags(write=False)
    return Body(name, shape, T, parent)


def load_cell_geometry(path: str | Path) -> CellGeometry:
    """Read and validate a cell-geometry TOML file (meshes are read here, paths relative to it)."""
    path = Path(path)
    rd = _Reader(path)
    doc = load_toml(path, CellGeometryError)
    rd.keys(doc, _TOP, "")
    fmt = rd.num(doc, "format", "", 1)
    if fmt not in (1, GEOMETRY_FORMAT):
        raise rd.fail("format", f"unsupported format {fmt:g} (this version reads {GEOMETRY_FORMAT})")
    name = rd.text(doc, "name", "", path.stem)
    frames: dict[str, NDArray[np.float64]] = {}
    for k, v in rd.table(doc, "frames", "", {}).items():
        if k in ("robot", "flange", "tcp"):
            raise rd.fail(f"frames.{k}", "reserved frame name")
        frames[k] = pose_from_xyzabc(rd.vec({k: v}, k, "frames", 6))
    rob = rd.table(doc, "robot", "", {})
    rd.keys(rob, _ROBOT, "robot")
    check_base = rob.get("check_base", False)
    if not isinstance(check_base, bool):
        raise rd.fail("robot.check_base", f"must be true or false, got {check_base!r}")
    tool_t = rd.table(doc, "tool", "", {})
    rd.keys(tool_t, _TOOL, "tool")
    radius = rd.num(tool_t, "radius_mm", "tool", DEFAULT_TOOL_RADIUS_MM, positive=True)
    tool_tables = rd.tables(tool_t, "body", "tool")
    on_flange = [i for i, t in enumerate(tool_tables) if t.get("parent", "flange") == "flange"]
    if fmt == 1 and on_flange:
        raise rd.fail(f"tool.body[{on_flange[0]}]", FORMAT_1_TOOL_CONVERSION)
    tool = tuple(_body(rd, t, f"tool.body[{i}]", frames, True) for i, t in enumerate(tool_tables))
    if tool and "radius_mm" in tool_t:
        raise rd.fail("tool.radius_mm", "only for the default tool; the tool here is given by [[tool.body]]")
    bodies = tuple(_body(rd, t, f"body[{i}]", frames, False) for i, t in enumerate(rd.tables(doc, "body", "")))
    seen: dict[str, str] = {}
    for i, b in enumerate(bodies):
        _unique(rd, seen, b.name, f"body[{i}].name")
    for i, b in enumerate(tool):
        _unique(rd, seen, b.name, f"tool.body[{i}].name")
    if not tool and "tool" in seen:
        raise rd.fail("body", "'tool' names the default tool; give the body another name")
    allow_raw = rd.get(doc, "allow", "", [])
    if not isinstance(allow_raw, list):
        raise rd.fail("allow", 'must be a list of pairs like [["tool", "sheet"]]')
    allow = []
    for i, pr in enumerate(allow_raw):
        if not (isinstance(pr, list) and len(pr) == 2 and all(isinstance(x, str) and x for x in pr)):
            raise rd.fail(f"allow[{i}]", f"must be a pair of names or patterns, got {pr!r}")
        allow.append((pr[0], pr[1]))
    return CellGeometry(bodies, tool, tuple(allow), radius, check_base, name, path)


def _unique(rd: _Reader, seen: dict[str, str], name: str, key: str) -> None:
    if name in seen:
        raise rd.fail(key, f"duplicate name {name!r} (also {seen[name]})")
    seen[name] = key
