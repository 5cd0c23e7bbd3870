"""The programmed TCP speed: never exceeded, reported where it cannot be held."""

from __future__ import annotations

import numpy as np
import pytest

from postproc.timing import TimingStatus, time_parameterize
from tests.timing.helpers import (
    TOOL,
    cp_args,
    distance_to_line,
    joints_along,
    robot,
    spiral,
)


def test_tcp_speed_never_above_vel_cp_with_speed_changes():
    r = robot()
    n = 4000
    q, P = spiral(r, n, jitter=0.005)
    v = np.select([np.arange(n) < 1000, np.arange(n) < 2500], [0.05, 0.2], 0.1)
    res = time_parameterize(r, q, **cp_args(q, P, v))
    assert res.verification.passed, res.message
    assert res.verification.tcp_speed_ratio <= 1.0
    for c in res.sample(rate_hz=1000.0, chunk=20_000):
        assert np.all(c.tcp_speed <= v[c.point] * 1000.0 * (1 + 1e-9))
    # each section reaches its speed (the 0.2 m/s section on this small spiral is held too)
    c = next(res.sample(rate_hz=100.0, chunk=10**6))
    for lo, hi, vv in ((200, 900, 0.05), (1200, 2400, 0.2), (2700, 3900, 0.1)):
        sel = (c.point > lo) & (c.point < hi)
        assert c.tcp_speed[sel].max() == pytest.approx(vv * 1000 * 0.998, rel=2e-3)
    # point times: non-decreasing, the last at the cycle time
    assert np.all(np.diff(res.time_s) >= 0) and res.time_s[-1] == pytest.approx(res.cycle_time_s)


def singular_line(n: int, half_mm: float = 150.0):
    """A LIN passing 1° from the wrist singularity (A5 = 1° at its middle): A4 swings by 140°."""
    r = robot()
    qm = np.deg2rad([0, -60, 100, 0, 1.0, 0])
    Tm = r.fk(qm) @ TOOL
    f = np.linspace(-1.0, 1.0, n)
    poses = np.repeat(Tm[None], n, axis=0)
    poses[:, 1, 3] += half_mm * f
    q_start = joints_along(r, poses[:1], qm)[0]
    return joints_along(r, poses, q_start), poses[:, :3, 3].copy()


def test_near_a_singularity_the_programmed_speed_is_reported_limited():
    r = robot()
    q, P = singular_line(301)
    assert np.rad2deg(np.ptp(q[:, 3])) > 120  # A4 swings
    fast = time_parameterize(r, q, **cp_args(q, P, 1.0))
    assert fast.status is TimingStatus.LIMITED
    assert fast.verification.passed
    mid = 150
    assert fast.limited[mid] and fast.achievable_vel_cp[mid] < 0.2
    assert int(fast.limited.sum()) == len(fast.limited_lines) and fast.limited_lines[0] > 0
    # the profile really is that slow there, and never faster than it claims
    assert fast.profile_vel_cp[mid] <= fast.achievable_vel_cp[mid] * 1.01
    # at 0.05 m/s the same line is fine
    slow = time_parameterize(r, q, **cp_args(q, P, 0.05))
    assert slow.status is TimingStatus.OK and not slow.limited.any()
    assert np.all(slow.achievable_vel_cp[1:] == 0.05)


def test_singular_lin_from_two_points_is_solved_along_the_line():
    """The same LIN as only its two end points: densification by IK finds the wrist swing."""
    r = robot()
    q, P = singular_line(2)
    res = time_parameterize(r, q, **cp_args(q, P, 1.0))
    assert res.status is TimingStatus.LIMITED and res.limited[1]
    assert res.achievable_vel_cp[1] < 0.2
    c = next(res.sample(rate_hz=1000.0))
    assert distance_to_line(c.tcp, P[0], P[1] - P[0]).max() < 0.05
    assert np.rad2deg(np.abs(c.qd[:, 3]).max()) > 100  # A4 at work


def test_vel_scale_slows_joint_limited_motion():
    r = robot()
    q, P = singular_line(101)
    full = time_parameterize(r, q, **cp_args(q, P, 1.0))
    half = time_parameterize(r, q, vel_scale=0.5, acc_scale=0.25, **cp_args(q, P, 1.0))
    assert half.verification.passed
    assert half.verification.joint_vel_ratio.max() <= 1.005
    # halving velocities and quartering accelerations doubles a joint-limited motion's time
    assert half.cycle_time_s == pytest.approx(2 * full.cycle_time_s, rel=0.03)


def test_a_lin_through_the_singularity_falls_back_to_joint_interpolation_and_says_so():
    r = robot()
    qm = np.deg2rad([0, -60, 100, 0, 1e-4, 0])
    Tm = r.fk(qm) @ TOOL
    poses = np.repeat(Tm[None], 2, axis=0)
    poses[0, 2, 3] -= 150.0
    poses[1, 2, 3] += 150.0
    q = joints_along(r, poses, qm)  # A4 and A6 differ by 180°: the wrist flips on the way
    res = time_parameterize(r, q, **cp_args(q, poses[:, :3, 3], 0.2, lines=np.array([7, 8])))
    assert res.verification.passed
    assert "joint interpolation where IK could not follow the line (lines 8)" in res.message
