"""The flange frame as the controller has it (docs/conventions.md): these fail if it is flipped again.

KUKA's $FLANGE (an all-zero $TOOL) has Z out of the flange, so a 6-axis KUKA arm at home shows
{A 0, B 90, C 0}, and a tool taught along the flange axis as {X 0, Y 0, Z L, A 0, B -90, C 0}
puts the TCP L mm out along it with its X axis (KUKA's working direction) pointing the same way.
The published descriptions behind it are checked in test_urdf_reference.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from postproc.cli import main
from postproc.kinematics import list_robots, load_robot, pose_from_xyzabc, xyzabc_from_pose

KUKA_ARMS = [r for r in list_robots() if r.startswith("kuka_") and load_robot(r).n_axes == 6]


def test_the_library_has_the_kuka_arms() -> None:
    assert len(KUKA_ARMS) >= 8


@pytest.mark.parametrize("rid", KUKA_ARMS)
def test_kuka_home_with_the_null_tool_shows_b_90(rid: str) -> None:
    robot = load_robot(rid)
    T = robot.fk(robot.home_rad)
    np.testing.assert_allclose(xyzabc_from_pose(T)[3:], [0.0, 90.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(T[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)  # Z out of the flange, forwards
    # the flange axis continues the forearm at home: the wrist centre lies behind the flange on it
    wrist = robot.fk_frames(robot.home_rad)["A5"][:3, 3]
    assert np.allclose(np.cross(T[:3, 3] - wrist, T[:3, 2]), 0.0, atol=1e-9)


@pytest.mark.parametrize("rid", KUKA_ARMS)
def test_a_tool_taught_with_b_minus_90_lies_along_the_flange_axis(rid: str) -> None:
    robot = load_robot(rid)
    q = np.deg2rad([20.0, -70.0, 100.0, 30.0, 40.0, -50.0])
    F = robot.fk(q)
    tcp = F @ pose_from_xyzabc([0.0, 0.0, 250.0, 0.0, -90.0, 0.0])
    np.testing.assert_allclose(tcp[:3, 3], F[:3, 3] + 250.0 * F[:3, 2], atol=1e-9)
    np.testing.assert_allclose(tcp[:3, 0], F[:3, 2], atol=1e-12)  # tool X (working direction) = flange Z


def test_kr6_home_numbers_of_the_issue() -> None:
    kr6 = load_robot("kuka_kr6_r700_sixx")
    np.testing.assert_allclose(xyzabc_from_pose(kr6.fk(kr6.home_rad)), [470, 0, 750, 0, 90, 0], atol=1e-9)
    tcp = kr6.fk(kr6.home_rad) @ pose_from_xyzabc([0, 0, 250, 0, -90, 0])
    np.testing.assert_allclose(xyzabc_from_pose(tcp), [720, 0, 750, 0, 0, 0], atol=1e-9)


def test_kr180_pa_flange_points_down_with_x_backwards() -> None:
    pa = load_robot("kuka_kr180_r3200_pa")
    T = pa.fk(pa.home_rad)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(T[:3, 0], [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(np.abs(xyzabc_from_pose(T)[3:]), [180, 0, 180], atol=1e-9)


@pytest.mark.parametrize("rid", ["abb_irb140", "abb_irb2400_10", "abb_irb4600_60_205"])
def test_abb_tool0_has_z_out_of_the_flange(rid: str) -> None:
    robot = load_robot(rid)
    T = robot.fk(np.zeros(6))
    np.testing.assert_allclose(T[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)


def test_cli_fk_prints_the_controller_frame(capsys) -> None:
    assert main(["fk", "kuka_kr6_r700_sixx", "0", "-90", "90", "0", "0", "0"]) == 0
    out = capsys.readouterr().out
    assert "flange  {X 470.0000, Y 0.0000, Z 750.0000, A 0.0000, B 90.0000, C 0.0000}" in out
    assert "-0.0000" not in out


def test_robot_file_format_1_is_refused_with_the_conversion(tmp_path) -> None:
    from postproc.errors import InputError
    from postproc.resources import robots_dir

    text = (robots_dir() / "kuka_kr6_r700_sixx.toml").read_text().replace("format = 2", "format = 1")
    (tmp_path / "kuka_kr6_r700_sixx.toml").write_text(text)
    with pytest.raises(InputError, match=r"format 1 is no longer read.*flange_abc_deg \[0, -90, 0\] -> \[0, 0, 0\]"):
        load_robot(tmp_path / "kuka_kr6_r700_sixx.toml")
