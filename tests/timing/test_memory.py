"""The bounded-memory forms of the timing stage against the whole-array forms they replace, bit for bit.

At a million points the stage held (M, 6, 6) Jacobians, (M, n) work arrays and copies of its
inputs at once (0.6 GB above them); these forms work in blocks or without the copies:

- ``path.decimate_many`` with the Jacobian as a function (evaluated in blocks every round)
  against the same with the array, and ``path._smooth`` in blocks cut at interval starts
  against the former whole-array form (copied below);
- ``path.chord_steps``, ``stage.corners``, ``stage._tool_changes``, ``path.densify`` in blocks;
- ``flat.search_runs`` / ``interval_runs`` / ``interp_runs`` by ranges of runs, and the
  stage's per-point results with small blocks;
- ``timing_inputs``' single tool offset (3,) and no CIRC points (None) against the
  per-point arrays they stand for;
- the stage as a whole: long runs with the Jacobian evaluated in blocks (``JACOBIAN_RESIDENT``
  0) give the result of the resident Jacobian.
"""

from __future__ import annotations

import importlib
import itertools
import math
from types import SimpleNamespace

import numpy as np
import pytest

from postproc.timing import flat, time_parameterize
from postproc.timing import path as pathmod
from tests.timing.helpers import TOOL_T, robot, spiral
from tests.timing.test_flat import (
    _program,  # runs, a PTP, tools that change and change back
)

stage = importlib.import_module("postproc.timing.stage")
inputs_mod = importlib.import_module("postproc.timing.inputs")


def _jittery(n=3000, seed=3):
    r = robot()
    q, P = spiral(r, n, jitter=0.05, seed=seed)
    u = pathmod.chord_parameter(q, P)
    st = np.array([0, 1200, 1202, n])  # a long run, one of two points, another
    uu = u.copy()
    for a, b in itertools.pairwise(st):
        uu[a:b] = u[a:b] - u[a]
    must = np.zeros(n, bool)
    must[700] = True
    return r, q, P, uu, st, must


def _smooth_whole(u, q, idx, qk, fixed, kstarts, k, iters):
    """The former ``path._smooth``: every smoothing step on (M, n) arrays."""
    K = idx.size
    if iters <= 0 or not (~fixed).any():
        return qk
    uk = u[idx]
    ukk = uk.take(k)
    wr = (u - ukk) / (uk.take(k + 1) - ukk)
    wl = 1.0 - wr
    den = pathmod._interval_sums(k, wl, K)
    den[1:] += pathmod._interval_sums(k, wr, K)[:-1]
    free = np.flatnonzero(~fixed & (den > 0))
    inv = 1.0 / den[free]
    for _ in range(iters):
        c = pathmod.fit_many(uk, qk, kstarts)
        e = pathmod._eval_rows(uk, c, k, u)
        e -= q
        we = e * wl[:, None]
        num = pathmod._interval_sums(k, we, K)
        np.subtract(e, we, out=e)
        num[1:] += pathmod._interval_sums(k, e, K)[:-1]
        qk[free] -= num[free] * inv[:, None]
    return qk


@pytest.mark.parametrize("jblock", [None, 1, 3])
def test_decimation_with_the_jacobian_as_a_function_is_that_with_the_array(monkeypatch, jblock):
    r, q, _, u, st, must = _jittery()
    T = pathmod.tool_transform(TOOL_T)
    ref = pathmod.decimate_many(u, q, r.jacobian(q, T), 0.05, math.radians(0.01), must, st)
    monkeypatch.setattr(pathmod, "ERROR_BLOCK", 97)  # blocks of the errors that do not divide the runs
    if jblock is not None:
        monkeypatch.setattr(pathmod, "JACOBIAN_BLOCK", jblock * 97)
    got = pathmod.decimate_many(u, q, lambda qb: r.jacobian(qb, T), 0.05, math.radians(0.01), must, st)
    for a, b in zip(ref, got):
        np.testing.assert_array_equal(a, b)


