"""The cell-geometry file: what it reads, and the messages for what it refuses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from postproc.collision import CellGeometryError, load_cell_geometry
from postproc.errors import InputError
from postproc.kinematics import pose_from_xyzabc

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "collision"


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "cell.toml"
    p.write_text(text)
    return p


def test_cone_spiral_cell():
    g = load_cell_geometry(SAMPLES / "cone_spiral_cell.toml")
    assert g.body_names == ("floor", "sheet", "table", "fence")
    assert g.allow == (("tool", "sheet"),) and g.tool == () and g.tool_radius_mm == 15.0
    assert not g.check_base
    table = g.bodies[2]
    # in the program's BASE (Z down) at Z 200: robot Z 100, under the workpiece at X 2432.5
    np.testing.assert_allclose(table.shape2parent[:3, 3], [2432.5, 0, 100], atol=1e-9)
    assert table.shape.dims == (1000, 1000, 200)
    assert g.allowed("sheet", "tool") and not g.allowed("tool", "table")


def test_all_shapes_and_tool_bodies(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.box((10, 20, 30)).export(tmp_path / "m.stl")
    g = load_cell_geometry(_write(tmp_path, """
format = 2
name = "shapes"
allow = [["A*", "pipe"]]
[robot]
check_base = true
[[tool.body]]
name = "spindle"
shape = "cylinder"
radius_mm = 50
length_mm = 200
frame = [0, 0, 100, 0, 0, 0]
[[tool.body]]
name = "tip"
shape = "sphere"
radius_mm = 5
parent = "tcp"
[[body]]
name = "b"
shape = "box"
size_mm = [1, 2, 3]
[[body]]
name = "c"
shape = "cylinder"
radius_mm = 4
length_mm = 5
[[body]]
name = "pipe"
shape = "capsule"
radius_mm = 4
length_mm = 5
[[body]]
name = "s"
shape = "sphere"
radius_mm = 4
[[body]]
name = "p"
shape = "plane"
frame = [0, 0, -10, 0, 0, 0]
[[body]]
name = "m"
shape = "mesh"
file = "m.stl"
scale = 2
"""))
    assert [b.shape.kind for b in g.bodies] == ["box", "cylinder", "capsule", "sphere", "plane", "mesh"]
    assert g.tool_names == ("spindle", "tip") and [b.parent for b in g.tool] == ["flange", "tcp"]
    assert g.check_base and g.name == "shapes"
    np.testing.assert_allclose(g.tool[0].shape2parent, pose_from_xyzabc([0, 0, 100, 0, 0, 0]))
    m = g.bodies[-1].shape
    np.testing.assert_allclose(m.vertices.max(axis=0) - m.vertices.min(axis=0), [20, 40, 60])
    assert g.allowed("A3", "pipe") and g.allowed("pipe", "A5") and not g.allowed("tool", "pipe")


@pytest.mark.parametrize(
    "text, message",
    [
        ("colour = 1\n", r"colour: unknown key \(allowed here: allow, body, format, frames, name, robot, tool\)"),
        ("format = 3\n", r"format: unsupported format 3 \(this version reads 2\)"),
        ("[[tool.body]]\nname = 's'\nshape = 'sphere'\nradius_mm = 5\n", r"tool\.body\[0\]: a tool body on the flange needs format = 2.*\(-z, y, x\)"),
        ("[[body]]\nshape = 'box'\nsize_mm = [1, 1, 1]\n", r"body\[0\]\.name: missing"),
        ("[[body]]\nname = 'a'\n", r"body\[0\]\.shape: missing"),
        ("[[body]]\nname = 'a'\nshape = 'cone'\n", r"body\[0\]\.shape: must be one of box, cylinder"),
        ("[[body]]\nname = 'a'\nshape = 'box'\n", r"body\[0\]\.size_mm: missing"),
        ("[[body]]\nname = 'a'\nshape = 'box'\nsize_mm = [1, 1]\n", r"body\[0\]\.size_mm: must be a list of 3 finite numbers"),
        ("[[body]]\nname = 'a'\nshape = 'box'\nsize_mm = [1, 0, 1]\n", r"size_mm: every value must be positive"),
        ("[[body]]\nname = 'a'\nshape = 'box'\nsize_mm = [1, 1, 1]\nradius_mm = 3\n",
         r"body\[0\]\.radius_mm: not used by shape 'box'"),
        ("[[body]]\nname = 'a'\nshape = 'box'\nsize_mm = [1, 1, 1]\ncolour = 'red'\n", r"body\[0\]\.colour: unknown key"),
        ("[[body]]\nname = 'a'\nshape = 'cylinder'\nradius_mm = 3\n", r"body\[0\]\.length_mm: missing"),
        ("[[body]]\nname = 'a'\nshape = 'sphere'\nradius_mm = -3\n", r"body\[0\]\.radius_mm: must be positive"),
        ("[[body]]\nname = 'a'\nshape = 'sphere'\nradius_mm = '3'\n", r"radius_mm: must be a finite number"),
        ("[[body]]\nname = 'a'\nshape = 'plane'\nframe = [0, 0, 0]\n", r"body\[0\]\.frame: must be a list of 6"),
        ("[[body]]\nname = 'a'\nshape = 'plane'\nparent = 'table'\n", r"body\[0\]\.parent: unknown frame 'table'"),
        ("[[body]]\nname = 'a'\nshape = 'mesh'\nfile = 'none.stl'\n", r"body\[0\]\.file: .*mesh file not found"),
        ("[[body]]\nname = 'a'\nshape = 'plane'\n[[body]]\nname = 'a'\nshape = 'plane'\n", r"body\[1\]\.name: duplicate name 'a'"),
        ("[[body]]\nname = 'tool'\nshape = 'plane'\n", r"'tool' names the default tool"),
        ("[tool]\nradius_mm = 0\n", r"tool\.radius_mm: must be positive"),
        ("format = 2\n[tool]\nradius_mm = 5\n[[tool.body]]\nname = 't'\nshape = 'sphere'\nradius_mm = 4\n", r"tool\.radius_mm: only for the default tool"),
        ("format = 2\n[[tool.body]]\nname = 't'\nshape = 'plane'\n", r"tool\.body\[0\]\.shape: a tool cannot be a plane"),
        ("format = 2\n[[tool.body]]\nname = 't'\nshape = 'sphere'\nradius_mm = 4\nparent = 'A6'\n", r"parent must be 'flange' or 'tcp'"),
        ("[robot]\ncheck_base = 1\n", r"robot\.check_base: must be true or false"),
        ("[robot]\nbase = 1\n", r"robot\.base: unknown key"),
        ("allow = [['tool']]\n", r"allow\[0\]: must be a pair"),
        ("allow = 'tool'\n", r"allow: must be a list of pairs"),
        ("[frames]\nrobot = [0, 0, 0, 0, 0, 0]\n", r"frames\.robot: reserved frame name"),
        ("[frames]\npart = [0, 0, 0]\n", r"frames\.part: must be a list of 6"),
        ("body = 3\n", r"body: must be an array of tables"),
        ("[[body]\n", r"not valid TOML"),
    ],
)
def test_refused_with_the_key(tmp_path, text, message):
    with pytest.raises(CellGeometryError, match=message) as exc:
        load_cell_geometry(_write(tmp_path, text))
    assert str(tmp_path / "cell.toml") in str(exc.value)
    assert isinstance(exc.value, InputError) and exc.value.exit_code == 2


def test_missing_file(tmp_path):
    with pytest.raises(CellGeometryError, match="cannot read"):
        load_cell_geometry(tmp_path / "nothing.toml")


def test_names_checked_against_the_robot(tmp_path):
    pytest.importorskip("fcl")
    from postproc.collision import check_collisions
    from postproc.kinematics import load_robot

    robot = load_robot("kuka_kr210_2")
    q = robot.home_rad[None]
    g = load_cell_geometry(_write(tmp_path, "[[body]]\nname = 'A3'\nshape = 'plane'\n"))
    with pytest.raises(CellGeometryError, match="body 'A3': the name of a link of kuka_kr210_2"):
        check_collisions(robot, q, [1], [False], tool2flange=np.eye(4), geometry=g)
    g = load_cell_geometry(_write(tmp_path, "allow = [['A3', 'tabel']]\n[[body]]\nname = 'table'\nshape = 'plane'\n"))
    with pytest.raises(CellGeometryError, match=r"allow\[0\]: 'tabel' matches no body, tool or link"):
        check_collisions(robot, q, [1], [False], tool2flange=np.eye(4), geometry=g)
