"""The faster formulations of the hot paths against the direct ones they replace.

- ``path._eval_rows`` / ``path._value_and_slope`` (one contiguous row per column) must give
  the values of the (m, n) broadcasting form bit for bit: the decimation's choices (which
  point becomes a knot) depend on exact comparisons of the errors they produce.
- ``verify.Sampler.rows`` gathers each spline coefficient once and takes the TCP kernel's
  joint positions from the same gathers: its q̇, q̈ and TCP speed must match the segments'
  own evaluation and the Jacobian's ‖J_v q̇‖.
"""

from __future__ import annotations

import numpy as np
import pytest

from postproc.timing import path as pathmod
from postproc.timing.trajectory import CPSegment, Trajectory
from postproc.timing.verify import Sampler
from tests.timing.helpers import TOOL_T, robot, spiral


def _splines(rng: np.random.Generator, n: int, blocks: int):
    """Random knots of ``blocks`` runs laid end to end, their coefficients, and sorted samples."""
    sizes = rng.integers(2, 40, size=blocks)
    kst = np.r_[0, np.cumsum(sizes)]
    x = np.concatenate([np.r_[0.0, np.cumsum(rng.uniform(0.01, 3.0, size=k - 1))] for k in sizes])
    y = rng.normal(size=(x.size, n))
    c = pathmod.fit_many(x, y, kst)
    # samples: per block sorted values within its knots, intervals as the decimation has them
    s, k = [], []
    for r in range(blocks):
        xs = x[kst[r] : kst[r + 1]]
        u = np.sort(np.r_[xs, rng.uniform(xs[0], xs[-1], size=int(rng.integers(1, 60)))])
        kk = np.clip(np.searchsorted(xs, u, side="right") - 1, 0, xs.size - 2) + kst[r]
        s.append(u)
        k.append(kk)
    return x, c, np.concatenate(k), np.concatenate(s)


def _value_and_slope_direct(x, c, k, s):
    """The (m, n) broadcasting form of the values and first derivatives (the former code)."""
    d = (s - x.take(k))[:, None]
    c0 = c[0].take(k, axis=0)
    c1 = c[1].take(k, axis=0)
    c2 = c[2].take(k, axis=0)
    v = c0 * d
    v += c1
    v *= d
    v += c2
    v *= d
    v += c[3].take(k, axis=0)
    c0 *= 3.0
    c0 *= d
    c1 *= 2.0
    c0 += c1
    c0 *= d
    c0 += c2
    return v, c0


@pytest.mark.parametrize("seed, n, blocks", [(0, 6, 1), (1, 6, 7), (2, 8, 13), (3, 4, 3)])
def test_row_evaluation_equals_the_broadcasting_form_bit_for_bit(seed, n, blocks):
    rng = np.random.default_rng(seed)
    x, c, k, s = _splines(rng, n, blocks)
    ref0 = pathmod.eval_pieces(x, c, k, s)
    np.testing.assert_array_equal(pathmod._eval_rows(x, c, k, s), ref0)
    v, d = pathmod._value_and_slope(x, c, k, s)
    rv, rd = _value_and_slope_direct(x, c, k, s)
    np.testing.assert_array_equal(v, rv)
    np.testing.assert_array_equal(d, rd)
    np.testing.assert_array_equal(v, ref0)
    np.testing.assert_allclose(d, pathmod.eval_pieces(x, c, k, s, 1), rtol=1e-12, atol=1e-12)


def test_decimation_with_row_evaluation_keeps_the_same_knots():
    """decimate_many on two jittery runs: the same knots as when the smoothing evaluates the
    spline in the (m, n) form (monkeypatched back in)."""
    r = robot()
    q, P = spiral(r, 1500)
    rng = np.random.default_rng(5)
    q = q + rng.normal(scale=2e-5, size=q.shape)
    u = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
    half = 700
    u = np.r_[u[:half], u[half:] - u[half]]
    starts = np.array([0, half, q.shape[0]])
    J = r.jacobian(q, pathmod.tool_transform(TOOL_T))
    must = np.zeros(q.shape[0], bool)
    new = pathmod.decimate_many(u, q, J, 0.05, np.radians(0.01), must, starts)
    old_rows, old_vs = pathmod._eval_rows, pathmod._value_and_slope
    try:
        pathmod._eval_rows = lambda x, c, k, s: pathmod.eval_pieces(x, c, k, s)
        pathmod._value_and_slope = _value_and_slope_direct
        ref = pathmod.decimate_many(u, q, J, 0.05, np.radians(0.01), must, starts)
    finally:
        pathmod._eval_rows, pathmod._value_and_slope = old_rows, old_vs
    for a, b in zip(ref, new):
        np.testing.assert_array_equal(a, b)