def test_decimation_with_external_axes_and_the_jacobian_as_a_function():
    r, q, _, u, st, must = _jittery(1500, seed=4)
    T = pathmod.tool_transform(TOOL_T)
    ev = np.c_[np.linspace(0.0, 300.0, q.shape[0]), np.sin(np.linspace(0.0, 3.0, q.shape[0]))]
    extra = (ev, np.array([0.05, 0.01]), np.array([1.0, 0.2]))
    ref = pathmod.decimate_many(u, q, r.jacobian(q, T), 0.05, math.radians(0.01), must, st, extra=extra)
    got = pathmod.decimate_many(u, q, lambda qb: r.jacobian(qb, T), 0.05, math.radians(0.01), must, st, extra=extra)
    for a, b in zip(ref, got):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("block", [1, 5, 64, 1000])
def test_smoothing_in_blocks_is_the_whole_array_form(monkeypatch, block):
    _, q, _, u, st, _ = _jittery()
    keep = np.zeros(u.size, bool)
    keep[st[:-1]] = keep[st[1:] - 1] = True
    keep[::17] = True
    keep[1500:1800:3] = True  # a dense stretch and long intervals beside it
    idx = np.flatnonzero(keep)
    kst = np.r_[0, np.flatnonzero(np.diff(np.searchsorted(st, idx, side="right"))) + 1, idx.size]
    fixed = np.zeros(idx.size, bool)
    fixed[kst[:-1]] = fixed[kst[1:] - 1] = True
    k = pathmod._intervals(keep, st[1:] - 1)
    want = _smooth_whole(u, q, idx, q[idx].copy(), fixed, kst, k, 2)
    monkeypatch.setattr(pathmod, "SMOOTH_BLOCK", block)
    got = pathmod._smooth(u, q, idx, q[idx].copy(), fixed, kst, k, 2)
    np.testing.assert_array_equal(got, want)


def test_block_cuts_start_intervals():
    k = np.repeat(np.arange(50), np.random.default_rng(1).integers(1, 30, 50))
    cuts = pathmod._block_cuts(k, 40)
    assert cuts[0] == 0 and cuts[-1] == k.size and np.all(np.diff(cuts) > 0)
    assert np.all(k[cuts[1:-1]] != k[cuts[1:-1] - 1])
    np.testing.assert_array_equal(pathmod._block_cuts(k, 10**6), [0, k.size])


@pytest.mark.parametrize("block", [1, 7, 10**6])
def test_chord_steps_in_blocks_are_those_of_the_differences(monkeypatch, block):
    r = robot()
    q, P = spiral(r, 500, jitter=0.2)
    dp, dq = np.diff(P, axis=0), np.diff(q, axis=0)
    want = np.sqrt(np.einsum("mi,mi->m", dp, dp) + pathmod.JOINT_LENGTH_MM**2 * np.einsum("mi,mi->m", dq, dq))
    monkeypatch.setattr(pathmod, "STEP_BLOCK", block)
    np.testing.assert_array_equal(pathmod.chord_steps(q, P), want)
    assert pathmod.chord_steps(q[:1], P[:1]).shape == (0,)


@pytest.mark.parametrize("block", [1, 2, 13])
def test_corners_and_tool_changes_in_blocks(monkeypatch, block):
    r = robot()
    q, P = spiral(r, 400, jitter=0.3)
    q = q.copy()
    q[100:110] += 0.2
    is_cp = np.ones(len(q), bool)
    is_cp[[50, 51, 200]] = False
    rng = np.random.default_rng(8)
    t = np.repeat(rng.uniform(-100, 100, (40, 3)), rng.integers(1, 20, 40), axis=0)
    t[rng.integers(0, t.shape[0], 20)] += 1e-3 * rng.normal(size=(20, 3))
    t[rng.integers(0, t.shape[0], 3)] = np.nan
    want_c = stage.corners(q, P, is_cp, 45.0, 0.2)
    want_t = stage._tool_changes(t)
    assert want_c.any() and want_t[1:].any()
    short = [(stage.corners(q[:m], P[:m], is_cp[:m], 45.0, 0.2), stage._tool_changes(t[:m])) for m in range(5)]
    monkeypatch.setattr(stage, "CORNER_BLOCK", block)
    np.testing.assert_array_equal(stage.corners(q, P, is_cp, 45.0, 0.2), want_c)
    np.testing.assert_array_equal(stage._tool_changes(t), want_t)
    for m, (c, tc) in enumerate(short):
        np.testing.assert_array_equal(stage.corners(q[:m], P[:m], is_cp[:m], 45.0, 0.2), c)
        np.testing.assert_array_equal(stage._tool_changes(t[:m]), tc)


