"""τ = Jᵀ·w against an independent computation: finite differences of virtual work."""

from __future__ import annotations

import numpy as np
import pytest

from postproc.dynamics import joint_torques, move_wrench, rotate_wrench, torque_stats
from postproc.dynamics.series import tcp_jacobians
from postproc.kinematics import load_robot, pose_from_xyzabc
from tests.dynamics.helpers import cone_series, skew_vec

ROBOTS = ("kuka_kr210_2", "kuka_kr6_r700_sixx", "abb_irb460")  # a palletizer too: 4 axes
# a tool with an offset in every direction and a rotation, so that no term vanishes
TOOL = pose_from_xyzabc([180.0, -40.0, 260.0, 30.0, -20.0, 10.0])


def _tcp(robot, q):
    return robot.fk(q) @ TOOL


def _random_joints(robot, m, seed):
    rng = np.random.default_rng(seed)
    lo, hi = robot.limits_rad[:, 0], robot.limits_rad[:, 1]
    q = lo + (hi - lo) * (0.1 + 0.8 * rng.random((m, robot.n_axes)))
    return q


@pytest.mark.parametrize("rid", ROBOTS)
def test_pure_force_is_virtual_work_of_the_tcp_position(rid):
    """τ_j = f · ∂p/∂q_j (p the TCP position in metres), by central differences."""
    robot = load_robot(rid)
    q = _random_joints(robot, 40, 1)
    f = np.random.default_rng(2).normal(0.0, 500.0, (40, 3))
    w = np.c_[f, np.zeros((40, 3))]
    tau = joint_torques(robot.jacobian(q, tcp=TOOL), w)
    h = 1e-6
    fd = np.empty_like(tau)
    for j in range(robot.n_axes):
        dq = np.zeros(robot.n_axes)
        dq[j] = h
        dp = (_tcp(robot, q + dq)[:, :3, 3] - _tcp(robot, q - dq)[:, :3, 3]) / (2 * h) / 1000.0  # m/rad
        fd[:, j] = np.einsum("mi,mi->m", f, dp)
    np.testing.assert_allclose(tau, fd, atol=1e-5 * np.abs(fd).max())
    assert np.abs(tau).max() > 100.0  # the test has teeth: torques of hundreds of N·m


@pytest.mark.parametrize("rid", ROBOTS)
def test_pure_moment_is_virtual_work_of_the_tcp_rotation(rid):
    """τ_j = m · ω_j, ω_j the rotation of the TCP frame per radian of axis j, by differences."""
    robot = load_robot(rid)
    q = _random_joints(robot, 40, 3)
    m = np.random.default_rng(4).normal(0.0, 50.0, (40, 3))
    w = np.c_[np.zeros((40, 3)), m]
    tau = joint_torques(robot.jacobian(q, tcp=TOOL), w)
    h = 1e-6
    R = _tcp(robot, q)[:, :3, :3]
    fd = np.empty_like(tau)
    for j in range(robot.n_axes):
        dq = np.zeros(robot.n_axes)
        dq[j] = h
        dR = (_tcp(robot, q + dq)[:, :3, :3] - _tcp(robot, q - dq)[:, :3, :3]) / (2 * h)
        omega = skew_vec(dR @ np.swapaxes(R, 1, 2))
        fd[:, j] = np.einsum("mi,mi->m", m, omega)
    np.testing.assert_allclose(tau, fd, atol=1e-6 * np.abs(fd).max())


def test_full_wrench_superposes_and_is_vectorized():
    robot = load_robot("kuka_kr210_2")
    q = _random_joints(robot, 7, 5)
    w = np.random.default_rng(6).normal(0.0, 100.0, (7, 6))
    J = robot.jacobian(q, tcp=TOOL)
    tau = joint_torques(J, w)
    one_by_one = np.array([J[i].T @ np.r_[w[i, :3] / 1000.0, w[i, 3:]] for i in range(7)])
    np.testing.assert_allclose(tau, one_by_one, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(tau, joint_torques(J, np.c_[w[:, :3], 0 * w[:, 3:]]) + joint_torques(J, np.c_[0 * w[:, :3], w[:, 3:]]))


def test_moving_the_moment_is_the_lever_rule():
    f = np.array([[0.0, 0.0, -1000.0]])
    # 1 kN down, 0.5 m in front (+x) of the new reference point: r × f = +500 N·m about y
    w = np.c_[f, np.zeros((1, 3))]
    moved = move_wrench(w, from_mm=[500.0, 0.0, 0.0], to_mm=[0.0, 0.0, 0.0])
    np.testing.assert_allclose(moved[0], [0, 0, -1000.0, 0.0, 500.0, 0.0])
    back = move_wrench(moved, from_mm=[0.0, 0.0, 0.0], to_mm=[500.0, 0.0, 0.0])
    np.testing.assert_allclose(back, w, atol=1e-12)


def test_flange_jacobian_without_moving_the_moment_is_wrong():
    """The sample's torques, taken with the flange Jacobian and the wrench about the TCP:
    wrong on the wrist axes by more than half (the 300 mm punch is their lever); moving the
    moment to the flange first gives the TCP result again."""
    s = cone_series()
    from tests.dynamics.helpers import cone

    robot = cone()[0]
    wrong = joint_torques(robot.jacobian(s.q), s.wrench)
    err = np.abs(wrong - s.tau).max(axis=0) / np.abs(s.tau).max(axis=0).clip(1e-9)
    assert err[3] > 0.5 and err[4] > 0.5, err  # A4, A5: 57 % of the peak
    assert err[1] > 0.03 and err[2] > 0.05, err  # A2 4 %, A3 7 %
    fixed = joint_torques(robot.jacobian(s.q), move_wrench(s.wrench, s.tcp[:, :3, 3], s.flange[:, :3, 3]))
    np.testing.assert_allclose(fixed, s.tau, atol=1e-9)


def test_rotate_wrench_matches_a_loop_and_stats():
    R = pose_from_xyzabc(np.array([[0, 0, 0, 30, 10, -70], [0, 0, 0, -120, 45, 5]]))[:, :3, :3]
    w = np.arange(12.0).reshape(2, 6)
    out = rotate_wrench(R, w)
    for i in range(2):
        np.testing.assert_allclose(out[i], np.r_[R[i] @ w[i, :3], R[i] @ w[i, 3:]])
    np.testing.assert_allclose(rotate_wrench(R[0], w), np.c_[w[:, :3] @ R[0].T, w[:, 3:] @ R[0].T])
    st = torque_stats(np.array([[-2.0, 1.0], [3.0, 0.5]]))
    np.testing.assert_allclose(st["min"], [-2, 0.5])
    np.testing.assert_allclose(st["max"], [3, 1])
    np.testing.assert_allclose(st["range"], [5, 0.5])
    np.testing.assert_allclose(st["peak"], [3, 1])


def test_tcp_jacobians_per_tool():
    robot = load_robot("kuka_kr210_2")
    q = _random_joints(robot, 6, 7)
    tools = np.stack([TOOL, np.eye(4)])
    ids = np.array([0, 1, 0, 1, 1, 0])
    J = tcp_jacobians(robot, q, ids, tools)
    for i in range(6):
        np.testing.assert_allclose(J[i], robot.jacobian(q[i], tcp=tools[ids[i]]))
