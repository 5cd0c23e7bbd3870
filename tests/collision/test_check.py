"""check_collisions: meshes against primitives, the bounds against brute force, sampling, inputs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fcl")

import postproc.collision.check as cc
from postproc.collision import CellGeometry, check_collisions, load_cell_geometry
from postproc.errors import InputError
from postproc.kinematics import load_robot, pose_from_xyzabc
from postproc.pipeline import prepare

ROOT = Path(__file__).resolve().parents[2]
TOOL = pose_from_xyzabc([0, 0, 300, 0, -90, 0])


@pytest.fixture(scope="module")
def kr210():
    return load_robot("kuka_kr210_2")


def _cell(tmp_path: Path, text: str, name: str = "cell.toml") -> CellGeometry:
    p = tmp_path / name
    p.write_text(text)
    return load_cell_geometry(p)


def _sweep(n: int = 12) -> np.ndarray:
    """A1 from 10° to −80° with the arm stretched forward and the wrist bent."""
    a1 = np.linspace(10, -80, n)
    rows = [[a, -60 + 10 * math.sin(a / 20), 100, 20, 40 + 10 * math.cos(a / 15), 30] for a in a1]
    return np.deg2rad(np.asarray(rows, dtype=np.float64))


OBSTACLES = """
[[body]]
name = "floor"
shape = "plane"
[[body]]
name = "pillar"
shape = "{kind}"
{dims}
frame = [1300, 900, 1400, 0, 0, 0]
"""


@pytest.mark.parametrize(
    "kind, dims, mesh, tol",
    [
        ("box", "size_mm = [400, 300, 2800]", "box", 1e-6),
        ("cylinder", "radius_mm = 200\nlength_mm = 2800", "cylinder", 200 * (1 - math.cos(math.pi / 128)) + 1e-4),
    ],
)
def test_mesh_and_primitive_of_one_shape_agree(kr210, tmp_path, kind, dims, mesh, tol):
    trimesh = pytest.importorskip("trimesh")
    m = trimesh.creation.box((400, 300, 2800)) if mesh == "box" else trimesh.creation.cylinder(radius=200, height=2800, sections=128)
    m.export(tmp_path / "pillar.stl")
    prim = _cell(tmp_path, OBSTACLES.format(kind=kind, dims=dims), "prim.toml")
    meshed = _cell(tmp_path, OBSTACLES.format(kind="mesh", dims='file = "pillar.stl"'), "mesh.toml")
    q = _sweep()
    args = (kr210, q, np.arange(len(q)) + 1, np.zeros(len(q), bool))
    kw = {"tool2flange": TOOL, "margin_mm": 50.0}
    a = check_collisions(*args, geometry=prim, **kw)
    b = check_collisions(*args, geometry=meshed, **kw)
    clear = (a.min_clearance_mm > 1.0) & (b.min_clearance_mm > 1.0)
    assert clear.sum() >= 3 and (~clear).sum() >= 2  # the sweep passes by and through the pillar
    d = b.min_clearance_mm[clear] - a.min_clearance_mm[clear]
    assert np.all(d >= -1e-4) and np.all(d <= tol)  # an inscribed mesh is never nearer
    assert [h.line for h in a.collisions] == [h.line for h in b.collisions]
    assert {h.bodies for h in a.collisions} == {h.bodies for h in b.collisions}


def test_penetration_depth_of_primitives_and_meshes(kr210, tmp_path):
    trimesh = pytest.importorskip("trimesh")
    from tests.collision.test_known_answers import _clearance_cell

    q = np.deg2rad([0.0, -90, 90, 0, 0, 0])
    geo = load_cell_geometry(_clearance_cell(kr210, tmp_path, q, -20.0))
    r = check_collisions(kr210, q[None], [5], [False], tool2flange=np.eye(4), geometry=geo)
    (h,) = r.hits
    assert h.collision and h.distance_mm == pytest.approx(-20.0, abs=1e-6)
    assert r.min_clearance_mm[0] == pytest.approx(-20.0, abs=1e-6)
    trimesh.creation.box((300, 200, 100)).export(tmp_path / "box.stl")
    geo = load_cell_geometry(_clearance_cell(kr210, tmp_path, q, -20.0, mesh=True))
    r = check_collisions(kr210, q[None], [5], [False], tool2flange=np.eye(4), geometry=geo)
    (h,) = r.hits
    assert h.collision and h.distance_mm < 0 and r.stats["fcl_collide_calls"] >= 1


def test_bounds_skip_nothing_that_matters(kr210, tmp_path, monkeypatch):
    """The same answers when every bound is −inf (fcl asked about every pair at every sample)."""
    geo = load_cell_geometry(ROOT / "samples" / "collision" / "forearm_box.toml")
    geo2 = _cell(tmp_path, (ROOT / "samples" / "collision" / "forearm_box.toml").read_text() + """
