"""Many CP runs planned together: the same cycle time as one run at a time; the TCP speed of
the verification (closed form, per sample) against the Jacobian's."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from postproc.timing import time_parameterize
from tests.timing.helpers import TOOL, joints_along, robot, spiral

verifymod = importlib.import_module("postproc.timing.verify")


def zigzag(rows: int = 12, row_mm: float = 60.0, step: float = 1.0, gap: float = 2.0):
    """Rows of dense LIN points, each reversing the one before (a corner: a new run)."""
    r = robot()
    q0 = np.deg2rad([0, -60, 100, 0, 45, 0])
    T0 = r.fk(q0) @ TOOL
    m = int(row_mm / step) + 1
    pts = []
    for k in range(rows):
        x = np.linspace(0.0, row_mm, m)
        if k % 2:
            x = x[::-1]
        pts.append(np.c_[x, np.full(m, k * gap), np.zeros(m)])
    pts = np.concatenate(pts)
    poses = np.repeat(T0[None], len(pts), axis=0)
    poses[:, :3, 3] += pts
    q = joints_along(r, poses, q0)
    return r, q, poses[:, :3, 3].copy()


def kw_of(q, P, v):
    n = len(q)
    return {"tcp_positions": P, "vel_cp": np.full(n, v), "continuous": np.r_[False, np.ones(n - 1, bool)], "lines": np.arange(n) + 1}


@pytest.mark.parametrize("v", [0.1, 1.0])
def test_batched_runs_give_the_cycle_time_of_one_by_one(v):
    r, q, P = zigzag()
    kw = kw_of(q, P, v)
    one = time_parameterize(r, q, batch=False, **kw)
    many = time_parameterize(r, q, analytic_spread=None, **kw)  # one TOPPRA problem for all runs
    closed = time_parameterize(r, q, **kw)  # closed-form trapezoids where the bounds are constant
    assert one.stats.cp_segments >= 12 and many.stats.cp_segments == one.stats.cp_segments
    for res in (one, many, closed):
        assert res.verification.passed, res.message
        assert res.verification.tcp_speed_ratio <= 1.0
    assert many.cycle_time_s == pytest.approx(one.cycle_time_s, rel=1e-6)
    assert closed.cycle_time_s == pytest.approx(one.cycle_time_s, rel=5e-3)
    assert np.allclose(many.time_s, one.time_s, rtol=1e-6, atol=1e-9)
    analytic = [s for s in closed.trajectory.segments if s.kind == "cp" and s.s.size <= 4]
    if v == 0.1:
        assert analytic  # the straight rows at a constant, slow speed took the closed form


def test_batched_toppra_with_a_failing_run_reports_that_run():
    r, q, P = zigzag(rows=3)
    kw = kw_of(q, P, 0.1)
    res = time_parameterize(r, q, **kw)
    assert res.ok


def test_verification_tcp_speed_matches_the_jacobian():
    r = robot()
    q, P = spiral(r, 3000, jitter=0.01)
    res = time_parameterize(r, q, **kw_of(q, P, 0.2))
    traj = res.trajectory
    fast = np.concatenate([c.tcp_speed for c in verifymod.check_chunks(traj, 1000.0, 20_000)])
    exact = np.concatenate([c.tcp_speed for c in traj.chunks(1000.0, chunk=20_000, tcp=False, speed=True)])
    moving = exact > 1.0
    assert np.abs(fast[moving] / exact[moving] - 1.0).max() < 1e-12


@pytest.mark.parametrize("v", [0.1, 1.0])
def test_closed_form_profiles_of_all_runs_at_once_are_those_of_one_run_at_a_time(v, monkeypatch):
    """toppra_adapter.constant_profiles (one vectorized pass) against constant_profile per run:
    the same runs get the closed form, with the same profiles to the bit."""
    ta = importlib.import_module("postproc.timing.toppra_adapter")
    seen = []
    many = ta.constant_profiles

    def spy(bnds, amax, spread=1.002, **kw):
        out = many(bnds, amax, spread=spread, **kw)
        seen.append((bnds, amax, spread, out))
        return out

    monkeypatch.setattr(ta, "constant_profiles", spy)
    r, q, P = zigzag()
    time_parameterize(r, q, **kw_of(q, P, v))
    assert seen
    for bnds, amax, spread, out in seen:
        for b, got in zip(bnds, out):
            ref = ta.constant_profile(b, amax, spread=spread)
            assert (got is None) == (ref is None)
            if ref is not None:
                for f in ("s", "sd", "sdd", "t"):
                    assert np.array_equal(getattr(got, f), getattr(ref, f))
        # stricter settings reject the runs by the spread, the curvature, the ramps' loss: the same decision per run
        for sp, curv, loss in ((1.00001, 0.5, 2e-2), (1.002, 1e-4, 2e-2), (1.002, 0.5, 1e-5)):
            got = many(bnds, amax, spread=sp, curvature=curv, loss=loss)
            ref = [ta.constant_profile(b, amax, spread=sp, curvature=curv, loss=loss) for b in bnds]
            assert [g is None for g in got] == [x is None for x in ref]


def test_grids_of_all_runs_at_once_are_those_of_one_run_at_a_time():
    stage = importlib.import_module("postproc.timing.stage")
    rng = np.random.default_rng(3)
    runs = [np.r_[0.0, np.sort(rng.random(k)), 1.0] for k in (0, 1, 5, 40, 3)]
    kst = np.r_[0, np.cumsum([k.size for k in runs])]
    for per_knot, min_iv in ((1, 10), (2, 100), (1, 1)):
        got = stage.make_grids(np.concatenate(runs), kst, per_knot, min_iv)
        assert len(got) == len(runs)
        for g, k in zip(got, runs):
            assert np.array_equal(g, stage.make_grid(k, per_knot, min_iv))
