"""Cycle times against analytic answers and against toppra itself on a finer grid."""

from __future__ import annotations

import math

import numpy as np
import pytest

from postproc.timing import TimingStatus, time_parameterize
from tests.timing.helpers import cp_args, distance_to_line, line, robot, spiral

MARGIN = 0.01  # the stage's default planning margin on joint limits
TCP_MARGIN = 0.002


def single_joint_path(r, axis: int, deg: float, n: int):
    q = np.tile(np.deg2rad([0, -60, 100, 0, 50, 0]), (n, 1))
    q[:, axis] += np.deg2rad(np.linspace(0.0, deg, n))
    return q


def test_single_joint_cp_is_the_trapezoid():
    """A1 alone through 180°, no TCP cap: T = D/v + v/a with the margined limits."""
    r = robot()
    q = single_joint_path(r, 0, 180.0, 181)
    from tests.timing.helpers import tcp_of

    res = time_parameterize(r, q, cartesian=np.zeros(len(q), bool), **cp_args(q, tcp_of(r, q), 100.0))
    assert res.status is TimingStatus.LIMITED, res.message  # 100 m/s is out of reach, of course
    v = r.vmax_rad[0] * (1 - MARGIN)
    a = r.amax_rad[0] * (1 - MARGIN)
    D = math.pi
    assert D > v * v / a
    expected = D / v + v / a
    assert res.cycle_time_s == pytest.approx(expected, rel=2e-3)
    assert res.verification.passed
    assert res.verification.joint_vel_ratio[0] == pytest.approx(1 - MARGIN, abs=2e-3)


def test_single_joint_ptp_is_the_jerk_limited_profile():
    """PTP of A1 through 180°: T = D/v + v/a + a/j (velocity and acceleration both reached)."""
    r = robot()
    q = single_joint_path(r, 0, 180.0, 2)
    from tests.timing.helpers import tcp_of

    res = time_parameterize(r, q, tcp_positions=tcp_of(r, q), vel_cp=np.full(2, 2.0), continuous=np.zeros(2, bool), lines=np.array([5, 6]))
    v, a, j = r.vmax_rad[0], r.amax_rad[0], r.jmax_rad[0]
    D = math.pi
    assert D >= v * v / a + v * a / j
    assert res.cycle_time_s == pytest.approx(D / v + v / a + a / j, rel=1e-9)
    assert res.time_s.tolist() == pytest.approx([0.0, res.cycle_time_s])
    assert res.verification.joint_vel_ratio[0] == pytest.approx(1.0, abs=1e-3)
    assert res.verification.joint_acc_ratio[0] == pytest.approx(1.0, abs=1e-3)
    assert np.isnan(res.achievable_vel_cp).all() and not res.limited.any()


def test_ptp_axes_move_together_on_a_straight_joint_line():
    """Phase synchronization: every axis follows the same normalized profile."""
    r = robot()
    q = np.deg2rad([[0, -90, 90, 0, 0, 0], [40, -60, 70, -90, 30, 120]])
    from tests.timing.helpers import tcp_of

    res = time_parameterize(r, q, tcp_positions=tcp_of(r, q), vel_cp=np.full(2, 2.0), continuous=np.zeros(2, bool), lines=np.array([1, 2]))
    c = next(res.sample(rate_hz=500.0))
    frac = (c.q - q[0]) / (q[1] - q[0])
    assert np.abs(frac - frac[:, :1]).max() < 1e-9
    # the slowest axis sets the time: A6 (120° at 238°/s) or A4 (90° at 170°/s)
    assert res.cycle_time_s > max(np.abs(q[1] - q[0]) / r.vmax_rad)


