"""The stage's contract: shapes, statuses never None, segments, the CSV, no plotting on import."""

from __future__ import annotations

import io
import subprocess
import sys

import numpy as np
import pytest

from postproc.errors import InputError
from postproc.timing import TimingResult, TimingStatus, time_parameterize
from postproc.timing.trajectory import CPSegment, PTPSegment
from tests.timing.helpers import line, robot, tcp_of


def program():
    """PTP home -> PTP approach -> LIN run (3 speeds) -> PTP retract: 2 + 400 + 1 points."""
    r = robot()
    home = np.deg2rad([0, -90, 90, 0, 0, 0])
    q0 = np.deg2rad([10, -60, 100, 20, 40, -10])
    ql, Pl = line(r, q0, [0, 1, 0.2], 400.0, 400)
    retract = np.deg2rad([0, -80, 90, 0, 20, 0])
    q = np.r_[home[None], ql, retract[None]]
    P = tcp_of(r, q)
    P[1:-1] = Pl
    n = len(q)
    cont = np.r_[False, False, np.ones(399, bool), False]
    v = np.r_[2.0, 2.0, np.full(399, 0.1), 2.0]
    v[150:250] = 0.25
    return r, q, {"tcp_positions": P, "vel_cp": v, "continuous": cont, "lines": np.arange(n) * 2 + 100}


