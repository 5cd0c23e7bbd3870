"""The all-runs-at-once forms of the timing stage against the per-run code they replace, bit for bit.

- ``flat.search_runs`` / ``interval_runs`` / ``interp_runs``: per-run ``np.searchsorted`` and
  ``np.interp`` on runs laid end to end, exact also where the keys (value + 2·run) round;
- the stage's per-point results (times, achievable and profile speeds) against the former
  per-run loops, monkeypatched back in (copies below);
- the blocked forms (``toppra_adapter._sample_bounds``, ``path._errors``): any block size gives
  the values of one block;
- tool changes and corners without the temporaries of the former expressions;
- toppra imported without matplotlib.
"""

from __future__ import annotations

import importlib
import itertools
import math
import subprocess
import sys

import numpy as np
import pytest

from postproc.timing import flat, time_parameterize, toppra_adapter
from postproc.timing import path as pathmod
from postproc.timing.trajectory import CPSegment
from tests.timing.helpers import TOOL_T, robot, spiral
from tests.timing.test_batch import kw_of, zigzag

stage = importlib.import_module("postproc.timing.stage")


def _runs(rng, R, lo=1, hi=30, close=False):
    """R runs of sorted values in [0, 1] (with repeats across runs; ``close``: pairs 1e-15 apart)."""
    sizes = rng.integers(lo, hi, size=R)
    vals = []
    for m in sizes:
        v = np.sort(rng.uniform(0.0, 1.0, m))
        if close and m > 1:
            v[1::2] = v[::2][: v[1::2].size] + 1e-15 * rng.integers(1, 3, v[1::2].size)
            v = np.sort(v)
        vals.append(v)
    return vals, flat.starts(sizes)


@pytest.mark.parametrize("seed, R, close", [(0, 5, False), (1, 300, False), (2, 6000, True), (3, 40, True)])
@pytest.mark.parametrize("side", ["left", "right"])
def test_search_runs_is_searchsorted_of_every_run(seed, R, close, side):
    rng = np.random.default_rng(seed)
    xs, xst = _runs(rng, R, close=close)
    qs = []
    for x in xs:  # random values, the run's own values (ties) and the ends
        q = np.r_[rng.uniform(-0.1, 1.1, int(rng.integers(0, 20))), x[rng.integers(0, x.size, 3)], 0.0, 1.0, x + 1e-16]
        qs.append(np.sort(q))
    qst = flat.starts([q.size for q in qs])
    got = flat.search_runs(np.concatenate(xs), xst, np.concatenate(qs), qst, side)
    want = np.concatenate([np.searchsorted(x, q, side=side) for x, q in zip(xs, qs)])
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("seed, R", [(4, 7), (5, 2500)])
def test_interval_runs_and_interp_runs_are_those_of_every_run(seed, R):
    rng = np.random.default_rng(seed)
    xs, xst = _runs(rng, R, lo=2, close=True)
    fs = [rng.uniform(0.0, 3.0, x.size) * 10.0 ** rng.uniform(-3, 3) for x in xs]
    qs = [np.sort(np.r_[rng.uniform(-0.05, 1.05, int(rng.integers(1, 25))), x[rng.integers(0, x.size, 2)], x[0], x[-1]]) for x in xs]
    qst = flat.starts([q.size for q in qs])
    x, q = np.concatenate(xs), np.concatenate(qs)
    k = flat.interval_runs(x, xst, q, qst)
    want_k = np.concatenate([np.clip(np.searchsorted(xx, qq, side="right") - 1, 0, xx.size - 2) + a for xx, qq, a in zip(xs, qs, xst)])
    np.testing.assert_array_equal(k, want_k)
    got = flat.interp_runs(q, qst, x, xst, np.concatenate(fs))
    want = np.concatenate([np.interp(qq, xx, ff) for xx, qq, ff in zip(xs, qs, fs)])
    np.testing.assert_array_equal(got, want)


# -- the former per-run loops of time_parameterize ------------------------------------------


def _achievable_ref(run, V, tcp_margin):
    bnd = run.bounds
    v_joint = np.sqrt(bnd.x_joint) * bnd.p1 / 1000.0
    ps = run.point_s
    m = ps.size
    res = np.full(m, np.inf)
    right = np.clip(np.searchsorted(ps, bnd.s, side="left"), 1, m - 1)
    left = np.clip(np.searchsorted(ps, bnd.s, side="right"), 1, m - 1)
    np.minimum.at(res, right, v_joint)
    np.minimum.at(res, left, v_joint)
    at_pts = np.interp(ps, bnd.s, v_joint)
    res[1:] = np.minimum(res[1:], np.minimum(at_pts[1:], at_pts[:-1]))
    prog = V[run.first + 1 : run.last + 1]
    vj = res[1:]
    lim = vj < prog * (1.0 - tcp_margin) * (1.0 - 1e-6)
    return np.where(lim, vj, prog), lim


