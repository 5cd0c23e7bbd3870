"""ruckig behind a status: jerk-limited, phase-synchronized PTP moves, never None.

A PTP move goes from rest to rest; with ``Synchronization.Phase`` every axis follows the
same normalized profile, so the joints move on the straight line between the two
configurations and start and stop together, as a controller's PTP does. The community
ruckig plans state to state only (intermediate waypoints need its cloud service), which
is all a PTP, approach or retract move needs.

The result keeps ruckig's seven-phase profile of every axis (durations, jerks and the
state at each phase start), so :mod:`postproc.timing.trajectory` evaluates it vectorized
instead of calling ``Trajectory.at_time`` sample by sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class PTPPlan:
    """``ok`` False: ``message`` names the problem. Per axis (n, ·): ``tb`` (n, 8) phase start
    times (tb[:, 0] = 0, tb[:, 7] = duration), ``j`` (n, 7) jerk, ``a``, ``v``, ``p`` (n, 7)
    acceleration, velocity and position at each phase start."""

    ok: bool
    message: str
    duration: float
    tb: np.ndarray
    j: np.ndarray
    a: np.ndarray
    v: np.ndarray
    p: np.ndarray


class PTPPlanner:
    """Reusable ruckig instance for ``n`` axes with fixed limits (rad/s, rad/s², rad/s³)."""

    def __init__(self, vmax: np.ndarray, amax: np.ndarray, jmax: np.ndarray):
        from ruckig import InputParameter, Ruckig, Synchronization, Trajectory

        self.n = len(vmax)
        self._otg = Ruckig(self.n)
        self._inp = InputParameter(self.n)
        self._traj = Trajectory(self.n)
        self._inp.max_velocity = [float(v) for v in vmax]
        self._inp.max_acceleration = [float(v) for v in amax]
        self._inp.max_jerk = [float(v) for v in jmax]
        self._inp.current_velocity = [0.0] * self.n
        self._inp.current_acceleration = [0.0] * self.n
        self._inp.target_velocity = [0.0] * self.n
        self._inp.target_acceleration = [0.0] * self.n
        self._inp.synchronization = Synchronization.Phase

    def plan(self, q0: np.ndarray, q1: np.ndarray) -> PTPPlan:
        """Rest-to-rest move from q0 to q1 (n,) rad."""
        from ruckig import Result, RuckigError

        n = self.n
        zeros = np.zeros((n, 7))
        if np.max(np.abs(np.asarray(q1) - np.asarray(q0))) < 1e-12:
            tb = np.zeros((n, 8))
            return PTPPlan(True, "", 0.0, tb, zeros, zeros, zeros, np.repeat(np.asarray(q0, float)[:, None], 7, axis=1))
        self._inp.current_position = [float(v) for v in q0]
        self._inp.target_position = [float(v) for v in q1]
        try:
            res = self._otg.calculate(self._inp, self._traj)
        except RuckigError as exc:
            return PTPPlan(False, f"ruckig: {exc}", float("nan"), zeros, zeros, zeros, zeros, zeros)
        if res not in (Result.Working, Result.Finished):
            name = getattr(res, "name", str(res))
            return PTPPlan(False, f"ruckig: {name}", float("nan"), zeros, zeros, zeros, zeros, zeros)
        prof = self._traj.profiles[0]
        dur = float(self._traj.duration)
        tb = np.zeros((n, 8))
        j = np.empty((n, 7))
        a = np.empty((n, 7))
        v = np.empty((n, 7))
        p = np.empty((n, 7))
        for i, pr in enumerate(prof):
            if pr.brake.duration > 0:  # pragma: no cover - never from rest
                return PTPPlan(False, "ruckig: a brake pre-profile from rest (unexpected)", float("nan"), zeros, zeros, zeros, zeros, zeros)
            t = np.asarray(pr.t, dtype=np.float64)
            tb[i, 1:] = np.cumsum(t)
            j[i] = pr.j
            a[i] = np.asarray(pr.a)[:7]
            v[i] = np.asarray(pr.v)[:7]
            p[i] = np.asarray(pr.p)[:7]
        tb[:, 7] = dur  # each axis' profile ends with the synchronized duration (rounding)
        return PTPPlan(True, "", dur, tb, j, a, v, p)


def evaluate(plan: PTPPlan, q1: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration (m, n) at local times ``tau`` (m,); rest at q1 after the end."""
    n = plan.tb.shape[0]
    m = tau.shape[0]
    q = np.empty((m, n))
    qd = np.empty((m, n))
    qdd = np.empty((m, n))
    after = tau >= plan.duration
    for i in range(n):
        k = np.clip(np.searchsorted(plan.tb[i], tau, side="right") - 1, 0, 6)
        dt = tau - plan.tb[i, k]
        jj, aa, vv = plan.j[i, k], plan.a[i, k], plan.v[i, k]
        q[:, i] = plan.p[i, k] + dt * (vv + dt * (aa / 2.0 + dt * jj / 6.0))
        qd[:, i] = vv + dt * (aa + dt * jj / 2.0)
        qdd[:, i] = aa + dt * jj
    if after.any():
        q[after] = q1
        qd[after] = 0.0
        qdd[after] = 0.0
    return q, qd, qdd


def scaled(plan: PTPPlan, f: float) -> PTPPlan:
    """The same move ``f`` times slower (f < 1: faster; tests inject violations this way)."""
    return PTPPlan(plan.ok, plan.message, plan.duration * f, plan.tb * f, plan.j / f**3, plan.a / f**2, plan.v / f, plan.p)
