"""Random moves: every planned trajectory verifies and is no faster than the joint limits allow."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from postproc.timing import TimingStatus, time_parameterize
from tests.timing.helpers import robot, tcp_of

HOME = np.deg2rad([0, -80, 100, 0, 45, 0])
seeds = st.integers(min_value=0, max_value=2**31 - 1)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seeds)
def test_random_ptp_moves(seed):
    r = robot()
    rng = np.random.default_rng(seed)
    q = HOME + np.deg2rad(rng.uniform(-40, 40, (4, 6)))
    res = time_parameterize(r, q, tcp_positions=tcp_of(r, q), vel_cp=np.full(4, 1.0), continuous=np.zeros(4, bool), lines=np.arange(4))
    assert res.status is TimingStatus.OK and res.verification.passed
    dq = np.abs(np.diff(q, axis=0))
    lower = (dq / r.vmax_rad).max(axis=1) + 0.0
    assert np.all(np.diff(res.time_s) >= lower - 1e-9)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seeds, st.sampled_from([0.05, 0.5, 5.0]))
def test_random_smooth_cp_paths(seed, v):
    r = robot()
    rng = np.random.default_rng(seed)
    way = HOME + np.deg2rad(rng.uniform(-25, 25, (5, 6)))
    q = CubicSpline(np.linspace(0, 1, 5), way)(np.linspace(0, 1, 200))
    res = time_parameterize(r, q, cartesian=np.zeros(200, bool), tcp_positions=tcp_of(r, q), vel_cp=np.full(200, v),
                            continuous=np.r_[False, np.ones(199, bool)], lines=np.arange(200))
    assert res.status in (TimingStatus.OK, TimingStatus.LIMITED), res.message
    ver = res.verification
    assert ver.passed and ver.tcp_speed_ratio <= 1.0
    travel = np.abs(np.diff(q, axis=0)).sum(axis=0)  # no axis can beat its own travel at full speed
    assert res.cycle_time_s >= (travel / r.vmax_rad).max()
