"""Robot link geometry: default envelopes, the robot file's [collision] table, adjacency."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from postproc.collision.links import RobotLinks
from postproc.errors import RobotFileError
from postproc.kinematics import list_robots, load_robot
from postproc.resources import robots_dir

KR210_L = 750 + 350 + 1250 + math.hypot(1100, 55) + 230


def _robot_variant(tmp_path: Path, extra: str, rid: str = "kuka_kr210_2") -> Path:
    text = (robots_dir() / f"{rid}.toml").read_text()
    p = tmp_path / f"{rid}.toml"
    p.write_text(text + "\n" + extra)
    return p


def test_default_envelopes_of_the_kr210():
    L = RobotLinks(load_robot("kuka_kr210_2"))
    assert L.chain_length == pytest.approx(KR210_L)
    got = {(p.name, p.shape.kind): p.shape.dims for p in L.pieces}
    assert got == {
        ("base", "cylinder"): pytest.approx((0.08 * KR210_L, 750.0)),
        ("A1", "capsule"): pytest.approx((0.08 * KR210_L, 350.0)),
        ("A2", "capsule"): pytest.approx((0.045 * KR210_L, 1250.0)),
        ("A3", "capsule"): pytest.approx((0.035 * KR210_L, math.hypot(1100, 55))),
        ("A5", "capsule"): pytest.approx((0.03 * KR210_L, 230.0)),
    }
    assert L.wrist == {"A4", "A5", "A6"}
    # the forearm capsule runs from the A3 origin to the wrist centre, in the A3 frame
    a3 = next(p for p in L.pieces if p.name == "A3")
    a, b, _r = a3.capsule_in_frame()
    np.testing.assert_allclose(a, [0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(b, [1100, 0, -55], atol=1e-9)


def test_adjacency_contracts_links_without_geometry():
    L = RobotLinks(load_robot("kuka_kr210_2"))
    assert L.adjacent("A3", "A5")  # through A4, which has no default geometry
    assert L.adjacent("A2", "A3") and L.adjacent("base", "A1")
    assert not L.adjacent("A2", "A5") and not L.adjacent("base", "A2")


def test_adjacency_with_given_a4_geometry(tmp_path):
    p = _robot_variant(tmp_path, """
[collision]
[[collision.link]]
link = "A4"
shape = "capsule"
radius_mm = 100
from_mm = [-300, 0, 0]
to_mm = [0, 0, 0]
""")
    L = RobotLinks(load_robot(p))
    assert not L.adjacent("A3", "A5") and L.adjacent("A4", "A5") and L.adjacent("A3", "A4")


@pytest.mark.parametrize("rid", list_robots())
def test_every_robot_has_default_geometry(rid):
    L = RobotLinks(load_robot(rid))
    assert L.pieces and all(p.shape.dims[0] > 0 for p in L.pieces)
    assert "A1" in L.with_geometry


@pytest.mark.parametrize("rid", [r for r in list_robots() if load_robot(r).opw is not None])
def test_arms_are_free_of_self_contact_at_home(rid):
    pytest.importorskip("fcl")
    from postproc.collision import CellGeometry, check_collisions

    robot = load_robot(rid)
    fr = robot.fk_frames(robot.home_rad)
    out = fr["flange"][:3, 3] - fr["A5"][:3, 3]  # out of the flange (KUKA: flange X, ABB: flange Z)
    tool = np.eye(4)
    tool[:3, 3] = 0.25 * RobotLinks(robot).chain_length * (fr["flange"][:3, :3].T @ out) / np.linalg.norm(out)
    res = check_collisions(robot, robot.home_rad[None], [1], [False], tool2flange=tool, geometry=CellGeometry(), margin_mm=0.0)
    assert res.hits == () and res.min_clearance_mm[0] > 0
    assert ("A2", "A5") in res.pairs and ("A3", "tool") in res.pairs
    assert ("A3", "A5") not in res.pairs and ("A5", "tool") not in res.pairs


def test_robot_file_capsule_replaces_the_default(tmp_path):
    p = _robot_variant(tmp_path, """
