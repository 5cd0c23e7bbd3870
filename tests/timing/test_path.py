"""The path: decimation within tolerance, the spline, densification of lines and arcs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from postproc.timing import TimingStatus, time_parameterize
from postproc.timing import path as pm
from postproc.timing.toppra_adapter import acceleration_mvc
from tests.timing.helpers import (
    TOOL,
    TOOL_T,
    cp_args,
    joints_along,
    robot,
    spiral,
    tcp_of,
)


def normal_distance(points: np.ndarray, curve: np.ndarray) -> np.ndarray:
    """Distance of each point (M, 3) to a dense polyline ``curve`` (K, 3): the nearest vertex,
    then the two segments beside it."""
    from scipy.spatial import cKDTree

    _, k = cKDTree(curve).query(points)
    best = np.full(points.shape[0], np.inf)
    for a_i, b_i in ((np.maximum(k - 1, 0), k), (k, np.minimum(k + 1, curve.shape[0] - 1))):
        a, d = curve[a_i], curve[b_i] - curve[a_i]
        dd = np.maximum(np.einsum("mi,mi->m", d, d), 1e-300)
        t = np.clip(np.einsum("mi,mi->m", points - a, d) / dd, 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (a + t[:, None] * d), axis=1))
    return best


def test_decimated_spline_passes_within_tolerance_of_every_point():
    r = robot()
    q, P = spiral(r, 3000, jitter=0.01)
    res = time_parameterize(r, q, **cp_args(q, P, 0.1))
    st = res.stats
    assert st.knots < st.points / 10  # jittery dense points collapse to few knots
    seg = res.trajectory.segments[0]
    curve = tcp_of(r, seg.spline(np.linspace(0, 1, 60_001)))
    dist = normal_distance(P, curve)
    assert dist.max() < 0.05 * 1.05
    assert dist.max() > 0.005  # the jitter is not followed: the points are really decimated


def test_jitter_does_not_stretch_the_cycle_time():
    r = robot()
    q0, P0 = spiral(r, 3000)
    q1, P1 = spiral(r, 3000, jitter=0.02)
    clean = time_parameterize(r, q0, **cp_args(q0, P0, 0.1))
    noisy = time_parameterize(r, q1, **cp_args(q1, P1, 0.1))
    assert noisy.verification.passed
    assert noisy.cycle_time_s == pytest.approx(clean.cycle_time_s, rel=5e-3)
    # without decimation (a tolerance far below the noise) the same points are much slower
    raw = time_parameterize(r, q1, tolerance_mm=1e-4, tolerance_deg=1e-5, **cp_args(q1, P1, 0.1))
    assert raw.stats.knots > 0.9 * raw.stats.points
    assert raw.cycle_time_s > 1.03 * clean.cycle_time_s


def test_speed_change_points_are_knots():
    r = robot()
    q, P = spiral(r, 2000)
    v = np.where(np.arange(2000) < 1234, 0.05, 0.15)
    res = time_parameterize(r, q, **cp_args(q, P, v))
    seg = res.trajectory.segments[0]
    s_change = seg.point_s[1233]
    assert np.min(np.abs(seg.spline.s_knots - s_change)) < 1e-12


def test_parameter_is_normalised_and_nearly_arc_length():
    r = robot()
    q, P = spiral(r, 2000)
    res = time_parameterize(r, q, **cp_args(q, P, 0.1))
    seg = res.trajectory.segments[0]
    assert seg.s[0] == 0.0 and seg.s[-1] == 1.0 and seg.spline.s_knots[-1] == 1.0
    s = np.linspace(0, 1, 20001)
    J = r.jacobian(seg.spline(s), TOOL)
    speed = np.linalg.norm(np.einsum("kij,kj->ki", J[:, :3], seg.spline(s, 1)), axis=1)
    assert speed.max() / speed.min() < 1.01


def test_acceleration_bound_equals_the_linear_program():
    """The largest x with some s̈ meeting every |q′ s̈ + q″ x| ≤ a, against scipy's LP."""
    rng = np.random.default_rng(3)
    q1 = rng.normal(size=(40, 6))
    q2 = rng.normal(size=(40, 6)) * 3
    q1[5, 2] = 0.0  # a joint standing still along the path
    a = rng.uniform(0.5, 2.0, 6)
    x = acceleration_mvc(q1, q2, a)
    for k in range(40):
        # variables (u, x): maximise x subject to  ±(q1 u + q2 x) ≤ a
        A = np.r_[np.c_[q1[k], q2[k]], -np.c_[q1[k], q2[k]]]
        lp = linprog([0, -1], A_ub=A, b_ub=np.r_[a, a], bounds=[(None, None), (0, None)])
        assert lp.status == 0
        assert x[k] == pytest.approx(lp.x[1], rel=1e-7)


def test_arc_points_lie_on_the_circle_through_the_three_points():
    c = np.array([100.0, -50.0, 20.0])
    R = 80.0
    e1, e2 = np.array([1.0, 0, 0]), np.array([0, 0.6, 0.8])
    p = lambda a: c + R * (np.cos(a) * e1 + np.sin(a) * e2)
    a0, aa, a1 = 0.3, 1.9, 4.0  # more than half a turn
    f = np.linspace(0, 1, 11)
    pts = pm.arc_points(np.tile(p(a0), (11, 1)), np.tile(p(aa), (11, 1)), np.tile(p(a1), (11, 1)), f)
    expected = np.array([p(a0 + t * (a1 - a0)) for t in f])
    assert pts == pytest.approx(expected, abs=1e-9)
    # collinear or missing auxiliary point: a straight line
    lin = pm.arc_points(np.zeros((3, 3)), np.full((3, 3), np.nan), np.tile([10.0, 0, 0], (3, 1)), np.array([0, 0.5, 1]))
    assert lin[:, 0].tolist() == [0.0, 5.0, 10.0]


