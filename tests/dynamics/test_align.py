"""Aligning the force log with the timed path: by time and by path fraction."""

from __future__ import annotations

import numpy as np
import pytest

from postproc.dynamics import (
    ForceLog,
    align,
    parse_lines,
    read_force_log,
    torque_series,
    window_of,
)
from postproc.dynamics.align import path_length
from postproc.dynamics.series import base_transforms
from postproc.errors import InputError
from postproc.kinematics.frames import invert_transforms
from tests.dynamics.helpers import FORCES, SPIRAL_LINES, cone, generator


def _log(t):
    t = np.asarray(t, dtype=float)
    return ForceLog(t, np.c_[np.full(len(t), 500.0), np.zeros((len(t), 2))], np.zeros((len(t), 3)))


def test_window_of_lines():
    _, toolpath, _, timing = cone()
    w = window_of(toolpath.line, timing.time_s, timing.cycle_time_s, SPIRAL_LINES)
    # the spiral's motions: from the point of line 23 (reached after the plunge) to line 2524
    assert toolpath.line[w.first - 1] == 23 and toolpath.line[w.first] == 24 and toolpath.line[w.last] == 2524
    assert w.t0 == timing.time_s[w.first - 1] and w.t1 == timing.time_s[w.last]
    whole = window_of(toolpath.line, timing.time_s, timing.cycle_time_s, None)
    assert whole.t0 == 0.0 and whole.t1 == timing.cycle_time_s
    with pytest.raises(InputError, match="no motion"):
        window_of(toolpath.line, timing.time_s, timing.cycle_time_s, (3000, 3100))
    assert parse_lines("24-2524") == (24, 2524) and parse_lines("30") == (30, 30)
    for bad in ("a-b", "10-5", "0-3", "1-2-3"):
        with pytest.raises(InputError):
            parse_lines(bad)


def test_time_alignment_starts_the_log_with_the_window_and_drops_the_rest():
    _, toolpath, _, timing = cone()
    traj = timing.trajectory
    w = window_of(toolpath.line, timing.time_s, timing.cycle_time_s, SPIRAL_LINES)
    t_log = 100.0 + np.arange(0.0, 50.0, 0.02)  # a logger clock that started at 100 s, longer than the window
    a = align(t_log, traj, w, "time")
    assert a.t[0] == pytest.approx(w.t0)
    np.testing.assert_allclose(np.diff(a.t), 0.02, atol=1e-9)  # time is not stretched
    assert a.dropped_before == 0 and a.dropped_after == len(t_log) - a.kept.sum() > 0
    assert a.t[-1] <= w.t1 and w.t1 - a.t[-1] < 0.02
    b = align(t_log, traj, w, "time", offset_s=-1.0)  # the first second falls before the window
    assert b.dropped_before == 50 and b.t[0] == pytest.approx(w.t0, abs=1e-9)
    np.testing.assert_allclose(b.t[:10], a.t[:10], atol=1e-9)
    c = align(t_log, traj, w, "time", offset_s=2.5)
    assert c.t[0] == pytest.approx(w.t0 + 2.5)


def test_fraction_alignment_is_by_path_length():
    _, toolpath, _, timing = cone()
    traj = timing.trajectory
    w = window_of(toolpath.line, timing.time_s, timing.cycle_time_s, SPIRAL_LINES)
    t_log = np.linspace(0.0, 30.0, 301)  # shorter than the window: stretched onto it
    a = align(t_log, traj, w, "fraction")
    assert a.kept.all() and a.t[0] == pytest.approx(w.t0) and a.t[-1] == pytest.approx(w.t1)
    ts, length = path_length(traj, w.t0, w.t1)
    at = np.interp(a.t, ts, length)
    np.testing.assert_allclose(at / length[-1], t_log / 30.0, atol=1e-6)
    # the robot accelerates from rest: the early samples are later than a uniform time stretch
    uniform = w.t0 + t_log / 30.0 * (w.t1 - w.t0)
    assert (a.t[1:5] > uniform[1:5]).all()
    with pytest.raises(InputError, match="--align time only"):
        align(t_log, traj, w, "fraction", offset_s=1.0)
    with pytest.raises(InputError, match="alignment"):
        align(t_log, traj, w, "speed")


def test_fraction_puts_the_sample_log_where_it_was_recorded_and_time_does_not():
    """The sample log was made at 50 mm/s along the spiral; by path fraction every sample lands
    on the TCP position it was computed at (within the timing's 0.05 mm path tolerance and the
    spline's chords), by time the samples lag where our timed path accelerates from rest."""
    robot, toolpath, _, timing = cone()
    t, pos, _, _, _ = generator().run_samples()
    to_base = invert_transforms(base_transforms(toolpath)[0])
    log = read_force_log(FORCES)
    err = {}
    for mode in ("fraction", "time"):
        s = torque_series(robot, toolpath, timing, log, mode=mode, lines=SPIRAL_LINES)
        assert len(s) == len(log) == len(t)
        p = (to_base @ s.tcp)[:, :3, 3]
        err[mode] = np.linalg.norm(p - pos, axis=1)
    assert err["fraction"].max() < 0.3, err["fraction"].max()
    assert err["time"].max() > 2.0, err["time"].max()


def test_no_sample_on_the_program_is_an_input_error():
    robot, toolpath, _, timing = cone()
    with pytest.raises(InputError, match="no sample"):
        torque_series(robot, toolpath, timing, _log([0.0, 1.0]), mode="time", offset_s=500.0)
