"""Jacobian against finite differences and the chain; det J factorisation; chain FK; DH reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from postproc.kinematics import chain as chain_mod
from postproc.kinematics import load_robot, pose_from_xyzabc

from .conftest_helpers import ALL, ARMS, pose_errors, random_joints


def _fd_jacobian(robot, q, tcp=None, h=1e-6):
    """Central differences of FK: linear rows from positions, angular rows from R⁺·R⁻ᵀ (small-angle vector)."""
    n = robot.n_axes
    J = np.zeros((q.shape[0], 6, n))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = h
        Tp, Tm = robot.fk(q + dq), robot.fk(q - dq)
        if tcp is not None:
            Tp, Tm = Tp @ tcp, Tm @ tcp
        J[:, :3, i] = (Tp[:, :3, 3] - Tm[:, :3, 3]) / (2 * h)
        D = Tp[:, :3, :3] @ np.swapaxes(Tm[:, :3, :3], 1, 2)
        J[:, 3:, i] = np.stack([D[:, 2, 1] - D[:, 1, 2], D[:, 0, 2] - D[:, 2, 0], D[:, 1, 0] - D[:, 0, 1]], -1) / (4 * h)
    return J


@pytest.mark.parametrize("rid", ALL)
def test_jacobian_matches_finite_differences_and_chain(rid):
    robot = load_robot(rid)
    q = random_joints(robot, 50, seed=8)
    tcp = pose_from_xyzabc([120.0, -35.0, 210.0, 10.0, 20.0, 30.0])
    for t in (None, tcp):
        J = robot.jacobian(q, tcp=t)
        assert J.shape == (50, 6, robot.n_axes)
        Jfd = _fd_jacobian(robot, q, t)
        assert np.abs(J[:, :3] - Jfd[:, :3]).max() < 1e-5  # mm/rad, lengths ~1000 mm
        assert np.abs(J[:, 3:] - Jfd[:, 3:]).max() < 1e-8
        Jc = chain_mod.jacobian(robot.chain, q, t)
        assert np.abs(J - Jc).max() < 1e-9


@pytest.mark.parametrize("rid", ARMS)
def test_det_j_factorisation(rid):
    robot = load_robot(rid)
    p = robot.opw
    q = random_joints(robot, 200, seed=12)
    J = robot.jacobian(q)
    th = q * np.array(p.signs) - np.array(p.offsets)
    k = math.hypot(p.a2, p.c3)
    sing = robot.singularity(q)
    r_wc = sing["shoulder_mm"]
    expected = p.c2 * k * np.abs(np.sin(th[:, 2] + p.psi3)) * r_wc * np.abs(np.sin(th[:, 4]))
    assert np.allclose(np.abs(np.linalg.det(J)), expected, rtol=1e-9, atol=1e-6)
    L = p.c2 + k
    assert np.allclose(sing["manipulability"], expected / L**3, rtol=1e-12)
    # Yoshikawa of the scaled Jacobian is the same number
    Js = J.copy()
    Js[:, :3] /= L
    assert np.allclose(np.sqrt(np.linalg.det(Js @ np.swapaxes(Js, 1, 2))), sing["manipulability"], rtol=1e-7)
    assert np.allclose(sing["wrist"], np.abs(np.sin(q[:, 4])))


@pytest.mark.parametrize("rid", ALL)
def test_chain_fk_equals_analytic_fk(rid):
    robot = load_robot(rid)
    q = random_joints(robot, 2000, seed=13)
    dp, dr = pose_errors(chain_mod.fk(robot.chain, q), robot.fk(q))
    assert dp.max() < 1e-9 and dr.max() < 1e-12
    fr = robot.fk_frames(q[:3])
    assert set(j.name for j in robot.chain.joints) | {"flange"} == set(fr)
    assert all(v.shape == (3, 4, 4) for v in fr.values())


def test_fk_frames_positions_kuka_home():
    robot = load_robot("kuka_kr6_r700_sixx")
    fr = robot.fk_frames(robot.home_rad)
    assert np.allclose(fr["A2"][:3, 3], [25, 0, 400])
    assert np.allclose(fr["A3"][:3, 3], [25, 0, 715])  # upper arm vertical
    assert np.allclose(fr["A5"][:3, 3], [390, 0, 750])  # wrist centre
    assert np.allclose(fr["flange"][:3, 3], [470, 0, 750])


def _dh(q, d, a, alpha):
    T = np.broadcast_to(np.eye(4), (q.shape[0], 4, 4)).copy()
    for i in range(6):
        ct, st = np.cos(q[:, i]), np.sin(q[:, i])
        ca, sa = math.cos(alpha[i]), math.sin(alpha[i])
        A = np.zeros((q.shape[0], 4, 4))
        A[:, 0] = np.stack([ct, -st * ca, st * sa, a[i] * ct], -1)
        A[:, 1] = np.stack([st, ct * ca, -ct * sa, a[i] * st], -1)
        A[:, 2, 1:] = [sa, ca, d[i]]
        A[:, 3, 3] = 1.0
        T = T @ A
    return T


def test_irb140_against_published_dh_table():
    """Standard DH of the IRB 140 (roboticstoolbox-python ``IRB140``, after ARTE): d, a, α below.

    Joint zeros differ: q_dh = [A1, A2 − 90°, A3, A4, A5, A6 + 180°]; the DH end frame is ABB's tool0.
    """
    robot = load_robot("abb_irb140")
    q = random_joints(robot, 500, seed=14)
    qd = q + np.deg2rad([0, -90, 0, 0, 0, 180])
    T_dh = _dh(qd, d=[352, 0, 0, 380, 0, 65], a=[70, 360, 0, 0, 0, 0], alpha=np.deg2rad([-90, 0, -90, 90, -90, 0]))
    dp, dr = pose_errors(T_dh, robot.fk(q))
    assert dp.max() < 1e-9 and dr.max() < 1e-12


def test_irb140_against_roboticstoolbox_if_installed():
    rtb = pytest.importorskip("roboticstoolbox")
    robot = load_robot("abb_irb140")
    model = rtb.models.DH.IRB140()
    q = random_joints(robot, 20, seed=15)
    for qi in q:
        T = np.array(model.fkine(qi + np.deg2rad([0, -90, 0, 0, 0, 180])).A)
        T[:3, 3] *= 1000.0
        dp, dr = pose_errors(T, robot.fk(qi))
        assert dp < 1e-9 and dr < 1e-12
