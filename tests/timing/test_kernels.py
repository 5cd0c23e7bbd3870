"""The per-sample kernels of the check equal what they replace: the TCP speed ‖J_v q̇‖ of the
Jacobian, and q̇, q̈, TCP speed of :meth:`Trajectory.evaluate` at the 1 kHz samples."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from postproc.kinematics import load_robot
from postproc.timing import time_parameterize
from postproc.timing.kernels import tcp_joints, tcp_speed
from postproc.timing.path import tool_transform
from tests.timing.helpers import cp_args, robot, spiral, tcp_of

verifymod = importlib.import_module("postproc.timing.verify")
ROBOTS = ["kuka_kr210_2", "kuka_kr6_r700_sixx", "abb_irb2400_10", "abb_irb4600_60_205", "kuka_kr180_r3200_pa", "abb_irb460"]


@pytest.mark.parametrize("rid", ROBOTS)
@pytest.mark.parametrize("tool", [(300.0, 0.0, 0.0), (120.0, 35.0, -80.0), (0.0, 0.0, 0.0)])
def test_tcp_speed_is_the_jacobians(rid, tool):
    r = load_robot(rid)
    rng = np.random.default_rng(3)
    lo, hi = r.limits_rad[:, 0], r.limits_rad[:, 1]
    q = rng.uniform(np.maximum(lo, -3.0), np.minimum(hi, 3.0), (500, r.n_axes))
    qd = rng.normal(size=(500, r.n_axes))
    t = np.array(tool)
    J = r.jacobian(q, tool_transform(t))
    ref = np.linalg.norm(np.einsum("mij,mj->mi", J[:, :3], qd), axis=1)
    rows = np.full((r.n_axes, 500), np.nan)  # only the joints the kernel says it reads
    need = tcp_joints(r, t[None])
    rows[need] = q.T[need]
    got = tcp_speed(r, rows, qd.T, t)
    assert np.abs(got - ref).max() <= 1e-12 * ref.max()


def test_check_samples_are_the_trajectorys():
    """q̇, q̈ and the TCP speed the check sees at 1 kHz: those of Trajectory.evaluate (Jacobian)."""
    r = robot()
    q, P = spiral(r, 1500, jitter=0.01)
    qa = np.deg2rad([[0, -90, 90, 0, 0, 0]])
    qq, PP = np.r_[qa, q], np.r_[tcp_of(r, qa), P]
    kw = cp_args(qq, PP, 0.2)
    kw["continuous"][1] = False  # a PTP approach, then the spiral
    kw["vel_cp"][800:] = 0.15  # a speed change inside the run
    res = time_parameterize(r, qq, **kw)
    assert res.verification.passed, res.message
    traj = res.trajectory
    fast = list(verifymod.check_chunks(traj, 1000.0, 3000, kw["vel_cp"]))
    exact = list(traj.chunks(1000.0, chunk=3000, tcp=False, speed=True))
    for a, b in zip(fast, exact):
        assert np.array_equal(a.t, b.t) and np.array_equal(a.cp, b.cp) and np.array_equal(a.point, b.point)
        assert np.allclose(a.qd, b.qd, rtol=0, atol=1e-12) and np.allclose(a.qdd, b.qdd, rtol=0, atol=1e-10)
        m = a.cp
        assert np.allclose(a.tcp_speed[m], b.tcp_speed[m], rtol=1e-12, atol=1e-9)
        assert np.isnan(a.tcp_speed[~m]).all()
