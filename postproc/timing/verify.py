"""Verification before anything is written: resample at 1 kHz, in chunks, against the limits.

Every sample's joint velocities and accelerations are compared with the robot's limits
(scaled by the override, without the planning margin) and, on CP motions, the TCP speed
with the programmed ``$VEL.CP`` of the motion. Joint quantities are exact at the samples
(the spline's derivatives and ruckig's polynomials), not finite differences, and so is the
TCP speed ‖J(q)·q̇‖ (a cubic spline of the TCP position, :func:`tcp_splines`, is cheaper but
rings at the corners of a CP run and reported speeds the path does not have). The peak jerk
is the finite difference of q̈ between neighbouring samples. Chunks of ``CHUNK`` samples: memory stays
bounded whatever the program's duration.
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

    ``vmax``, ``amax`` (n,) the limits (rad/s, rad/s²; n + e with external axes planned with
    the joints, in their units); ``vel_cp`` (N,) m/s per point (the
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
    for c in check_chunks(trajectory, rate_hz, chunk):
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


TCP_FIT_PARTS = 8  # TCP spline points per knot interval of a CP run's joint spline


@dataclass(frozen=True, eq=False)
class _Rates:
    """What the check needs of a chunk of samples (a light :class:`TrajectoryChunk`)."""

    t: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tcp_speed: np.ndarray
    point: np.ndarray
    line: np.ndarray
    cp: np.ndarray

    def __len__(self) -> int:
        return int(self.t.shape[0])


def tcp_splines(trajectory) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per CP segment index: (s, coefficients) of the cubic spline of its TCP position over s,
    through the exact TCP (FK) at ``TCP_FIT_PARTS`` points per knot interval; one FK call and
    one banded solve per tool for all segments."""
    from postproc.timing.path import fit_many, tcp_positions_of

    out: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    by_tool: dict[int, list[int]] = {}
    for k, seg in enumerate(trajectory.segments):
        if seg.kind == "cp":
            by_tool.setdefault(int(seg.tool_id), []).append(k)
    f = np.arange(TCP_FIT_PARTS) / TCP_FIT_PARTS
    for tid, ks in by_tool.items():
        ss, qs = [], []
        for k in ks:
            x = trajectory.segments[k].spline.s_knots
            sf = np.r_[(x[:-1, None] + f[None, :] * np.diff(x)[:, None]).ravel(), x[-1]]
            ss.append(sf)
            qs.append(trajectory.segments[k].spline(sf)[:, : trajectory.robot.n_axes])
        sizes = np.array([a.size for a in ss])
        st = np.r_[0, np.cumsum(sizes)]
        tt = trajectory.tools[tid] if trajectory.tools.shape[0] else np.zeros(3)
        s_all = np.concatenate(ss)
        p = tcp_positions_of(trajectory.robot, np.concatenate(qs), tt)
        C = fit_many(s_all, p, st)
        for j, k in enumerate(ks):
            out[k] = (s_all[st[j] : st[j + 1]], C[:, st[j] : st[j + 1]])
    return out


def check_chunks(trajectory, rate_hz: float, chunk: int):
    """Samples t = k / rate_hz in chunks: q̇, q̈ (exact), the TCP speed on CP samples (from
    :func:`tcp_splines`), the point, line and CP flag of each."""
    segs = trajectory.segments
    n = trajectory.q_start.shape[0] + trajectory.n_ext  # external axes are checked like joints
    nr = trajectory.robot.n_axes
    total = trajectory.sample_count(rate_hz)
    lines = trajectory.lines
    for a0 in range(0, total, chunk):
        t = np.arange(a0, min(total, a0 + chunk), dtype=np.float64) / rate_hz
        m = t.shape[0]
        qd = np.zeros((m, n))
        qdd = np.zeros((m, n))
        speed = np.full(m, np.nan)
        point = np.zeros(m, dtype=np.int64)
        cp = np.zeros(m, dtype=bool)
        q_at = np.zeros((m, nr))
        tool = np.zeros(m, dtype=np.int64)
        if segs:
            sid = np.clip(np.searchsorted(trajectory.starts, t, side="right") - 1, 0, len(segs) - 1)
            bounds = np.searchsorted(sid, np.arange(len(segs) + 1))
            for k in np.unique(sid):
                a, b = bounds[k], bounds[k + 1]
                seg = segs[k]
                tau = t[a:b] - seg.t0
                if seg.kind != "cp":
                    _, v, acc = seg.rates(tau)
                    qd[a:b, : v.shape[1]], qdd[a:b, : v.shape[1]] = v, acc
                    point[a:b] = seg.point
                    continue
                s, sd, sdd = seg.path_state(tau)
                q0, q1, q2 = seg.spline.derivatives(s)
                q_at[a:b] = q0[:, :nr]
                tool[a:b] = seg.tool_id
                qd[a:b] = q1 * sd[:, None]
                qdd[a:b] = q1 * sdd[:, None] + q2 * (sd * sd)[:, None]
                end = tau >= seg.duration
                if end.any():
                    qd[a:b][end] = 0.0
                    qdd[a:b][end] = 0.0
                i = np.clip(np.searchsorted(seg.point_s, s, side="left"), 1, max(seg.point_s.size - 1, 1))
                point[a:b] = seg.point_index[np.minimum(i, seg.point_index.size - 1)]
                cp[a:b] = True
        if cp.any():
            # the TCP speed J·q̇, exact at the samples (a spline of the TCP rings at corners)
            from postproc.timing.path import tool_transform

            for tid in np.unique(tool[cp]).tolist():
                sel = np.flatnonzero(cp & (tool == tid))
                tt = trajectory.tools[tid] if trajectory.tools.shape[0] else np.zeros(3)
                J = trajectory.robot.jacobian(q_at[sel], tool_transform(tt))
                v = np.einsum("mij,mj->mi", J[:, :3, :], qd[sel, :nr])
                speed[sel] = np.sqrt(np.einsum("mi,mi->m", v, v))
        line = lines[point] if lines.size else np.zeros(m, dtype=np.int64)
        yield _Rates(t, qd, qdd, speed, point, line, cp)