@pytest.fixture(scope="module")
def two_tools():
    """A spiral timed as two CP runs with different tools (the sampler's per-tool path)."""
    from postproc.timing import time_parameterize

    r = robot()
    n = 1200
    q, P = spiral(r, n)
    tools = np.tile(TOOL_T, (n, 1))
    tools[n // 2 :] = [250.0, 20.0, 40.0]  # off the flange axis: the kernel needs A6 too
    T = r.fk(q)
    P = T[:, :3, 3] + np.einsum("nij,nj->ni", T[:, :3, :3], tools)
    cont = np.r_[False, np.ones(n - 1, bool)]
    v = np.full(n, 0.15)
    res = time_parameterize(r, q, tcp_positions=P, vel_cp=v, continuous=cont, lines=np.arange(n) + 1, tool_offsets=tools)
    assert res.verification.passed
    return r, res, v


@pytest.mark.parametrize("chunk", [8192, 997])
def test_sampled_tcp_speed_is_the_jacobians(two_tools, chunk):
    r, res, v = two_tools
    traj = res.trajectory
    assert len({seg.tool_id for seg in traj.segments if seg.kind == "cp"}) == 2
    sampler = Sampler(traj, v)
    total = traj.sample_count(1000.0)
    mixed = 0
    for a0 in range(0, total, chunk):
        c = sampler.rows(a0, min(total, a0 + chunk), 1000.0)
        if c.speed is None:
            continue
        ref = traj.evaluate(c.t[c.cp_index], xyz=False, speed=True)
        np.testing.assert_allclose(c.speed, ref.tcp_speed, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(c.qd[:, c.cp_index].T, ref.qd, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(c.qdd[:, c.cp_index].T, ref.qdd, rtol=1e-9, atol=1e-8)
        sid = np.clip(np.searchsorted(traj.starts, c.t[c.cp_index], side="right") - 1, 0, len(traj.segments) - 1)
        mixed += len({traj.segments[k].tool_id for k in np.unique(sid).tolist()}) > 1
    if chunk == 8192:
        assert mixed  # a chunk spanning both tools took the per-tool branch


def test_rows_of_a_whole_cp_chunk_have_no_stale_values():
    """The chunk's rows are allocated without a zero fill when every sample is on a CP motion:
    every row must still be written (the end of the segment at rest included)."""
    r = robot()
    q, P = spiral(r, 400)
    spl = pathmod.JointSpline(np.linspace(0.0, 1.0, 40), q[:: 10][:40])
    grid = np.linspace(0.0, 1.0, 200)
    sd = np.full(grid.size, 0.05)
    sd[0] = sd[-1] = 0.0
    x = sd * sd
    ds = np.diff(grid)
    seg = CPSegment(0.0, spl, grid, sd, (x[1:] - x[:-1]) / (2 * ds), np.r_[0.0, np.cumsum(2 * ds / (sd[1:] + sd[:-1]))],
                    np.array([0.0, 1.0]), np.array([0, 1]), 0)
    traj = Trajectory(r, [seg], TOOL_T[None, :], np.array([1, 2]), q[0])
    sampler = Sampler(traj, np.array([1.0, 1.0]))
    total = traj.sample_count(1000.0)
    for _ in range(2):  # twice: fresh allocations may reuse the memory of the first pass
        c = sampler.rows(0, total, 1000.0)
        ref = traj.evaluate(c.t, xyz=False, speed=True)
        assert c.cp_index.size == total
        np.testing.assert_allclose(c.qd.T, ref.qd, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(c.qdd.T, ref.qdd, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(c.speed, ref.tcp_speed, rtol=1e-9, atol=1e-9)
    assert np.all(c.qd[:, -1] == 0.0) and np.all(c.qdd[:, -1] == 0.0)
