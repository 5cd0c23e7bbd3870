"""Reading force logs; the frames a log can be in (tool, robot base, workpiece), moments at the flange."""

from __future__ import annotations

import numpy as np
import pytest

from postproc.dynamics import ForceLog, read_force_log, torque_series
from postproc.dynamics.series import base_transforms
from postproc.errors import InputError
from tests.dynamics.helpers import FORCES, SPIRAL_LINES, cone, cone_series


def _write(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_columns_case_insensitive_time_units_and_order(tmp_path):
    p = _write(tmp_path, "FZ [N], Time (s),fx,Fy,  comment\n3,0.0,1,2,a\n6,0.5,4,5,b\n")
    log = read_force_log(p)
    np.testing.assert_allclose(log.t, [0.0, 0.5])
    np.testing.assert_allclose(log.force, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_allclose(log.moment, 0.0)
    assert not log.has_moments and log.frame == "tool"


def test_moments_optional_and_semicolons(tmp_path):
    p = _write(tmp_path, "t;fx;fy;fz;MX;mz\n0;1;2;3;0.5;0.25\n0.02;1;2;3;0.5;0.25\n")
    log = read_force_log(p, frame="base")
    np.testing.assert_allclose(log.moment, [[0.5, 0.0, 0.25]] * 2)
    assert log.has_moments and log.frame == "base"


@pytest.mark.parametrize(
    "text, words",
    [
        ("t,fx,fy\n0,1,2\n1,1,2\n", ["missing column", "fz"]),
        ("fx,fy,fz\n1,2,3\n1,2,3\n", ["missing column", "t"]),
        ("t,time,fx,fy,fz\n0,0,1,2,3\n1,1,1,2,3\n", ["both give t"]),
        ("t,fx,fy,fz\n0,1,2,3\n0.02,1,abc,3\n", ["row 3", "fy", "abc"]),
        ("t,fx,fy,fz\n0,1,2,3\n0,1,2,3\n", ["increase strictly", "sample 2"]),
        ("t,fx,fy,fz\n0,1,2,3\n", ["at least 2 samples"]),
        ("t,fx,fy,fz\n0,1,2,3\n1,nan,2,3\n", ["row 3", "fx"]),
        ("", ["not a CSV"]),
    ],
)
def test_malformed_logs_are_input_errors(tmp_path, text, words):
    with pytest.raises(InputError) as exc:
        read_force_log(_write(tmp_path, text))
    for w in words:
        assert w in exc.value.message, exc.value.message


def test_missing_file_and_bad_frame(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_force_log(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="force frame"):
        ForceLog(np.arange(2.0), np.zeros((2, 3)), np.zeros((2, 3)), frame="world")


def test_sample_log_is_what_the_issue_asks_for():
    """50 Hz, 400-900 N (± the 3 % anisotropy and the noise) along the tool axis, growing with depth."""
    log = read_force_log(FORCES)
    assert np.allclose(np.diff(log.t), 0.02)
    fx = log.force[:, 0]
    assert 390.0 < fx.min() < 430.0 and 880.0 < fx.max() < 940.0
    first, last = fx[:100].mean(), fx[-100:].mean()
    assert first < 460.0 and last > 860.0
    assert np.hypot(log.force[:, 1], log.force[:, 2]).mean() > 0.25 * fx.mean()  # tangential components


def test_tool_frame_axial_force_points_down_in_the_robot_base():
    """The punch points down (BASE C 180, tool X along +Z of BASE): a pure axial force in the
    tool frame is a downward force in the robot base frame, within the B tilt of 0.36-0.51°."""
    robot, toolpath, _, timing = cone()
    t = np.arange(0.0, 40.0, 0.5)
    log = ForceLog(t, np.c_[np.full(len(t), 800.0), np.zeros((len(t), 2))], np.zeros((len(t), 3)), "tool")
    s = torque_series(robot, toolpath, timing, log, mode="fraction", lines=SPIRAL_LINES)
    np.testing.assert_allclose(s.wrench[:, 2], -800.0, atol=0.05)
    assert np.hypot(s.wrench[:, 0], s.wrench[:, 1]).max() < 800.0 * np.sin(np.radians(0.52))
    # the workpiece is straight in front of the robot: a downward push loads A2 and A3, not A1
    assert np.abs(s.tau[:, 0]).max() < 0.05 * np.abs(s.tau[:, 1]).min()


def test_the_same_forces_in_three_frames_give_the_same_torques():
    robot, toolpath, _, timing = cone()
    s = cone_series()
    log = s.log
    kept = s.alignment.kept
    base_log = ForceLog(log.t[kept], s.wrench[:, :3], s.wrench[:, 3:], "base")
    sb = torque_series(robot, toolpath, timing, base_log, mode="fraction", lines=SPIRAL_LINES)
    np.testing.assert_allclose(sb.tau, s.tau, atol=1e-9)
    R = base_transforms(toolpath)[0][:3, :3]  # robot base <- workpiece BASE
    wp_log = ForceLog(log.t[kept], s.wrench[:, :3] @ R, s.wrench[:, 3:] @ R, "workpiece")
    sw = torque_series(robot, toolpath, timing, wp_log, mode="fraction", lines=SPIRAL_LINES)
    np.testing.assert_allclose(sw.tau, s.tau, atol=1e-9)
    # and reading the tool-frame numbers as if they were in the base frame is far off
    wrong = torque_series(robot, toolpath, timing, log.with_frame("base"), mode="fraction", lines=SPIRAL_LINES)
    assert np.abs(wrong.tau - s.tau)[:, :3].max() > 0.5 * np.abs(s.tau[:, :3]).max()


def test_moments_about_the_flange_are_moved_to_the_tcp():
    robot, toolpath, _, timing = cone()
    s = cone_series()
    rng = np.random.default_rng(9)
    t = s.log.t[s.alignment.kept]
    f = s.wrench[:, :3]
    m_flange = rng.normal(0.0, 20.0, f.shape)
    at_flange = ForceLog(t, f, m_flange, "base", moments_at="flange", has_moments=True)
    sf = torque_series(robot, toolpath, timing, at_flange, mode="fraction", lines=SPIRAL_LINES)
    r = (s.flange[:, :3, 3] - s.tcp[:, :3, 3]) / 1000.0
    m_tcp = m_flange + np.cross(r, f)
    at_tcp = ForceLog(t, f, m_tcp, "base", moments_at="tcp", has_moments=True)
    st = torque_series(robot, toolpath, timing, at_tcp, mode="fraction", lines=SPIRAL_LINES)
    np.testing.assert_allclose(sf.tau, st.tau, atol=1e-9)
    np.testing.assert_allclose(sf.wrench[:, 3:], m_tcp, atol=1e-9)
    # the tangential forces (up to 300 N) on the 300 mm punch: up to 90 N·m about the flange
    assert np.abs(np.cross(r, f)).max() > 50.0