def test_densify_in_blocks(monkeypatch):
    """A LIN far from its joint chord and CIRCs: the check's blocks do not change the points."""
    r = robot()
    q, P = spiral(r, 300, step=6.0)
    cart = np.ones(len(q), bool)
    aux = np.full((len(q), 3), np.nan)
    aux[5::7] = 0.5 * (P[4::7] + P[5::7])[: aux[5::7].shape[0]] + [0.0, 0.0, 0.3]
    want = pathmod.densify(r, q, P, TOOL_T, cart, aux, 0.05, math.radians(0.01))
    assert want.q.shape[0] > q.shape[0]
    monkeypatch.setattr(pathmod, "CHECK_BLOCK", 7)
    got = pathmod.densify(r, q, P, TOOL_T, cart, aux, 0.05, math.radians(0.01))
    for f in ("q", "p", "owner", "original", "fallback"):
        np.testing.assert_array_equal(getattr(got, f), getattr(want, f), err_msg=f)


@pytest.mark.parametrize("block", [1, 3, 50])
def test_flat_searches_by_ranges_of_runs(monkeypatch, block):
    rng = np.random.default_rng(11)
    xs, qs, fs = [], [], []
    for m in rng.integers(2, 30, size=300):
        x = np.sort(rng.uniform(0.0, 1.0, m))
        xs.append(x)
        fs.append(rng.uniform(0.0, 3.0, m))
        qs.append(np.sort(np.r_[rng.uniform(-0.05, 1.05, int(rng.integers(0, 25))), x[rng.integers(0, m, 2)]]))
    xst, qst = flat.starts([x.size for x in xs]), flat.starts([q.size for q in qs])
    x, q, f = np.concatenate(xs), np.concatenate(qs), np.concatenate(fs)
    want = [flat.search_runs(x, xst, q, qst, side) for side in ("left", "right")]
    want += [flat.interval_runs(x, xst, q, qst), flat.interp_runs(q, qst, x, xst, f)]
    monkeypatch.setattr(flat, "BLOCK", block)
    assert len(flat.run_blocks(qst)) > 1
    got = [flat.search_runs(x, xst, q, qst, side) for side in ("left", "right")]
    got += [flat.interval_runs(x, xst, q, qst), flat.interp_runs(q, qst, x, xst, f)]
    for a, b in zip(want, got):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)


def test_run_blocks_cover_the_runs():
    qst = flat.starts([0, 5, 0, 100, 3, 3, 0])
    for block in (1, 4, 10, 1000):
        b = flat.run_blocks(qst, block)
        assert b[0][0] == 0 and b[-1][1] == qst.size - 1
        assert all(r0 < r1 for r0, r1 in b) and all(b[i][1] == b[i + 1][0] for i in range(len(b) - 1))
    assert flat.run_blocks(np.array([0])) == [(0, 0)]