def _achievable_all_ref(cp, fp, V, tcp_margin, achievable, limited):
    for _, run in cp:
        ach, lim = _achievable_ref(run, V, tcp_margin)
        achievable[run.first + 1 : run.last + 1] = ach
        limited[run.first + 1 : run.last + 1] = lim


def _point_times_ref(traj, fp, N):
    times = np.zeros(N)
    for seg in traj.segments:
        if isinstance(seg, CPSegment):
            times[seg.point_index] = seg.t0 + seg.time_at(seg.point_s)
        else:
            times[seg.point] = seg.t0 + seg.duration
    return times


def _profile_speeds_ref(robot_, cp, fp, n, prof_v, traj=None):
    by_tool: dict = {}
    for k, run in cp:
        seg = _profile_speeds_ref.traj.segments[k]
        by_tool.setdefault(run.tool_id, []).append((run, run.spline(run.point_s, 1)[:, :n], seg.speed_at(run.point_s)))
    for items in by_tool.values():
        p1 = stage.kernels.tcp_speed(robot_, np.concatenate([r.q_points for r, _, _ in items]).T,
                                     np.concatenate([q1 for _, q1, _ in items]).T, items[0][0].tool_t)
        off = 0
        for run, q1, sd in items:
            m = q1.shape[0]
            prof_v[run.first : run.last + 1] = p1[off : off + m] * sd / 1000.0
            off += m