def test_straight_line_at_constant_tcp_speed_takes_length_over_speed():
    r = robot()
    q0 = np.deg2rad([10, -60, 100, 20, 40, -10])
    q, P = line(r, q0, [0, 1, 0], 800.0, 801)
    v = 0.05
    res = time_parameterize(r, q, **cp_args(q, P, v))
    assert res.status is TimingStatus.OK, res.message
    steady = v * (1 - TCP_MARGIN)
    # ramps at 0.05 m/s last milliseconds: the run takes length / speed to 0.1 %
    assert res.cycle_time_s == pytest.approx(0.8 / steady, rel=1e-3)
    assert res.cycle_time_s > 0.8 / v
    c = next(res.sample(rate_hz=250.0))
    mid = (c.t > 1.0) & (c.t < res.cycle_time_s - 1.0)
    assert c.tcp_speed[mid] / 1000.0 == pytest.approx(np.full(mid.sum(), steady), rel=5e-4)
    assert distance_to_line(c.tcp, P[0], P[-1] - P[0]).max() < 0.05
    # point times advance with the path: point i is reached at about i mm / v
    inner = slice(100, 700)
    assert np.diff(res.time_s[inner]) == pytest.approx(np.full(599, 0.001 / steady), rel=2e-3)


def test_sparse_lin_is_densified_by_ik_and_stays_straight():
    """Two points 600 mm apart: the joint chord bows off the line; the stage solves IK along it."""
    r = robot()
    q0 = np.deg2rad([-20, -50, 80, 30, 60, 0])
    qd, Pd = line(r, q0, [1, 0.5, -0.3], 600.0, 601)
    q2, P2 = qd[[0, -1]], Pd[[0, -1]]
    sparse = time_parameterize(r, q2, **cp_args(q2, P2, 0.25))
    dense = time_parameterize(r, qd, **cp_args(qd, Pd, 0.25))
    assert sparse.stats.densified_points > 2
    c = next(sparse.sample(rate_hz=1000.0))
    assert distance_to_line(c.tcp, P2[0], P2[1] - P2[0]).max() < 0.05
    assert sparse.cycle_time_s == pytest.approx(dense.cycle_time_s, rel=5e-3)


def test_cycle_time_within_2_percent_of_a_4x_finer_toppra_grid():
    r = robot()
    q, P = spiral(r, 6000, jitter=0.01)
    kw = cp_args(q, P, np.where(np.arange(6000) < 3000, 0.1, 0.3))
    coarse = time_parameterize(r, q, **kw)
    fine = time_parameterize(r, q, grid_factor=4, **kw)
    assert coarse.verification.passed and fine.verification.passed
    assert fine.stats.gridpoints >= 2 * coarse.stats.gridpoints  # 4x its settled grid
    assert coarse.cycle_time_s == pytest.approx(fine.cycle_time_s, rel=0.02)
    assert coarse.cycle_time_s >= fine.cycle_time_s * 0.999  # the finer grid is the better one


def test_adapter_agrees_with_plain_toppra_on_a_4x_finer_grid():
    """Joint limits only (no TCP cap): our σ-scaled, custom-bound TOPPRA call and our
    constant-acceleration reading against toppra's own constraints and ParametrizeConstAccel."""
    import toppra as ta
    import toppra.algorithm as algo
    from toppra import constraint

    r = robot()
    q0 = np.deg2rad([0, -70, 110, 0, 45, 0])
    q1 = np.deg2rad([60, -40, 60, 90, 20, 90])
    f = np.linspace(0, 1, 60)[:, None]
    qs = q0 + (q1 - q0) * (3 * f**2 - 2 * f**3) + 0.2 * np.sin(np.pi * f) * np.array([1, -1, 1, 1, -1, 1])
    from tests.timing.helpers import tcp_of

    res = time_parameterize(r, qs, cartesian=np.zeros(60, bool), **cp_args(qs, tcp_of(r, qs), 100.0))
    seg = res.trajectory.segments[0]
    vlim = r.vmax_rad * (1 - MARGIN)
    alim = r.amax_rad * (1 - MARGIN)

    class Path(ta.interpolator.AbstractGeometricPath):
        def __call__(self, s, order=0):
            return seg.spline(s, order)

        @property
        def dof(self):
            return 6

        @property
        def path_interval(self):
            return np.array([0.0, 1.0])

    grid = np.unique(np.r_[seg.s, (seg.s[:-1, None] + np.arange(1, 4)[None, :] / 4 * np.diff(seg.s)[:, None]).ravel()])
    inst = algo.TOPPRA(
        [constraint.JointVelocityConstraint(vlim), constraint.JointAccelerationConstraint(alim)],
        Path(), gridpoints=grid, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel",
    )
    traj = inst.compute_trajectory(0, 0)
    assert traj is not None
    assert res.cycle_time_s == pytest.approx(traj.duration, rel=0.02)