def _same_result(a, b):
    assert a.status == b.status and a.message == b.message and a.cycle_time_s == b.cycle_time_s
    for name in ("time_s", "achievable_vel_cp", "profile_vel_cp", "limited", "peak_jerk"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.limited_lines == b.limited_lines
    va, vb = a.verification, b.verification
    np.testing.assert_array_equal(va.joint_vel_ratio, vb.joint_vel_ratio)
    np.testing.assert_array_equal(va.joint_acc_ratio, vb.joint_acc_ratio)
    assert va.tcp_speed_ratio == vb.tcp_speed_ratio and va.worst == vb.worst
    assert len(a.trajectory.segments) == len(b.trajectory.segments)
    for sa, sb in zip(a.trajectory.segments, b.trajectory.segments):
        assert sa.kind == sb.kind and sa.t0 == sb.t0
        if sa.kind == "cp":
            for f in ("s", "sd", "sdd", "tk", "point_s", "point_index"):
                np.testing.assert_array_equal(getattr(sa, f), getattr(sb, f), err_msg=f)
            np.testing.assert_array_equal(sa.spline.c, sb.spline.c)


def test_per_point_results_in_small_blocks(monkeypatch):
    """Times, achievable and profile speeds with blocks smaller than the runs (two tools, PTP)."""
    r, q, kw = _program()
    want = time_parameterize(r, q, **kw)
    assert want.stats.cp_segments >= 10 and want.limited.any()
    monkeypatch.setattr(stage, "TCP_SPEED_BLOCK", 37)
    monkeypatch.setattr(flat, "BLOCK", 53)
    _same_result(time_parameterize(r, q, **kw), want)


def test_long_runs_with_the_jacobian_in_blocks(monkeypatch):
    """Every run's decimation with the Jacobian evaluated in blocks (as runs beyond
    JACOBIAN_RESIDENT points have it): the result of the resident one."""
    r, q, kw = _program()
    want = time_parameterize(r, q, **kw)
    monkeypatch.setattr(stage, "JACOBIAN_RESIDENT", 0)
    monkeypatch.setattr(pathmod, "JACOBIAN_BLOCK", 2 * pathmod.ERROR_BLOCK)
    monkeypatch.setattr(pathmod, "SMOOTH_BLOCK", 100)
    monkeypatch.setattr(pathmod, "STEP_BLOCK", 100)
    monkeypatch.setattr(stage, "CORNER_BLOCK", 100)
    _same_result(time_parameterize(r, q, **kw), want)


def test_one_tool_offset_and_no_circ_points_are_the_per_point_arrays():
    """``timing_inputs`` passes one tool as (3,) and no CIRC points as None: the plan of the
    (N, 3) tool offsets and the NaN auxiliary points they stand for."""
    r = robot()
    q, P = spiral(r, 800, jitter=0.02)
    n = len(q)
    kw = {"tcp_positions": P, "vel_cp": np.full(n, 0.2), "continuous": np.r_[False, np.ones(n - 1, bool)], "lines": np.arange(n) + 1}
    want = time_parameterize(r, q, tool_offsets=np.tile(TOOL_T, (n, 1)), aux_positions=np.full((n, 3), np.nan), **kw)
    _same_result(time_parameterize(r, q, tool_offsets=TOOL_T.copy(), aux_positions=None, **kw), want)


def test_timing_inputs_of_one_tool_without_circ():
    from postproc.krl.ir import MOTION_KINDS

    n = 4
    F = np.tile(np.eye(4), (n, 1, 1))
    F[:, :3, 3] = np.arange(3 * n).reshape(n, 3)
    tool = SimpleNamespace(as_array=lambda: np.array([0.0, 0.0, 200.0, 0.0, 0.0, 0.0]))
    tp = type("TP", (SimpleNamespace,), {"__len__": lambda self: n})(
        tools=[tool], tool_id=np.zeros(n, np.int64), flange2robot=F, kind=np.full(n, MOTION_KINDS.index("LIN")),
        continuous=np.r_[False, np.ones(n - 1, bool)], aux=np.full((n, 6), np.nan), vel_cp=np.full(n, 0.2),
        line=np.arange(n) + 1,
    )
    kw = inputs_mod.timing_inputs(None, tp, None)
    assert kw["aux_positions"] is None
    np.testing.assert_array_equal(kw["tool_offsets"], [0.0, 0.0, 200.0])
    np.testing.assert_array_equal(kw["tcp_positions"], F[:, :3, 3] + [0.0, 0.0, 200.0])
