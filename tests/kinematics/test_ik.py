"""Analytic IK: seeded FK -> IK -> FK round trips for every robot, branch counts, edge cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from postproc.kinematics import load_robot, opw
from postproc.kinematics.frames import rot_y

from .conftest_helpers import ARMS, PALLETIZERS, angle_diff, pose_errors, random_joints

TOL_MM = 1e-9
TOL_RAD = 1e-9


def _expected_valid_arm_branches(robot, T):
    """Independent reach test: wrist centre within [|c2 − k|, c2 + k] of the A2 axis in each arm plane."""
    p = robot.opw
    R = T[:, :3, :3] @ p.F.T
    c = T[:, :3, 3] - p.c4 * R[:, :, 2]
    rho = np.hypot(c[:, 0], c[:, 1])
    k = math.hypot(p.a2, p.c3)
    out = []
    for side in (1.0, -1.0):  # front: A2 axis towards the wrist centre; back: away from it
        d = np.hypot(rho - side * p.a1, c[:, 2] - p.c1)
        out.append((d <= p.c2 + k) & (d >= abs(p.c2 - k)))
    return out


@pytest.mark.parametrize("rid", ARMS)
def test_round_trip_every_branch(rid):
    robot = load_robot(rid)
    q = random_joints(robot, 3000, seed=hash(rid) % 2**32)
    T = robot.fk(q)
    sol = robot.ik(T)
    assert sol.shape == (3000, 8, 6)
    valid = ~np.isnan(sol).any(axis=2)
    assert np.array_equal(valid, ~np.isnan(sol).all(axis=2)), "NaN rows are whole rows"
    T2 = robot.fk(sol[valid])
    dp, dr = pose_errors(T2, np.repeat(T, valid.sum(axis=1), axis=0))
    assert dp.max() < TOL_MM and dr.max() < TOL_RAD
    # the number of valid branches: 4 per arm side that can reach
    front, back = _expected_valid_arm_branches(robot, T)
    assert np.array_equal(valid[:, [0, 1, 4, 5]].all(axis=1), front)
    assert np.array_equal(valid[:, [2, 3, 6, 7]].all(axis=1), back)
    assert np.array_equal(valid.sum(axis=1), 4 * front + 4 * back)
    # the joints we started from are one of the solutions (modulo full turns)
    d = angle_diff(sol, q[:, None, :]).max(axis=2)
    assert np.nanmin(d, axis=1).max() < 1e-8
    # S of a branch is what its construction says
    S, _ = robot.status_turn(sol[valid])
    Sb = np.broadcast_to(robot.branch_status(), valid.shape)[valid]
    assert (S == Sb).mean() > 0.999  # boundary cases (A5 = 0 exactly, folded arm) aside


@pytest.mark.parametrize("rid", ARMS)
def test_values_inside_limits_where_possible(rid):
    robot = load_robot(rid)
    q = random_joints(robot, 2000, seed=7)
    sol = robot.ik(robot.fk(q))
    lim = robot.limits_rad
    for j in range(6):
        v = sol[:, :, j]
        v = v[~np.isnan(v)]
        alt = np.stack([v - 2 * np.pi, v + 2 * np.pi])
        outside = (v < lim[j, 0] - 1e-12) | (v > lim[j, 1] + 1e-12)
        alt_in = ((alt >= lim[j, 0]) & (alt <= lim[j, 1])).any(axis=0)
        assert not np.any(outside & alt_in), f"A{j + 1}: a ±360° equivalent inside the limits was not used"
        assert np.all(np.abs(v) <= np.pi + 1e-12) or np.any(np.abs(lim[j]) > np.pi)


@pytest.mark.parametrize("rid", ["kuka_kr6_r700_sixx", "abb_irb2400_10", "kuka_kr210_r2700_2"])
def test_vectorized_equals_per_pose_reference(rid):
    robot = load_robot(rid)
    q = random_joints(robot, 150, seed=11)
    T = robot.fk(q)
    sol = robot.ik(T)
    for i in range(len(q)):
        ref = np.array(opw.ik_reference(robot.opw, T[i], limits=robot.limits_rad))
        assert np.array_equal(np.isnan(ref), np.isnan(sol[i]))
        assert np.nanmax(np.abs(ref - sol[i])) < 1e-9


def test_home_poses_from_robots_md():
    kr6 = load_robot("kuka_kr6_r700_sixx")
    T = kr6.fk(np.deg2rad([0, -90, 90, 0, 0, 0]))
    # KUKA $FLANGE: Z out of the flange, {A 0, B 90, C 0} at home (docs/conventions.md)
    assert np.allclose(T[:3, 3], [470, 0, 750], atol=1e-9)
    assert np.allclose(T[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-15)
    kr120 = load_robot("kuka_kr120_r2500_pro")
    assert np.allclose(kr120.fk(kr120.home_rad)[:3, 3], [1565, 0, 1784], atol=1e-9)
    # flange Z axis out of the flange: along +x at home
    assert np.allclose(kr120.fk(kr120.home_rad)[:3, 2], [1, 0, 0])
    # A1 = +30° moves the TCP towards −y
    assert kr6.fk(np.deg2rad([30, -90, 90, 0, 0, 0]))[1, 3] < 0
    S, T_ = kr6.status_turn(kr6.home_rad)
    assert (S, T_) == (2, 2)  # 'B010', A2 < 0


def _wrist_singular_joints(robot, n, a5, seed):
    q = random_joints(robot, n, seed=seed, margin_deg=1.0)
    q[:, 4] = a5
    return q


@pytest.mark.parametrize("rid", ARMS)
@pytest.mark.parametrize("a5_deg", [0.0, 180.0, -180.0])
def test_wrist_singularity(rid, a5_deg):
    robot = load_robot(rid)
    q = _wrist_singular_joints(robot, 300, np.deg2rad(a5_deg), seed=5)
    T = robot.fk(q)
    # without a hint: A4 = 0 at the singularity, both wrist branches equal, pose exact
    sol = robot.ik(T)
    valid = ~np.isnan(sol[..., 0])
    dp, dr = pose_errors(robot.fk(sol[valid]), np.repeat(T, valid.sum(1), axis=0))
    assert dp.max() < TOL_MM and dr.max() < TOL_RAD
    # every valid branch whose A5 is singular (|sin| ~ 0) uses A4 = 0
    sing = np.abs(np.sin(sol[..., 4])) < 1e-9
    assert np.all(np.abs(sol[..., 3][sing & valid]) < 1e-12)
    # with a hint: A4 keeps the previous value; the original joints come back exactly
    sol_h = robot.ik(T, q_hint=q)
    d = np.nanmin(angle_diff(sol_h, q[:, None, :]).max(axis=2), axis=1)
    assert d.max() < 1e-8


def test_wrist_flip_at_180_is_not_the_cpp_bug():
    """opw_kinematics (C++) special-cases only A5 ≈ 0; at A5 = ±180° its atan2(≈0, ≈0) gives wrong poses."""
    robot = load_robot("abb_irb2400_10")
    p = robot.opw
    q = np.deg2rad([[10, 20, -30, 40, 180, 60]])
    T = robot.fk(q)
    # the naive C++ formulas for θ4 and θ6 on this pose (OPW flange frame)
    R = T[0, :3, :3] @ p.F.T
    sol = robot.ik(T)[0]
    th = opw.theta_from_q(p, sol[:1])[0]
    s1, c1 = math.sin(th[0]), math.cos(th[0])
    s23, c23 = math.sin(th[1] + th[2]), math.cos(th[1] + th[2])
    t4 = math.atan2(R[1, 2] * c1 - R[0, 2] * s1, R[0, 2] * c23 * c1 + R[1, 2] * c23 * s1 - R[2, 2] * s23)
    t6 = math.atan2(R[0, 1] * s23 * c1 + R[1, 1] * s23 * s1 + R[2, 1] * c23, -R[0, 0] * s23 * c1 - R[1, 0] * s23 * s1 - R[2, 0] * c23)
    naive = np.array([[*sol[0, :3], t4, math.pi, t6]])
    dp_naive, _ = pose_errors(robot.fk(naive), T)
    dp, dr = pose_errors(robot.fk(sol[~np.isnan(sol[:, 0])]), np.repeat(T, (~np.isnan(sol[:, 0])).sum(), 0))
    assert dp.max() < TOL_MM and dr.max() < TOL_RAD
    _, dr_naive = pose_errors(robot.fk(naive), T)
    assert dr_naive[0] > 1e-3  # the naive split of θ4 ± θ6 turns the flange wrongly
    assert dp_naive[0] < 1e-6  # (the position is right: only the wrist angles are wrong)


@pytest.mark.parametrize("rid", ["kuka_kr6_r700_sixx", "kuka_kr210_2", "abb_irb4600_60_205"])
def test_near_wrist_singularity(rid):
    robot = load_robot(rid)
    for a5 in (1e-4, 1e-7, 1e-10, 1e-13, np.pi - 1e-9):
        q = _wrist_singular_joints(robot, 200, a5, seed=9)
        T = robot.fk(q)
        sol = robot.ik(T, q_hint=q)
        valid = ~np.isnan(sol[..., 0])
        dp, dr = pose_errors(robot.fk(sol[valid]), np.repeat(T, valid.sum(1), axis=0))
        assert dp.max() < TOL_MM and dr.max() < TOL_RAD, a5


def _on_axis_joints(robot, n, seed):
    """Joints with the wrist centre on the A1 axis: solve A3 for cx1 = 0 at random A2."""
    p = robot.opw
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = robot.home_rad + rng.uniform(-1, 1, robot.n_axes)
        th = opw.theta_from_q(p, q[None])[0]
        k, psi = p.kappa, p.psi3
        s = -(p.a1 + p.c2 * math.sin(th[1])) / k  # sin(θ2 + θ3 + ψ3)
        if abs(s) > 1:
            continue
        th[2] = math.asin(s) - psi - th[1]
        q = opw.q_from_theta(p, th[None])[0]
        out.append(q)
    return np.array(out)


@pytest.mark.parametrize("rid", ["kuka_kr6_r700_sixx", "abb_irb140", "kuka_kr125_2"])
def test_wrist_centre_on_the_a1_axis(rid):
    robot = load_robot(rid)
    q = _on_axis_joints(robot, 100, seed=4)
    assert np.abs(robot.singularity(q)["shoulder_mm"]).max() < 1e-9
    T = robot.fk(q)
    sol = robot.ik(T, q_hint=q)
    valid = ~np.isnan(sol[..., 0])
    assert valid.any(axis=1).all()
    dp, dr = pose_errors(robot.fk(sol[valid]), np.repeat(T, valid.sum(1), axis=0))
    assert dp.max() < 1e-8 and dr.max() < TOL_RAD
    # A1 is taken from the hint
    assert np.allclose(sol[:, 0, 0][valid[:, 0]], q[valid[:, 0], 0], atol=1e-12)


@pytest.mark.parametrize("rid", ARMS)
def test_stretched_elbow(rid):
    robot = load_robot(rid)
    q = random_joints(robot, 200, seed=2)
    q[:, 2] = robot.stretched_a3()
    assert np.all(robot.singularity(q)["elbow"] < 1e-12)
    T = robot.fk(q)
    sol = robot.ik(T)
    valid = ~np.isnan(sol[..., 0])
    b = np.nanargmin(angle_diff(sol, q[:, None, :]).max(axis=2), axis=1)  # the branch we came from
    partner = b ^ 1  # the other elbow branch on the same side
    rows = np.arange(len(q))
    assert valid[rows, b].all() and valid[rows, partner].all()
    # both elbow branches coincide at the stretched arm (acos near 1: ~1e-8 rad)
    assert np.abs(sol[rows, b, 2] - sol[rows, partner, 2]).max() < 1e-6
    dp, dr = pose_errors(robot.fk(sol[valid]), np.repeat(T, valid.sum(1), axis=0))
    assert dp.max() < TOL_MM and dr.max() < TOL_RAD


def test_unreachable_pose_is_nan():
    robot = load_robot("kuka_kr6_r700_sixx")
    T = np.eye(4)
    T[:3, 3] = [5000, 0, 500]
    sol = robot.ik(T)
    assert sol.shape == (8, 6) and np.isnan(sol).all()


def test_wrap_into_limits_kr6_a2():
    """KR 6 A2 goes to −190°: a solution at A2 = 175° must come back as −185°."""
    robot = load_robot("kuka_kr6_r700_sixx")
    q = np.deg2rad([[0, -185, 100, 0, 30, 0]])
    sol = robot.ik(robot.fk(q))
    d = angle_diff(sol, q[:, None]).max(axis=2)
    b = int(np.nanargmin(d[0]))
    assert abs(np.rad2deg(sol[0, b, 1]) + 185) < 1e-9


def test_turn_alternatives_and_status_turn_selection():
    robot = load_robot("kuka_kr210_r2700_2")
    q = np.deg2rad([[20, -80, 100, 200, 40, -300]])
    alt = robot.turn_alternatives(q)
    assert alt.shape == (1, 6, 3)
    assert np.isclose(np.rad2deg(alt[0, 3, 0]), -160) and np.isnan(alt[0, 3, 2])
    assert np.isclose(np.rad2deg(alt[0, 5, 2]), 60) and np.isnan(alt[0, 5, 0])
    S, T = robot.status_turn(q)
    sol = robot.ik(robot.fk(q))
    pick = robot.select_status_turn(sol, S, T)
    assert np.allclose(pick, q, atol=1e-9)
    mask = robot.branches_matching_status(int(S[0]))
    assert mask.shape == (8,) and mask.sum() == 1


def test_bit2_rule_setting():
    robot = load_robot("kuka_kr6_r700_sixx")
    q = np.deg2rad([[0, -90, 90, 0, -10, 0], [0, -90, 90, 0, 0, 0], [0, -90, 90, 0, 10, 0]])
    assert robot.status_turn(q)[0].tolist() == [6, 2, 2]  # default A5 < 0
    assert robot.status_turn(q, bit2_rule="A5>0")[0].tolist() == [2, 2, 6]
    assert robot.status_turn(q, bit2_rule="A5<=0")[0].tolist() == [6, 6, 2]


# -- palletizers ---------------------------------------------------------------


@pytest.mark.parametrize("rid", PALLETIZERS)
def test_palletizer_round_trip(rid):
    robot = load_robot(rid)
    q = random_joints(robot, 2000, seed=1)
    T = robot.fk(q)
    sol = robot.ik(T)
    assert sol.shape == (2000, 4, 4)
    valid = ~np.isnan(sol[..., 0])
    assert valid[:, 0:2].all() or valid.any(axis=1).all()
    dp, dr = pose_errors(robot.fk(sol[valid]), np.repeat(T, valid.sum(1), axis=0))
    assert dp.max() < TOL_MM and dr.max() < TOL_RAD
    d = np.nanmin(angle_diff(sol, q[:, None]).max(axis=2), axis=1)
    assert d.max() < 1e-8


@pytest.mark.parametrize("rid", PALLETIZERS)
def test_palletizer_flange_horizontal_and_closures(rid):
    robot = load_robot(rid)
    q = random_joints(robot, 500, seed=3)
    T = robot.fk(q)
    assert np.allclose(T[:, :3, 2], [0, 0, -1], atol=1e-14)  # flange Z (out of the flange) points down
    fr = robot.fk_frames(q)
    assert np.allclose(fr["flange"], T, atol=1e-9)
    for c in robot.chain.closures:
        d = np.linalg.norm(fr[c.a][:, :3, 3] - fr[c.b][:, :3, 3], axis=1)
        assert np.abs(d - c.distance_mm).max() < 1e-9
    # the sides of the parallelograms keep their lengths
    for a, b in (("A2", "P3"), ("P1", "P2"), ("A3", "P1"), ("P3", "P11")):
        d = np.linalg.norm(fr[a][:, :3, 3] - fr[b][:, :3, 3], axis=1)
        assert np.ptp(d) < 1e-9


def test_irb460_zero_pose():
    robot = load_robot("abb_irb460")
    T = robot.fk(np.zeros(4))
    assert np.allclose(T[:3, 3], [1510, 0, 1438.5], atol=1e-9)
    assert np.allclose(T[:3, 2], [0, 0, -1])


def test_palletizer_tilted_pose_is_unreachable():
    robot = load_robot("kuka_kr180_r3200_pa")
    T = robot.fk(robot.home_rad)
    T[:3, :3] = T[:3, :3] @ rot_y(0.01)
    assert np.isnan(robot.ik(T)).all()
