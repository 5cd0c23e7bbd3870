"""Measurement files and the three-sphere pose; ISO 9283 helpers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from postproc.calibration import (
    cube_points,
    pose_accuracy,
    pose_from_spheres,
    read_errormap_csv,
    read_measurements,
)
from postproc.calibration import simulate as sim
from postproc.errors import InputError
from postproc.kinematics.frames import rotation_from_abc, transform

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "calibration"


def test_sample_files_read(kr125):
    m = read_measurements(SAMPLES / "kr125_meas.csv")
    assert len(m) == 50 and m.meta["robot"] == "kuka_kr125_2" and m.abc_deg is None
    assert np.allclose(m.meta_vector("tool_point_mm", 3), [40, 60, 250])
    assert m.lines[0] == 7  # five metadata lines and the header come first
    assert np.allclose(m.joints, np.deg2rad(m.joints_deg))
    p = read_measurements(SAMPLES / "kr125_poses_100mm.csv")
    assert p.abc_deg is not None and p.poses.shape == (200, 4, 4)
    e = read_errormap_csv(SAMPLES / "kr125_errormap.csv")
    assert e.commanded.shape == (125, 3) and np.allclose(e.abc_deg, [180, 0, 180])
    s = read_measurements(SAMPLES / "kr125_spheres.csv")
    assert s.abc_deg is not None and len(s) == 12


def test_pose_from_three_spheres():
    """Origin at sphere 1, z towards sphere 3, x perpendicular to z and the normal, towards sphere 2."""
    rng = np.random.default_rng(0)
    T = transform(rotation_from_abc(rng.uniform(-3, 3, (20, 3))), rng.uniform(-500, 500, (20, 3)))
    local = np.array([[0.0, 0, 0], [40.0, 0, 20.0], [0.0, 0, 60.0]])  # sphere 2 in the x–z plane, x > 0
    s = [T[:, :3, :3] @ v + T[:, :3, 3] for v in local]
    P = pose_from_spheres(*s)
    assert np.abs(P - T).max() < 1e-9
    # seed 002's construction from the geometry itself
    z = (s[2] - s[0]) / np.linalg.norm(s[2] - s[0], axis=1)[:, None]
    assert np.allclose(P[:, :3, 2], z)
    n = np.cross(s[1] - s[0], s[2] - s[0])
    assert np.allclose(np.einsum("ij,ij->i", P[:, :3, 0], n), 0) and np.allclose(np.einsum("ij,ij->i", P[:, :3, 0], z), 0)
    assert (np.einsum("ij,ij->i", P[:, :3, 0], s[1] - s[0]) > 0).all()
    with pytest.raises(InputError, match="collinear"):
        pose_from_spheres([0, 0, 0], [0, 0, 1], [0, 0, 2])


def test_sphere_file_gives_the_simulated_pose(kr125):
    spec = sim.load_spec(str(SAMPLES / "comet_errors.toml"))
    truth = sim.true_robot(kr125, spec)
    s = read_measurements(SAMPLES / "kr125_spheres.csv")
    T = truth.world_poses(s.joints, transform(None, truth.tool_point))
    assert np.abs(s.positions - T[:, :3, 3]).max() < 0.05  # 8 µm noise on the sphere centres
    R = rotation_from_abc(np.deg2rad(s.abc_deg))
    assert np.abs(R - T[:, :3, :3]).max() < 2e-3


def _csv(tmp_path, text, name="m.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_bad_measurement_files(tmp_path):
    head = "# robot: kuka_kr125_2\n\nid,a1,a2,a3,a4,a5,a6,x,y,z\n"
    ok = "1,0,-90,90,0,10,0,1,2,3\n"
    with pytest.raises(InputError, match=r"m.csv:5: column 'x': 'abc' is not a finite number"):
        read_measurements(_csv(tmp_path, head + ok + "2,0,-90,90,0,10,0,abc,2,3\n"))
    with pytest.raises(InputError, match="unknown column 'w'"):
        read_measurements(_csv(tmp_path, "a1,a2,a3,a4,a5,a6,x,y,z,w\n0,0,0,0,0,0,1,2,3,4\n"))
    with pytest.raises(InputError, match="missing columns a6"):
        read_measurements(_csv(tmp_path, "a1,a2,a3,a4,a5,x,y,z\n0,0,0,0,0,1,2,3\n"))
    with pytest.raises(InputError, match="all of a, b, c"):
        read_measurements(_csv(tmp_path, "# format: 2\na1,a2,a3,a4,a5,a6,x,y,z,a,b\n0,0,0,0,0,0,1,2,3,4,5\n"))
    with pytest.raises(InputError, match="no measurements"):
        read_measurements(_csv(tmp_path, "a1,a2,a3,a4,a5,a6,x,y,z\n"))
    with pytest.raises(InputError, match="cannot read"):
        read_measurements(tmp_path / "nope.csv")
    m = read_measurements(_csv(tmp_path, "A1,A2,A3,A4,A5,A6,X,Y,Z,temperature\n1,2,3,4,5,6,7,8,9,21.5\n"))
    assert m.temperature.tolist() == [21.5] and m.ids.tolist() == ["1"]
    with pytest.raises(InputError, match="one tool orientation"):
        read_errormap_csv(_csv(tmp_path, "# format: 2\nx,y,z,dx,dy,dz,a,b,c\n0,0,0,0,0,0,0,90,0\n1,0,0,0,0,0,0,80,0\n", "e.csv"))


def test_files_before_format_2_are_refused_with_the_conversion(tmp_path):
    """A tool point or orientation written in the old KUKA flange frame (X out) is never read silently."""
    rows = "id,a1,a2,a3,a4,a5,a6,x,y,z\n1,0,-90,90,0,10,0,1,2,3\n"
    with pytest.raises(InputError, match=r"# tool_point_mm: without '# format: 2'.*\(x, y, z\) of tool_point_mm -> \(-z, y, x\)"):
        read_measurements(_csv(tmp_path, "# tool_point_mm: 250, 60, -40\n" + rows))
    with pytest.raises(InputError, match=r"column 'a', column 'b', column 'c' without '# format: 2'"):
        read_errormap_csv(_csv(tmp_path, "x,y,z,dx,dy,dz,a,b,c\n0,0,0,0,0,0,0,90,0\n", "e.csv"))
    with pytest.raises(InputError, match="metadata format '1' is not supported"):
        read_measurements(_csv(tmp_path, "# format: 1\n" + rows))
    m = read_measurements(_csv(tmp_path, "# format: 2\n# tool_point_mm: 40, 60, 250\n" + rows))
    assert np.allclose(m.meta_vector("tool_point_mm", 3), [40, 60, 250])
    # joints and positions alone hold nothing in the flange frame: read without a format line
    assert len(read_measurements(_csv(tmp_path, rows))) == 1
    spec = "preset = \"comet\"\n[frame]\ntool_point_mm = [250, 60, -40]\n"
    with pytest.raises(InputError, match="format = 2 is required with frame.tool_point_mm"):
        sim.parse_spec(spec)
    assert sim.parse_spec("format = 2\n" + spec).tool_point_mm == (250.0, 60.0, -40.0)


def test_iso9283_cube_points_and_accuracy():
    P = cube_points([1000.0, 0.0, 800.0], 500.0)
    assert np.allclose(P[0], [1000, 0, 800])
    corners = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, 1], [-1, 1, 1]]) * 250.0 + P[0]
    diag = np.linalg.norm(corners[2] - corners[0])
    assert np.allclose(np.linalg.norm(P[1:] - corners, axis=1), 0.1 * diag)  # 10 % of the diagonal
    # all five on the diagonal plane through the edges (y−, z−) and (y+, z+)
    n = np.cross(corners[1] - corners[0], corners[3] - corners[0])
    assert np.allclose((P - corners[0]) @ n, 0)
    att = P + np.array([0.1, 0.0, 0.0]) + np.random.default_rng(0).normal(0, 0.01, (30, 5, 3))
    r = pose_accuracy(P, att)
    assert np.allclose(r["AP"], np.linalg.norm(att.mean(axis=0) - P, axis=1))
    assert np.all(np.abs(r["AP"] - 0.1) < 0.01) and np.all(r["RP"] > 0)