[[body]]
name = "post"
shape = "capsule"
radius_mm = 80
length_mm = 2000
frame = [1500, -900, 1000, 0, 20, 0]
[[body]]
name = "ball"
shape = "sphere"
radius_mm = 150
frame = [600, -1800, 1900, 0, 0, 0]
""")
    q = np.vstack([_sweep(9), np.deg2rad([[30, -90, 90, 0, -100, 0], [-60, -90, 90, 0, 0, 0]])])
    lines = np.arange(len(q)) + 10
    cont = np.zeros(len(q), bool)
    cont[3:6] = True
    for g in (geo, geo2):
        kw = {"tool2flange": TOOL, "geometry": g, "margin_mm": 60.0, "step_mm": 20.0}
        fast = check_collisions(kr210, q, lines, cont, **kw)
        with monkeypatch.context() as mp:
            mp.setattr(cc, "_bounds", lambda model, frames, rows: np.full((len(rows), model.pair_a.size), -np.inf))
            slow = check_collisions(kr210, q, lines, cont, **kw)
        assert slow.stats["fcl_distance_calls"] == slow.samples * slow.stats["piece_pairs"]
        assert fast.stats["fcl_distance_calls"] < slow.stats["fcl_distance_calls"] / 4
        np.testing.assert_allclose(fast.min_clearance_mm, slow.min_clearance_mm, rtol=0, atol=1e-9)
        assert [(h.line, h.bodies, round(h.distance_mm, 9)) for h in fast.hits] == [
            (h.line, h.bodies, round(h.distance_mm, 9)) for h in slow.hits]
        assert fast.hits


def test_no_point_moves_more_than_the_step(kr210):
    """Between two samples of a motion no shape end point, no tool point moves more than step_mm."""
    geo = CellGeometry()
    tools = np.broadcast_to(TOOL, (2, 4, 4))
    model = cc._Model(kr210, geo, TOOL[None])
    q = np.deg2rad([[0, -90, 90, 0, 0, 0], [120, -30, 30, 200, -90, 300]])
    for step in (5.0, 20.0):
        qs, owner = cc._sample(kr210, model, q, np.array([False, False]), tools, step, "joint")
        assert owner.tolist() == [0] + [1] * (len(qs) - 1)
        path = np.vstack([q[:1], qs[1:]])
        fr = kr210.fk_frames(path)
        fr["base"] = np.broadcast_to(np.eye(4), (len(path), 4, 4))
        worst = 0.0
        for p in model.pieces:
            a, b, _r = p.capsule_in_frame()
            for pt in (a, b, (a + b) / 2):
                w = fr[p.frame][:, :3, :3] @ pt + fr[p.frame][:, :3, 3]
                worst = max(worst, np.linalg.norm(np.diff(w, axis=0), axis=1).max())
        assert 0.25 * step < worst <= step  # a bound: conservative, but not wildly


def test_continuous_motions_follow_the_tcp_line(kr210):
    T0 = pose_from_xyzabc([1800, -400, 900, 0, 90, 0]) @ np.linalg.inv(TOOL)
    T1 = pose_from_xyzabc([1500, 600, 1300, 30, 70, 10]) @ np.linalg.inv(TOOL)
    q = np.stack([kr210.ik(T0)[0], kr210.ik(T1)[0]])
    model = cc._Model(kr210, CellGeometry(), TOOL[None])
    tools = np.broadcast_to(TOOL, (2, 4, 4))
    qs, _owner = cc._sample(kr210, model, q, np.array([False, True]), tools, 5.0, "auto")
    tcp = kr210.fk(qs) @ TOOL
    p0, p1 = (kr210.fk(q) @ TOOL)[:, :3, 3]
    d = tcp[:, :3, 3] - p0
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    off_line = np.linalg.norm(d - (d @ u)[:, None] * u, axis=1)
    assert len(qs) > 100 and off_line.max() < 1e-6
    along = d @ u
    assert np.all(np.diff(along[1:]) > 0)  # monotonic along the line
    # joint interpolation of the same motion leaves the line
    qj, _ = cc._sample(kr210, model, q, np.array([False, True]), tools, 5.0, "joint")
    dj = (kr210.fk(qj) @ TOOL)[:, :3, 3] - p0
    assert np.linalg.norm(dj - (dj @ u)[:, None] * u, axis=1).max() > 10.0


def test_tool_per_motion(kr210, tmp_path):
    """The default tool follows tool2flange of each motion: only the long tool reaches the box."""
    geo = _cell(tmp_path, '[[body]]\nname = "box"\nshape = "box"\nsize_mm = [200, 200, 200]\nframe = [2300, 0, 1945, 0, 0, 0]\n')
    q = np.deg2rad([[0, -90, 90, 0, 0, 0]] * 4)
    short, long_ = pose_from_xyzabc([0, 0, 300, 0, -90, 0]), pose_from_xyzabc([0, 0, 700, 0, -90, 0])
    tools = np.stack([short, long_, short, long_])
    r = check_collisions(kr210, q, [1, 2, 3, 4], [False] * 4, tool2flange=tools, geometry=geo)
    assert [(h.line, h.bodies) for h in r.collisions] == [(2, ("tool", "box")), (4, ("tool", "box"))]
    # flange at X 1680, box face at X 2200: the short tool ends 220 mm before it
    r = check_collisions(kr210, q, [1, 2, 3, 4], [False] * 4, tool2flange=tools, geometry=geo, margin_mm=250.0)
    found = {(h.line, h.bodies): h for h in r.hits}
    assert found[(1, ("tool", "box"))].distance_mm == pytest.approx(2200 - 1680 - 300, abs=1e-6)
    assert not found[(1, ("tool", "box"))].collision and found[(2, ("tool", "box"))].collision


def test_nan_rows_empty_paths_and_no_pairs(kr210, tmp_path):
    geo = _cell(tmp_path, '[[body]]\nname = "floor"\nshape = "plane"\n')
    q = np.deg2rad([[0, -90, 90, 0, 0, 0], [np.nan] * 6, [10, -90, 90, 0, 0, 0]])
    r = check_collisions(kr210, q, [1, 2, 3], [False, True, True], tool2flange=TOOL, geometry=geo)
    assert np.isnan(r.min_clearance_mm[1]) and np.isfinite(r.min_clearance_mm[[0, 2]]).all()
    assert r.samples == 2  # the motion after a NaN row is its target only
    empty = check_collisions(kr210, np.zeros((0, 6)), [], [], tool2flange=TOOL, geometry=geo)
    assert empty.min_clearance_mm.shape == (0,) and empty.hits == () and empty.samples == 0
    lonely = check_collisions(kr210, q[:1], [1], [False], tool2flange=np.eye(4),
                              geometry=CellGeometry(), margin_mm=0.0)
    assert lonely.pairs and np.isfinite(lonely.min_clearance_mm[0])  # self pairs only
    none = load_robot(kr210.path)
    r = check_collisions(none, q[:1], [1], [False], tool2flange=np.eye(4), geometry=_cell(tmp_path, 'allow = [["*", "*"]]\n'))
    assert r.pairs == () and r.min_clearance_mm[0] == np.inf and r.closest == (None,)


@pytest.mark.parametrize(
    "kw, message",
    [
        ({"joints": np.zeros((2, 5))}, r"joints must have shape \(N, 6\)"),
        ({"lines": [1]}, r"lines must have shape \(2,\)"),
        ({"continuous": [True]}, r"continuous must have shape \(2,\)"),
        ({"tool2flange": np.eye(3)}, r"tool2flange must be \(4, 4\) or \(2, 4, 4\)"),
        ({"margin_mm": -1.0}, r"margin_mm must be a finite number >= 0"),
        ({"step_mm": 0.0}, r"step_mm must be a positive number"),
        ({"interpolation": "spline"}, r"interpolation must be 'auto' or 'joint'"),
    ],
)
def test_inputs_are_checked(kr210, kw, message):
    args = {"joints": np.zeros((2, 6)), "lines": [1, 2], "continuous": [False, False], "tool2flange": np.eye(4),
                "geometry": CellGeometry(), "margin_mm": 5.0, "step_mm": 5.0, "interpolation": "auto"}
    args.update(kw)
    with pytest.raises(InputError, match=message):
        check_collisions(kr210, args.pop("joints"), args.pop("lines"), args.pop("continuous"), **args)


def test_cone_spiral_cell_is_clear():
    robot, tp, cfg = prepare(ROOT / "samples" / "cone_spiral.src", "kuka_kr210_2")
    tools = np.stack([pose_from_xyzabc(f.as_array()) for f in tp.tools])[tp.tool_id]
    geo = load_cell_geometry(ROOT / "samples" / "collision" / "cone_spiral_cell.toml")
    r = check_collisions(robot, cfg.joints, tp.line, tp.continuous, tool2flange=tools, geometry=geo)
    assert r.hits == ()
    i = int(np.nanargmin(r.min_clearance_mm))
    # the punch tip 12 mm deep (robot Z 288) over the table top (Z 200): 88 mm less the tilted end face
    assert r.closest[i] == ("tool", "table") and 87.5 < r.min_clearance_mm[i] < 88.0
    assert ("tool", "sheet") not in r.pairs and ("base", "floor") not in r.pairs
    assert r.samples >= len(tp)


def test_tool_as_mesh_bodies_and_at_the_tcp(kr210, tmp_path):
    """A tool given as a cylinder mesh on the flange and a sphere at the TCP, against the default tool."""
    trimesh = pytest.importorskip("trimesh")
    from postproc.collision.links import segment_pose

    m = trimesh.creation.cylinder(radius=20, height=300, sections=128)
    m.apply_transform(segment_pose([0, 0, 0], [0, 0, 300]))  # along the flange axis
    m.export(tmp_path / "punch.stl")
    # at home the flange is at X 1680, the TCP at X 1980 (Z 1945); the box face at X 1950
    box = '[[body]]\nname = "box"\nshape = "box"\nsize_mm = [200, 200, 200]\nframe = [2050, 0, 1945, 0, 0, 0]\n'
    default = _cell(tmp_path, box, "default.toml")
    meshed = _cell(tmp_path, "format = 2\n" + box + """
[[tool.body]]
name = "punch"
shape = "mesh"
file = "punch.stl"
[[tool.body]]
name = "ball"
shape = "sphere"
radius_mm = 10
parent = "tcp"
""", "meshed.toml")
    q = np.deg2rad([[0, -90, 90, 0, 0, 0]])
    kw = {"tool2flange": TOOL, "margin_mm": 0.0}
    a = check_collisions(kr210, q, [1], [False], geometry=default, **kw)
    b = check_collisions(kr210, q, [1], [False], geometry=meshed, **kw)
    (h,) = a.collisions
    assert h.bodies == ("tool", "box") and h.distance_mm == pytest.approx(-30.0, abs=1e-6)
    found = {h.bodies: h for h in b.collisions}
    assert set(found) == {("punch", "box"), ("ball", "box")}
    assert found[("ball", "box")].distance_mm == pytest.approx(-40.0, abs=1e-6)  # centre 30 mm in, r 10
    assert found[("punch", "box")].distance_mm < 0
    assert ("A5", "punch") not in b.pairs and ("punch", "ball") not in b.pairs and ("A3", "ball") in b.pairs
