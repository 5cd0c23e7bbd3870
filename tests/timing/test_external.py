"""External axes planned with the robot: a track limiting a CP run, a turntable setting a PTP's time."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from postproc.timing import time_parameterize
from tests.timing.helpers import cp_args, line, robot, tcp_of

verifymod = importlib.import_module("postproc.timing.verify")
MARGIN = 0.01


def test_track_limits_a_cp_run_to_its_trapezoid():
    r = robot()
    q0 = np.deg2rad([10, -60, 100, 20, 40, -10])
    q, P = line(r, q0, [0, 1, 0], 200.0, 201)
    E = np.linspace(0.0, 2000.0, 201)[:, None]  # the track moves 2 m while the TCP moves 0.2 m
    vE, aE = 500.0, 1000.0
    res = time_parameterize(r, q, external=E, external_vmax=[vE], external_amax=[aE], **cp_args(q, P, 1.0))
    assert res.verification.passed, res.message
    v, a = vE * (1 - MARGIN), aE * (1 - MARGIN)
    D = 2000.0
    assert D > v * v / a
    assert res.cycle_time_s == pytest.approx(D / v + v / a, rel=2e-3)
    # E1 at 1 kHz: never above its limit, and it is what limits the run
    top = 0.0
    for c in verifymod.check_chunks(res.trajectory, 1000.0, 20_000):
        top = max(top, float(np.abs(c.qd[:, 6]).max()))
        assert np.all(np.abs(c.qdd[:, 6]) <= aE * 1.005)
    assert v * 0.999 < top <= vE * 1.005
    assert res.verification.joint_vel_ratio.shape == (7,)
    assert res.limited[1:].all() and res.achievable_vel_cp[100] == pytest.approx(0.05 * (1 - MARGIN), rel=2e-3)
    # the robot's own samples keep 6 columns; without the track the run is 5x shorter
    assert next(res.sample(rate_hz=100.0)).q.shape[1] == 6
    free = time_parameterize(r, q, **cp_args(q, P, 1.0))
    assert free.cycle_time_s < 0.5 * res.cycle_time_s


def test_turntable_is_the_slowest_axis_of_a_ptp():
    r = robot()
    q = np.deg2rad([[0, -90, 90, 0, 0, 0], [10, -85, 95, 0, 5, 0]])
    E = np.array([[0.0], [180.0]])  # deg
    vE, aE = 90.0, 180.0
    res = time_parameterize(r, q, tcp_positions=tcp_of(r, q), vel_cp=np.full(2, 2.0), continuous=np.zeros(2, bool),
                            lines=np.array([1, 2]), external=E, external_vmax=[vE], external_amax=[aE], external_rotary=[True])
    assert res.verification.passed, res.message
    j = aE * float(np.min(r.jmax_rad / r.amax_rad))
    D = 180.0
    assert D >= vE * vE / aE + vE * aE / j
    assert res.cycle_time_s == pytest.approx(D / vE + vE / aE + aE / j, rel=1e-6)
    assert res.verification.joint_vel_ratio[6] == pytest.approx(1.0, abs=1e-3)
    # the robot is phase-synchronized with the table: its joints on the straight line, slower than alone
    c = next(res.sample(rate_hz=500.0))
    frac = (c.q - q[0]) / np.where(np.abs(q[1] - q[0]) > 0, q[1] - q[0], 1.0)
    moving = np.abs(q[1] - q[0]) > 0
    assert np.abs(frac[:, moving] - frac[:, moving][:, :1]).max() < 1e-9
    alone = time_parameterize(r, q, tcp_positions=tcp_of(r, q), vel_cp=np.full(2, 2.0), continuous=np.zeros(2, bool), lines=np.array([1, 2]))
    assert alone.cycle_time_s < 0.5 * res.cycle_time_s


def test_timing_inputs_pass_the_external_axes_and_vel_extax():

    from postproc.external import ExternalAxis
    from postproc.timing.inputs import external_inputs

    axes = (ExternalAxis("track", 1, "E1", (0.0, 4000.0), 1500.0, 2000.0), ExternalAxis("turntable", 3, "E3", (-360.0, 360.0), 90.0, 180.0))
    ext = np.full((3, 6), np.nan)
    ext[:, 0] = [0.0, 10.0, 20.0]
    ext[:, 2] = [0.0, 5.0, 5.0]
    tp = type("TP", (), {"external": ext, "external_axes": axes, "__len__": lambda self: 3})()
    kw = external_inputs(tp)
    assert kw["external"].shape == (3, 2) and kw["external_vmax"].tolist() == [1500.0, 90.0]
    assert kw["external_rotary"].tolist() == [False, True] and kw["external_names"] == ("E1", "E3")
    tp.vel_extax = 50.0
    tp.acc_extax = [100.0, 100.0, 20.0, 100.0, 100.0, 100.0]
    kw = external_inputs(tp)
    assert kw["external_vmax"].tolist() == [750.0, 45.0] and kw["external_amax"].tolist() == pytest.approx([2000.0, 36.0])
    assert external_inputs(type("TP", (), {"external": None, "external_axes": (), "__len__": lambda self: 3})()) == {}