[collision]
source = "test"
allow = [["A2", "A5"]]
[[collision.link]]
link = "A3"
shape = "cylinder"
radius_mm = 90
from_mm = [-200, 0, 0]
to_mm = [1100, 0, -55]
[[collision.link]]
link = "A3"
shape = "capsule"
radius_mm = 60
to_mm = [0, 0, 300]
[[collision.link]]
link = "A1"
shape = "none"
""")
    r = load_robot(p)
    assert r.collision.source == "test" and r.collision.allow == (("A2", "A5"),)
    L = RobotLinks(r)
    a3 = [x for x in L.pieces if x.name == "A3"]
    assert [x.shape.kind for x in a3] == ["cylinder", "capsule"]
    assert a3[0].shape.dims == pytest.approx((90, math.hypot(1300, 55)))
    assert "A1" not in L.with_geometry
    assert L.adjacent("base", "A2")  # through A1, which now has no geometry


@pytest.mark.parametrize(
    "extra, message",
    [
        ("[collision]\nfoo = 1\n", r"collision\.foo: unknown key"),
        ('[collision]\n[[collision.link]]\nlink = "A9"\nshape = "capsule"\nradius_mm = 1\nto_mm = [1, 0, 0]\n',
         r"collision\.link\[0\]\.link: unknown link 'A9'"),
        ('[collision]\n[[collision.link]]\nlink = "A2"\nshape = "cone"\n', r"collision\.link\[0\]\.shape: must be one of"),
        ('[collision]\n[[collision.link]]\nlink = "A2"\nshape = "capsule"\nradius_mm = 0\nto_mm = [1, 0, 0]\n',
         r"radius_mm: must be positive"),
        ('[collision]\n[[collision.link]]\nlink = "A2"\nshape = "capsule"\nradius_mm = 10\n', r"collision\.link\[0\]\.to_mm: missing"),
        ('[collision]\n[[collision.link]]\nlink = "A2"\nshape = "cylinder"\nradius_mm = 10\nto_mm = [0, 0, 0]\n',
         r"a cylinder needs from_mm and to_mm apart"),
        ('[collision]\n[[collision.link]]\nlink = "A2"\nshape = "capsule"\nradius_mm = 10\nto_mm = [1, 0, 0]\nfile = "x.stl"\n',
         r"collision\.link\[0\]\.file: not used by shape 'capsule'"),
        ('[collision]\n[[collision.link]]\nlink = "A2"\nshape = "mesh"\nfile = "nowhere.stl"\n', r"mesh file not found"),
        ('[collision]\n[[collision.link]]\nlink = "A2"\nshape = "mesh"\nfile = "a2.txt"\n', r"must be a mesh file"),
        (('[collision]\n[[collision.link]]\nlink = "A2"\nshape = "none"\n[[collision.link]]\nlink = "A2"\nshape = "capsule"\n'
         'radius_mm = 10\nto_mm = [1, 0, 0]\n'), r"'none' and other shapes"),
        ('[collision]\nallow = [["A2"]]\n', r"collision\.allow\[0\]: must be a pair"),
        ('[collision]\nallow = [["A2", "A77"]]\n', r"collision\.allow\[0\]: unknown link 'A77'"),
        ('[collision]\nself_check = "some"\n', r"collision\.self_check: must be 'wrist', 'all' or 'none'"),
    ],
)
def test_robot_file_collision_errors(tmp_path, extra, message):
    with pytest.raises(RobotFileError, match=message):
        load_robot(_robot_variant(tmp_path, extra))


def test_mesh_link_and_capsule_link_agree(tmp_path):
    """The forearm as a capsule mesh gives the capsule's clearance within the mesh tolerance."""
    pytest.importorskip("fcl")
    trimesh = pytest.importorskip("trimesh")
    from postproc.collision import check_collisions, load_cell_geometry
    from postproc.collision.links import segment_pose

    r = 120.0
    a, b = np.zeros(3), np.array([1100.0, 0, -55])
    length = float(np.linalg.norm(b - a))
    count = 64
    mesh = trimesh.creation.capsule(height=length, radius=r, count=[count, count])
    mesh.apply_transform(segment_pose(a, b))
    mesh.export(tmp_path / "a3.stl")
    capsule = _robot_variant(tmp_path, f"""
[collision]
[[collision.link]]
link = "A3"
shape = "capsule"
radius_mm = {r}
to_mm = [1100, 0, -55]
""")
    (tmp_path / "m").mkdir()
    meshed = _robot_variant(tmp_path / "m", """
[collision]
[[collision.link]]
link = "A3"
shape = "mesh"
file = "../a3.stl"
""")
    cell = tmp_path / "cell.toml"
    cell.write_text('[[body]]\nname = "post"\nshape = "cylinder"\nradius_mm = 60\nlength_mm = 3000\nframe = [900, 600, 1500, 0, 0, 0]\n')
    geo = load_cell_geometry(cell)
    q = np.deg2rad(np.array([[a1, -90, 90, 0, 0, 0] for a1 in range(0, -50, -5)], dtype=np.float64))
    tol = r * (1 - math.cos(2 * math.pi / count)) + 1e-6  # vertices on the surface: faces lie inside by ≤ this
    kw = {"tool2flange": np.eye(4), "geometry": geo, "margin_mm": 0.0, "interpolation": "joint"}
    lines = np.arange(len(q))
    res_c = check_collisions(load_robot(capsule), q, lines, np.zeros(len(q), bool), **kw)
    res_m = check_collisions(load_robot(meshed), q, lines, np.zeros(len(q), bool), **kw)
    fin = np.isfinite(res_c.min_clearance_mm) & (res_c.min_clearance_mm > 0)
    assert fin.sum() >= 3
    d = res_m.min_clearance_mm[fin] - res_c.min_clearance_mm[fin]
    assert all(c == ("A3", "post") for c in res_c.closest)
    # the mesh lies inside the capsule: never nearer, farther by at most the tolerance
    # (-1e-4: fcl's GJK between two curved primitives converges to about 1e-5 mm)
    assert np.all(d >= -1e-4) and np.all(d <= tol)
    # the mesh penetrates where the capsule does
    assert {h.line for h in res_c.collisions} == {h.line for h in res_m.collisions} != set()