def _program():
    """Rows of LIN points (corners: many runs) at speeds some motions cannot hold, a PTP in
    the middle, and tools that change and change back (runs written tool by tool)."""
    r, q, P = zigzag(rows=10)
    n = len(q)
    kw = kw_of(q, P, 2.0)
    kw["vel_cp"] = np.where(np.arange(n) % 97 < 40, 2.0, 0.05)
    kw["continuous"][n // 2] = False
    tools = np.tile(TOOL_T, (n, 1))
    tools[n // 3 : n // 2] += [0.0, 0.0, 5.0]
    kw["tool_offsets"] = tools
    T = r.fk(q)
    kw["tcp_positions"] = T[:, :3, 3] + np.einsum("nij,nj->ni", T[:, :3, :3], tools)
    return r, q, kw


def test_per_point_results_of_all_runs_at_once_are_those_of_the_per_run_loops(monkeypatch):
    r, q, kw = _program()
    new = time_parameterize(r, q, **kw)
    assert new.stats.cp_segments >= 10 and len({int(t) for t in np.unique(new.trajectory.tools[:, 2])}) == 2
    assert new.limited.any() and not new.limited.all()
    orig_traj = stage.Trajectory

    class _Keep(orig_traj):  # the reference loop of the profile speeds reads the segments of the final trajectory
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            _profile_speeds_ref.traj = self

    monkeypatch.setattr(stage, "Trajectory", _Keep)
    monkeypatch.setattr(stage, "_achievable_all", _achievable_all_ref)
    monkeypatch.setattr(stage, "_point_times", _point_times_ref)
    monkeypatch.setattr(stage, "_profile_speeds", _profile_speeds_ref)
    ref = time_parameterize(r, q, **kw)
    assert ref.cycle_time_s == new.cycle_time_s
    for name in ("time_s", "achievable_vel_cp", "profile_vel_cp", "limited"):
        np.testing.assert_array_equal(getattr(new, name), getattr(ref, name), err_msg=name)
    assert new.limited_lines == ref.limited_lines


def test_tool_changes_are_those_of_the_norm_of_every_step():
    rng = np.random.default_rng(8)
    t = np.repeat(rng.uniform(-100, 100, (40, 3)), rng.integers(1, 50, 40), axis=0)
    t[rng.integers(0, t.shape[0], 20)] += rng.choice([1e-3, -1e-3, 1.0000001e-3, 0.999999e-3, 1e-9], (20, 1)) * rng.normal(size=(20, 3))
    t[rng.integers(0, t.shape[0], 3)] = np.nan
    want = np.r_[True, np.linalg.norm(np.diff(t, axis=0), axis=1) > stage.TOOL_CHANGE_MM]
    np.testing.assert_array_equal(stage._tool_changes(t), want)
    assert stage._tool_changes(np.zeros((0, 3))).shape == (0,)


def test_corners_are_those_of_the_concatenated_directions():
    r = robot()
    q, P = spiral(r, 400, jitter=0.3)
    q = q.copy()
    q[100:110] += 0.2  # a joint jump: corners
    is_cp = np.ones(len(q), bool)
    d = np.c_[np.diff(P, axis=0), pathmod.JOINT_LENGTH_MM * np.diff(q, axis=0)]
    ln = np.linalg.norm(d, axis=1)
    cosang = np.einsum("mi,mi->m", d[:-1], d[1:]) / np.maximum(ln[:-1] * ln[1:], 1e-300)
    want = np.zeros(len(q), bool)
    want[1:-1] = (ln[:-1] >= 0.2) & (ln[1:] >= 0.2) & (cosang < math.cos(math.radians(45.0)))
    got = stage.corners(q, P, is_cp, 45.0, 0.2)
    assert got.any()
    np.testing.assert_array_equal(got, want)


def test_bounds_in_blocks_are_those_of_one_block(monkeypatch):
    r = robot()
    rng = np.random.default_rng(9)
    items = []
    for m in (2, 5, 40, 300):
        x = np.r_[0.0, np.sort(rng.uniform(0, 1, m - 2)), 1.0]
        y = np.deg2rad([0, -60, 100, 0, 45, 0]) + np.cumsum(rng.normal(0, 0.01, (m, 6)), axis=0)
        sp = pathmod.JointSpline(x, y)
        grid = stage.make_grid(x, 1, 50)
        items.append((sp, grid, x, rng.uniform(100, 2000, m - 1)))
    items.append((items[0][0], items[0][1], items[0][2], np.zeros(0)))  # no cap
    vmax, amax = r.vmax_rad, r.amax_rad
    monkeypatch.setattr(toppra_adapter, "SAMPLE_BLOCK", 10**9)
    one = toppra_adapter.bounds_many(r, items, TOOL_T, vmax, amax)
    monkeypatch.setattr(toppra_adapter, "SAMPLE_BLOCK", 7)
    blocks = toppra_adapter.bounds_many(r, items, TOOL_T, vmax, amax)
    for a, b in zip(one, blocks):
        for f in ("s", "q1", "q2", "p1", "x_vel", "x_tcp", "x_acc", "spread", "lo", "hi"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_decimation_errors_in_blocks_are_those_of_one_block(monkeypatch):
    r = robot()
    q, P = spiral(r, 3000, jitter=0.05, seed=3)
    u = pathmod.chord_parameter(q, P)
    J = r.jacobian(q, pathmod.tool_transform(TOOL_T))
    st = np.array([0, 1200, 1202, 3000])  # a long run, one of two points, another
    uu = u.copy()
    for a, b in itertools.pairwise(st):
        uu[a:b] = u[a:b] - u[a]
    must = np.zeros(u.size, bool)
    must[700] = True
    out = []
    for block in (10**9, 1000, 3):
        monkeypatch.setattr(pathmod, "ERROR_BLOCK", block)
        out.append(pathmod.decimate_many(uu, q, J, 0.05, math.radians(0.01), must, st))
    for res in out[1:]:
        for a, b in zip(out[0], res):
            np.testing.assert_array_equal(a, b)


def test_toppra_is_imported_without_matplotlib():
    code = (
        "import sys; from postproc.timing import toppra_adapter as ta; ta._toppra()\n"
        "print('toppra' in sys.modules, 'matplotlib' in sys.modules, 'matplotlib.pyplot' in sys.modules)\n"
        "import toppra.algorithm.algorithm as A, matplotlib.pyplot as plt\n"
        "print(A.plt.plot is plt.plot, type(plt).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["True", "False", "False", "True", "module"]


def test_a_toppra_import_that_fails_with_the_stand_ins_falls_back_to_the_plain_import():
    """Should a toppra version need matplotlib itself while importing, the stand-ins go and
    toppra is imported as usual (then with the real matplotlib)."""
    code = (
        "import sys, importlib.abc\n"
        "class Once(importlib.abc.MetaPathFinder):\n"
        "    hit = False\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name == 'toppra.parametrizer' and not Once.hit:\n"
        "            Once.hit = True\n"
        "            raise ImportError('needs matplotlib now')\n"
        "        return None\n"
        "sys.meta_path.insert(0, Once())\n"
        "from postproc.timing import toppra_adapter as ta; solver = ta._toppra()\n"
        "import matplotlib.pyplot as plt, toppra.algorithm.algorithm as A\n"
        "print(Once.hit, solver is not None, type(plt).__name__, A.plt is plt)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["True", "True", "module", "True"]
