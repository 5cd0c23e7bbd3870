"""Hand-built cells with known answers: the forearm hits a box at a known line; a clearance of
6 mm passes a 5 mm margin and fails a 7 mm one; a tool folded back against the forearm."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fcl")

from postproc.collision import check_collisions, load_cell_geometry
from postproc.kinematics import load_robot, pose_from_xyzabc, xyzabc_from_pose
from postproc.pipeline import prepare

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "samples" / "collision"
# default forearm radius of the KR 210-2: 3.5 % of the chain length base to flange (links.py)
FOREARM_R = 0.035 * (750 + 350 + 1250 + math.hypot(1100, 55) + 230)


@pytest.fixture(scope="module")
def kr210():
    return load_robot("kuka_kr210_2")


def _deg(rows):
    return np.deg2rad(np.asarray(rows, dtype=np.float64))


def _cell(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "cell.toml"
    p.write_text(text)
    return p


def test_forearm_hits_the_box_at_the_known_line():
    robot, tp, cfg = prepare(SAMPLES / "forearm_box.src", "kuka_kr210_2")
    tools = np.stack([pose_from_xyzabc(f.as_array()) for f in tp.tools])[tp.tool_id]
    geo = load_cell_geometry(SAMPLES / "forearm_box.toml")
    res = check_collisions(robot, cfg.joints, tp.line, tp.continuous, tool2flange=tools, geometry=geo)
    assert [h.line for h in res.hits] == [13, 14, 15]
    assert all(h.bodies == ("A3", "box") and h.collision and h.distance_mm < 0 for h in res.hits)
    # the first finding is on the motion A1 -30 -> -40, whose target is line 13
    assert tp.line[res.hits[0].index] == 13 and math.isclose(np.rad2deg(cfg.joints[res.hits[0].index, 0]), -40.0)
    # at A1 = -30 (line 11) the forearm clears the cube's nearest edge by 850 sin 15° − 50 cos 15° − r
    expected = 850 * math.sin(math.radians(15)) - 50 * math.cos(math.radians(15)) - FOREARM_R
    i11 = int(np.flatnonzero(tp.line == 11)[0])
    assert res.min_clearance_mm[i11] == pytest.approx(expected, abs=1e-4)
    assert res.closest[i11] == ("A3", "box")
    # the contact point lies on the box (the cube 900 mm out at 45°, faces ±50 mm)
    p = np.asarray(res.hits[0].point)
    u = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4)])
    assert abs(p[:2] @ u - 900) <= 50 + 1e-6 and abs(p[2] - 1972.5) <= 50 + 1e-6


def test_forearm_contact_begins_at_the_computed_angle(kr210, tmp_path):
    """Static poses around the contact angle d: 850 sin d − 50 cos d = r (A1 = −(45° − d))."""
    from scipy.optimize import brentq

    d = brentq(lambda x: 850 * math.sin(x) - 50 * math.cos(x) - FOREARM_R, 0.01, 0.5)
    a1 = -(45.0 - math.degrees(d))
    geo = load_cell_geometry(SAMPLES / "forearm_box.toml")
    q = _deg([[a1 + 0.05, -90, 90, 0, 0, 0], [a1 - 0.05, -90, 90, 0, 0, 0]])
    tool = pose_from_xyzabc([0, 0, 300, 0, -90, 0])
    for row, inside in ((0, False), (1, True)):
        r = check_collisions(kr210, q[row : row + 1], [1], [False], tool2flange=tool, geometry=geo, margin_mm=0.0)
        assert bool(r.collisions) is inside
        assert abs(r.min_clearance_mm[0]) < 1.0  # 0.05° at 900 mm is 0.8 mm


def _clearance_cell(kr210, tmp_path: Path, q, gap: float, mesh: bool = False) -> Path:
    """A 300 × 200 × 100 box parallel to the forearm, ``gap`` mm above its capsule's surface."""
    fr = kr210.fk_frames(q)
    T3 = fr["A3"]
    a = T3[:3, 3]
    b = fr["A4"][:3, 3]
    u = (b - a) / np.linalg.norm(b - a)
    y = T3[:3, 1]
    n = np.cross(u, y)
    n = n if n[2] > 0 else -n
    R = np.column_stack([u, np.cross(n, u), n])
    centre = (a + b) / 2 - 0.1 * (b - a) + n * (FOREARM_R + gap + 50.0)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, centre
    frame = ", ".join(f"{v:.12f}" for v in xyzabc_from_pose(T))
    if mesh:
        import trimesh

        trimesh.creation.box((300, 200, 100)).export(tmp_path / "box.stl")
        body = 'shape = "mesh"\nfile = "box.stl"'
    else:
        body = 'shape = "box"\nsize_mm = [300, 200, 100]'
    return _cell(tmp_path, f'[[body]]\nname = "box"\n{body}\nframe = [{frame}]\n')