def test_a_program_of_ptp_and_cp_segments():
    r, q, kw = program()
    res = time_parameterize(r, q, **kw)
    assert isinstance(res, TimingResult) and res.status is TimingStatus.OK, res.message
    segs = res.trajectory.segments
    assert [type(s) for s in segs] == [PTPSegment, CPSegment, PTPSegment]
    assert res.stats.ptp_segments == 2 and res.stats.cp_segments == 1
    assert res.cycle_time_s == pytest.approx(sum(s.duration for s in segs))
    # per-point times: home at 0, the approach at the end of the first PTP, monotone after
    assert res.time_s[0] == 0.0 and res.time_s[1] == pytest.approx(segs[0].duration)
    assert np.all(np.diff(res.time_s) >= -1e-12) and res.time_s[-1] == pytest.approx(res.cycle_time_s)
    # the faster stretch is faster
    dt = np.diff(res.time_s)
    assert np.median(dt[160:240]) == pytest.approx(np.median(dt[20:140]) * 0.1 / 0.25, rel=0.01)
    # samples carry the line of their motion
    c = next(res.sample(rate_hz=100.0, chunk=10**6))
    lines = kw["lines"]
    assert set(np.unique(c.line)) <= set(lines.tolist())
    assert c.line[0] == lines[1] and c.line[-1] == lines[-1]
    assert not c.cp[0] and c.cp[len(c) // 2] and not c.cp[-1]
    assert np.isnan(res.achievable_vel_cp[[0, 1, -1]]).all()
    assert res.achievable_vel_cp[2:-1] == pytest.approx(kw["vel_cp"][2:-1])


def test_csv_columns_rate_and_format():
    r, q, kw = program()
    res = time_parameterize(r, q, **kw)
    text = res.write_csv()
    rows = text.splitlines()
    assert rows[0] == ("t,a1,a2,a3,a4,a5,a6,a1_vel,a2_vel,a3_vel,a4_vel,a5_vel,a6_vel,"
                       "a1_acc,a2_acc,a3_acc,a4_acc,a5_acc,a6_acc,x,y,z,tcp_speed,line")
    assert len(rows) - 1 == res.trajectory.sample_count(250.0)
    first = rows[1].split(",")
    assert len(first) == 24 and all(len(f.split(".")[1]) == 6 for f in first[:23]) and "." not in first[23]
    data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    assert np.diff(data[:, 0]) == pytest.approx(np.full(len(data) - 1, 0.004), abs=1e-6)
    assert data[0, 1:7] == pytest.approx(np.rad2deg(q[0]), abs=1e-6)  # degrees
    assert data[-1, 1:7] == pytest.approx(np.rad2deg(q[-1]), abs=1e-6)
    assert data[-1, 7:19] == pytest.approx(np.zeros(12), abs=1e-6)  # at rest at the end
    assert data[0, 19:22] == pytest.approx(kw["tcp_positions"][0], abs=1e-6)
    cp = np.isin(data[:, 23], kw["lines"][2:-1])
    assert 240.0 < data[cp, 22].max() <= 250.0  # mm/s: the CP run's fastest stretch is 0.25 m/s
    assert "-0.000000" not in text
    # a file gets the same text; chunking changes nothing
    buf = io.StringIO()
    assert res.write_csv(buf) is None and buf.getvalue() == text
    small = io.StringIO()
    res.trajectory.write_csv(small, chunk=777)
    assert small.getvalue() == text


def test_sampling_in_chunks_equals_one_pass():
    r, q, kw = program()
    res = time_parameterize(r, q, **kw)
    whole = next(res.sample(rate_hz=250.0, chunk=10**7))
    parts = list(res.sample(rate_hz=250.0, chunk=1000))
    assert len(parts) == -(-len(whole) // 1000)
    for name in ("t", "q", "qd", "qdd", "tcp", "tcp_speed", "line"):
        assert np.array_equal(np.concatenate([getattr(p, name) for p in parts]), getattr(whole, name))


def test_status_is_never_none():
    r, q, kw = program()
    qn = q.copy()
    qn[50] = np.nan  # an unreachable point
    bad = time_parameterize(r, qn, **kw)
    assert bad.status is TimingStatus.FAILED and f"line {kw['lines'][50]}" in bad.message
    assert np.isnan(bad.cycle_time_s) and bad.time_s.shape == (len(q),) and bad.verification is not None
    assert bad.write_csv().count("\n") == 2  # header and the start pose: nothing moves
    empty = time_parameterize(r, np.zeros((0, 6)), tcp_positions=np.zeros((0, 3)), vel_cp=np.zeros(0),
                              continuous=np.zeros(0, bool), lines=np.zeros(0, int))
    assert empty.status is TimingStatus.OK and empty.cycle_time_s == 0.0
    one = time_parameterize(r, q[:1], **{k: v[:1] for k, v in kw.items()})
    assert one.status is TimingStatus.OK and one.cycle_time_s == 0.0 and one.time_s.tolist() == [0.0]


def test_bad_input_raises_input_error():
    r, q, kw = program()
    with pytest.raises(InputError, match="joints must have shape"):
        time_parameterize(r, q[:, :5], **kw)
    with pytest.raises(InputError, match="vel_cp must have shape"):
        time_parameterize(r, q, **{**kw, "vel_cp": kw["vel_cp"][:-1]})
    v = kw["vel_cp"].copy()
    v[10] = 0.0
    with pytest.raises(InputError, match=f"line {kw['lines'][10]}"):
        time_parameterize(r, q, **{**kw, "vel_cp": v})
    with pytest.raises(InputError, match="vel_scale"):
        time_parameterize(r, q, vel_scale=0.0, **kw)


def test_repeated_points_and_a_standing_run():
    r, q, kw = program()
    # every point of the LIN twice: zero-length motions take no time
    idx = np.r_[0, 1, np.repeat(np.arange(2, len(q) - 1), 2), len(q) - 1]
    kw2 = {k: v[idx] for k, v in kw.items()}
    res = time_parameterize(r, q[idx], **kw2)
    ref = time_parameterize(r, q, **kw)
    assert res.status is TimingStatus.OK
    assert res.cycle_time_s == pytest.approx(ref.cycle_time_s, rel=1e-3)
    assert np.all(res.time_s[3:-1:2] == res.time_s[2:-2:2])
    # a CP run that does not move at all
    q3 = np.repeat(q[:1], 4, axis=0)
    res3 = time_parameterize(r, q3, tcp_positions=tcp_of(r, q3), vel_cp=np.full(4, 0.1),
                             continuous=np.array([False, True, True, True]), lines=np.arange(4))
    assert res3.status is TimingStatus.OK and res3.cycle_time_s == 0.0 and not res3.time_s.any()
    q4 = np.r_[q[:2], np.repeat(q[1:2], 3, axis=0), q[2:3]]  # PTP, a standing run, a LIN
    res4 = time_parameterize(r, q4, tcp_positions=tcp_of(r, q4), vel_cp=np.full(6, 0.1),
                             continuous=np.array([False, False, True, True, True, True]), lines=np.arange(6))
    assert np.all(res4.time_s[1:5] == res4.time_s[1]) and res4.time_s[5] > res4.time_s[4]


def test_a_tool_change_splits_the_run():
    r, q, kw = program()
    tools = np.tile([300.0, 0, 0], (len(q), 1))
    tools[200:] = [250.0, 0, 50.0]
    P = np.einsum("nij,nj->ni", r.fk(q)[:, :3, :3], tools) + r.fk(q)[:, :3, 3]
    res = time_parameterize(r, q, **{**kw, "tcp_positions": P})
    assert res.stats.cp_segments == 2 and res.trajectory.tools.shape == (2, 3)
    assert res.verification.passed


def test_palletizer_with_four_axes():
    r = robot("kuka_kr180_r3200_pa")
    q = np.deg2rad([[0, -90, 100, 0], [40, -70, 80, 90], [40, -60, 80, 90]])
    from postproc.kinematics import pose_from_xyzabc

    T = r.fk(q) @ pose_from_xyzabc([0, 0, 200, 0, 0, 0])
    res = time_parameterize(r, q, tcp_positions=T[:, :3, 3], vel_cp=np.full(3, 0.5),
                            continuous=np.array([False, False, True]), lines=np.array([1, 2, 3]))
    assert res.status in (TimingStatus.OK, TimingStatus.LIMITED) and res.verification.passed
    assert res.trajectory.csv_header().startswith("t,a1,a2,a3,a6,a1_vel")


def test_importing_the_stage_loads_neither_toppra_nor_matplotlib():
    code = "import sys, postproc.timing, postproc.commands.time; print('matplotlib' in sys.modules, 'toppra' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def two_lines(angle_deg: float, n: int = 101):
    """Two 100 mm LINs meeting at ``angle_deg`` (0: straight on, 180: reversal), dense points."""
    r = robot()
    q0 = np.deg2rad([0, -60, 100, 0, 45, 0])
    from tests.timing.helpers import TOOL, joints_along

    T0 = r.fk(q0) @ TOOL
    a = np.radians(angle_deg)
    d1, d2 = np.array([0.0, 1.0, 0.0]), np.array([0.0, np.cos(a), np.sin(a)])
    f = np.linspace(0.0, 100.0, n)
    pts = np.r_[T0[:3, 3] + f[:, None] * d1, T0[:3, 3] + 100.0 * d1 + f[1:, None] * d2]
    poses = np.repeat(T0[None], len(pts), axis=0)
    poses[:, :3, 3] = pts
    return r, joints_along(r, poses, q0), pts


@pytest.mark.parametrize("angle, stops", [(90.0, True), (180.0, True), (20.0, False)])
def test_sharp_corners_and_reversals_stop_the_robot(angle, stops):
    r, q, P = two_lines(angle)
    from tests.timing.helpers import cp_args

    res = time_parameterize(r, q, **cp_args(q, P, 0.2))
    assert res.verification.passed, res.message
    assert res.stats.cp_segments == (2 if stops else 1)
    corner = 100
    assert (res.profile_vel_cp[corner] < 1e-9) == stops
    # a stop is not a speed limit; a bend passed within 0.05 mm is (about 3 mm of radius)
    assert res.status is (TimingStatus.OK if stops else TimingStatus.LIMITED)
    if not stops:
        assert 0.05 < res.profile_vel_cp[corner] < 0.2 and res.limited[corner]
    if stops:  # each leg: 100 mm from rest to rest
        legs = [s.duration for s in res.trajectory.segments]
        assert legs[0] == pytest.approx(legs[1], rel=0.05) and min(legs) > 0.1 / 0.2
