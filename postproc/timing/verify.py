"""Verification before anything is written: resample at 1 kHz, in chunks, against the limits.

Every sample's joint velocities and accelerations are compared with the robot's limits
(scaled by the override, without the planning margin) and, on CP motions, the TCP speed
with the programmed ``$VEL.CP`` of the motion. Quantities are exact at the samples (the
spline's derivatives, ruckig's polynomials and the Jacobian), not finite differences;
the peak jerk is the finite difference of q̈ between neighbouring samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from postproc.timing.result import Verification, Worst

TOLERANCE = 0.005  # 0.5 %
RATE_HZ = 1000.0
CHUNK = 50_000


@dataclass(frozen=True, eq=False)
class Findings:
    """The verification and the times (s) of samples above ``1 + refine_at`` (at most 10,000)."""

    verification: Verification
    hot_times: np.ndarray


def verify(
    trajectory, vmax: np.ndarray, amax: np.ndarray, vel_cp: np.ndarray, *, rate_hz: float = RATE_HZ,
    tolerance: float = TOLERANCE, chunk: int = CHUNK, refine_at: float | None = None, refine_tcp_at: float | None = None,
) -> Findings:
    """Check ``trajectory`` (a :class:`~postproc.timing.trajectory.Trajectory`) sampled at ``rate_hz``.

    ``vmax``, ``amax`` (n,) the limits (rad/s, rad/s²); ``vel_cp`` (N,) m/s per point (the
    cap of the motion into it; used on CP samples only). ``refine_at``: also collect the
    times of samples whose joint ratios exceed 1 + refine_at, or whose TCP speed ratio
    exceeds 1 + ``refine_tcp_at`` (default: refine_at), for re-planning."""
    n = len(vmax)
    inv_v = 1.0 / np.asarray(vmax, dtype=np.float64)
    inv_a = 1.0 / np.asarray(amax, dtype=np.float64)
    cap = np.asarray(vel_cp, dtype=np.float64) * 1000.0  # mm/s
    vr = np.zeros(n)
    ar = np.zeros(n)
    tr = 0.0
    jerk = np.zeros(n)
    worst = Worst()
    count = 0
    prev_qdd = None
    dt = 1.0 / rate_hz
    hot: list[np.ndarray] = []
    hot_n = 0
    for c in trajectory.chunks(rate_hz, chunk=chunk, tcp=False, speed=True):
        m = len(c)
        count += m
        rv = np.abs(c.qd) * inv_v
        ra = np.abs(c.qdd) * inv_a
        rt = np.zeros(m)
        if c.cp.any():
            cp_cap = cap[c.point]
            with np.errstate(divide="ignore", invalid="ignore"):
                rt = np.where(c.cp & (cp_cap > 0), c.tcp_speed / np.where(cp_cap > 0, cp_cap, 1.0), 0.0)
            rt = np.nan_to_num(rt, nan=np.inf)
        for quantity, r in (("joint_velocity", rv), ("joint_acceleration", ra), ("tcp_speed", rt)):
            flat = int(np.argmax(r))
            i, ax = np.unravel_index(flat, r.shape) if r.ndim == 2 else (flat, -1)
            val = float(r[i, ax]) if r.ndim == 2 else float(r[i])
            if val > worst.ratio:
                worst = Worst(quantity, int(ax), val, float(c.t[i]), int(c.line[i]))
        vr = np.maximum(vr, rv.max(axis=0))
        ar = np.maximum(ar, ra.max(axis=0))
        tr = max(tr, float(rt.max()) if m else 0.0)
        qdd = c.qdd if prev_qdd is None else np.vstack([prev_qdd[None, :], c.qdd])
        if qdd.shape[0] > 1:
            jerk = np.maximum(jerk, (np.abs(np.diff(qdd, axis=0)) / dt).max(axis=0))
        prev_qdd = c.qdd[-1]
        if refine_at is not None and hot_n < 200_000:
            rtcp = refine_at if refine_tcp_at is None else refine_tcp_at
            over = (rv.max(axis=1) > 1 + refine_at) | (ra.max(axis=1) > 1 + refine_at) | (rt > 1 + rtcp)
            if over.any():
                hot.append(c.t[over][: 200_000 - hot_n])
                hot_n += int(hot[-1].size)
    top = max(float(vr.max(initial=0.0)), float(ar.max(initial=0.0)), tr)
    exceed = max(0.0, top - 1.0)
    ver = Verification(float(rate_hz), count, vr, ar, float(tr), exceed, float(tolerance), bool(exceed <= tolerance), jerk, worst)
    return Findings(ver, np.concatenate(hot) if hot else np.zeros(0))