@pytest.mark.parametrize("mesh", [False, True])
def test_clearance_of_6_mm_passes_5_and_fails_7(kr210, tmp_path, mesh):
    if mesh:
        pytest.importorskip("trimesh")
    q = _deg([0, -90, 90, 0, 0, 0])
    geo = load_cell_geometry(_clearance_cell(kr210, tmp_path, q, 6.0, mesh))
    # a PTP that ends in the pose (A1 -20° -> 0°: the box is closest at the target)
    path = np.vstack([_deg([-20, -90, 90, 0, 0, 0]), q])
    kw = {"tool2flange": np.eye(4), "geometry": geo}
    ok = check_collisions(kr210, path, [1, 2], [False, False], margin_mm=5.0, **kw)
    assert ok.hits == () and ok.min_clearance_mm[1] == pytest.approx(6.0, abs=1e-6)
    assert ok.closest[1] == ("A3", "box")
    bad = check_collisions(kr210, path, [1, 2], [False, False], margin_mm=7.0, **kw)
    assert len(bad.hits) == 1
    h = bad.hits[0]
    assert (h.line, h.bodies, h.collision) == (2, ("A3", "box"), False)
    assert h.distance_mm == pytest.approx(6.0, abs=1e-6)


def test_tool_folded_back_against_the_forearm(kr210, tmp_path):
    """A5 = 120°: a long capsule tool against the forearm, distance from independent geometry."""
    r_tool = 30.0
    geo = load_cell_geometry(_cell(tmp_path, f"""format = 2
[[tool.body]]
name = "lance"
shape = "capsule"
radius_mm = {r_tool}
length_mm = 1000
frame = [0, 0, 500, 0, 0, 0]
"""))
    q = _deg([0, -90, 90, 0, 120, 0])
    res = check_collisions(kr210, q[None], [7], [False], tool2flange=np.eye(4), geometry=geo, margin_mm=1000.0)
    fr = kr210.fk_frames(q)
    a, b = fr["A3"][:3, 3], fr["A4"][:3, 3]  # the forearm segment
    F = fr["flange"]
    s = np.linspace(0.0, 1000.0, 200001)
    tool_axis = F[:3, 3] + s[:, None] * F[:3, 2]  # along the flange Z axis, out of the flange
    t = np.clip((tool_axis - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    ref = np.linalg.norm(tool_axis - (a + t[:, None] * (b - a)), axis=1).min() - FOREARM_R - r_tool
    found = {h.bodies: h for h in res.hits}
    assert found[("A3", "lance")].distance_mm == pytest.approx(ref, abs=1e-3)
    assert ("A5", "lance") not in found  # adjacent through A6
    assert res.min_clearance_mm[0] == pytest.approx(min(h.distance_mm for h in res.hits))


def test_allowed_pair_is_skipped(tmp_path):
    text = (SAMPLES / "forearm_box.toml").read_text()
    cell = _cell(tmp_path, 'allow = [["A*", "box"]]\n' + text)
    robot, tp, cfg = prepare(SAMPLES / "forearm_box.src", "kuka_kr210_2")
    res = check_collisions(robot, cfg.joints, tp.line, tp.continuous, tool2flange=pose_from_xyzabc([0, 0, 300, 0, -90, 0]),
                           geometry=load_cell_geometry(cell))
    assert res.hits == ()
    assert not any(a.startswith("A") and b == "box" for a, b in res.pairs)
    assert ("tool", "box") in res.pairs  # the pattern names links only