def test_circ_from_three_points_follows_the_arc():
    r = robot()
    q0 = np.deg2rad([0, -60, 100, 0, 45, 0])
    T0 = r.fk(q0) @ TOOL
    c = T0[:3, 3] + np.array([0.0, 150.0, 0.0])
    ang = np.array([-np.pi / 2, 0.0, np.pi / 2])  # start, auxiliary, end: a half circle in XY
    pts = c + 150.0 * np.c_[np.sin(ang), -np.cos(ang), np.zeros(3)]
    poses = np.repeat(T0[None], 3, axis=0)
    poses[:, :3, 3] = pts
    q = joints_along(r, poses, q0)
    q2, P2 = q[[0, 2]], pts[[0, 2]]
    aux = np.full((2, 3), np.nan)
    aux[1] = pts[1]
    res = time_parameterize(r, q2, aux_positions=aux, **cp_args(q2, P2, 0.2))
    assert res.status is TimingStatus.OK, res.message
    cc = next(res.sample(rate_hz=500.0))
    radius = np.linalg.norm(cc.tcp[:, :2] - c[:2], axis=1)
    assert np.abs(radius - 150.0).max() < 0.05 and np.abs(cc.tcp[:, 2] - c[2]).max() < 0.05
    # length π·150 mm at 0.2 m/s, plus the start and the stop (tens of milliseconds)
    steady = np.pi * 0.150 / (0.2 * 0.998)
    assert steady < res.cycle_time_s < steady + 0.1
    mid = (cc.t > 0.5) & (cc.t < 1.8)
    assert cc.tcp_speed[mid] == pytest.approx(np.full(mid.sum(), 199.6), rel=1e-3)


def test_quaternions_round_trip_and_slerp_halves_the_angle():
    rng = np.random.default_rng(1)
    from postproc.kinematics import pose_from_xyzabc

    R = pose_from_xyzabc(np.c_[np.zeros((200, 3)), rng.uniform(-180, 180, (200, 3))])[:, :3, :3]
    R[0] = np.diag([1.0, -1.0, -1.0])  # 180° turns: the other branches of the conversion
    R[1] = np.diag([-1.0, 1.0, -1.0])
    R[2] = np.diag([-1.0, -1.0, 1.0])
    assert pm.rot_from_quat(pm.quat_from_rot(R)) == pytest.approx(R, abs=1e-12)
    qa, qb = pm.quat_from_rot(R[3:100]), pm.quat_from_rot(R[100:197])
    mid = pm.rot_from_quat(pm.slerp(qa, qb, np.full(97, 0.5)))
    full = pm.rotation_angle(R[3:100], R[100:197])
    assert pm.rotation_angle(R[3:100], mid) == pytest.approx(full / 2, abs=1e-9)


def test_tool_offsets_are_recovered_from_joints_and_tcp():
    r = robot()
    q = np.deg2rad([[0, -60, 100, 10, 40, 20], [30, -50, 90, -20, 60, 5]])
    t = pm.tool_offsets(r, q, tcp_of(r, q))
    assert t == pytest.approx(np.tile(TOOL_T, (2, 1)), abs=1e-9)


def test_a_long_motion_after_dense_points_stays_on_its_line():
    """An arc of 0.8 mm steps, then one 7 mm LIN (as at the end of samples/gcode/demo_part.ngc):
    without points inside it the long interval was the continuation of the dense part's cubic
    (2.4 mm off its line, and the arc-length re-parameterization stretched it to a 313 s
    motion). It is split into parts of about twice its neighbour's length: the TCP stays near
    its line and the motion takes about its length over the speed."""
    r = robot()
    q0 = np.deg2rad([0, -60, 95, 0, 55, 0])
    T0 = r.fk(q0) @ TOOL
    th = np.linspace(0.0, np.pi / 2, 21)
    arc = np.c_[10.0 * np.sin(th), 10.0 - 10.0 * np.cos(th), np.zeros_like(th)]  # 15.7 mm, 0.785 mm steps
    end = arc[-1] + np.array([5.0, 5.0, 0.0])  # a LIN of 7.07 mm at 45° to the arc's end tangent
    pts = np.r_[arc, end[None]]
    poses = np.repeat(T0[None], len(pts), axis=0)
    poses[:, :3, 3] += pts
    q = joints_along(r, poses, q0)
    P = poses[:, :3, 3].copy()
    v = 0.015
    res = time_parameterize(r, q, **cp_args(q, P, v))
    assert res.verification.passed, res.message
    seg = next(s for s in res.trajectory.segments if s.kind == "cp")
    s_end = np.linspace(seg.point_s[-2], seg.point_s[-1], 200)
    tcp = pm.tcp_positions_of(r, seg.spline(s_end)[:, :6], TOOL_T)
    a, b = P[-2], P[-1]
    d = (b - a) / np.linalg.norm(b - a)
    off = np.linalg.norm(np.cross(tcp - a, d), axis=1)
    assert off.max() < 0.25  # the spline rounds the 45° bend (not a corner), it does not wander
    dt = res.time_s[-1] - res.time_s[-2]
    assert dt < 2.0 * np.linalg.norm(b - a) / (v * 1000.0)  # the stop included
    assert pm.split_long(r, pm.DensePoints(q, P, np.arange(len(q)), np.ones(len(q), bool), np.zeros(0, np.int64)),
                         TOOL_T, np.zeros(len(q), np.int64)).q.shape[0] == len(q) + 4  # 7.07 mm in 5 parts
