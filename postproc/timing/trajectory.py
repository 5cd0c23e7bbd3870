"""The timed joint trajectory: segments in sequence, sampled at a fixed rate in chunks.

Two kinds of segment, each from rest to rest:

- :class:`CPSegment`, a CP run: the joint spline q(s) and the path profile at gridpoints
  (ṡ at each, s̈ constant between them, ParametrizeConstAccel's reading of toppra's result):
  in interval k, s = s_k + ṡ_k τ + s̈_k τ²/2, q̇ = q′ ṡ, q̈ = q′ s̈ + q″ ṡ².
- :class:`PTPSegment`, a PTP move: ruckig's seven jerk phases per axis.

Sampling is vectorized per segment; :meth:`Trajectory.chunks` walks a long program in
chunks of samples so memory stays bounded. The CSV (:meth:`Trajectory.write_csv`) has
the columns ``t, a1..a6, a1_vel..a6_vel, a1_acc..a6_acc, x, y, z, tcp_speed, line``
(s, deg, deg/s, deg/s², mm in the robot base, mm/s, source line), 6 decimals; for a
palletizer the axis columns follow its axis names (a1, a2, a3, a6).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import TextIO

import numpy as np

from postproc.timing import ruckig_adapter
from postproc.timing.path import JointSpline


@dataclass(frozen=True, eq=False)
class CPSegment:
    """A CP run from rest to rest. ``s`` (K,), ``sd`` (K,), ``sdd`` (K−1,), ``tk`` (K,) local times;
    ``point_s`` (m,) the parameter of the run's points, ``point_index`` (m,) their global indices;
    ``tool_id`` into :attr:`Trajectory.tools`."""

    t0: float
    spline: JointSpline
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    tk: np.ndarray
    point_s: np.ndarray
    point_index: np.ndarray
    tool_id: int
    kind: str = "cp"
    joints: int = 0  # robot joints among the spline's columns (0: all); the rest are external axes

    @property
    def duration(self) -> float:
        return float(self.tk[-1])

    def interval(self, tau: np.ndarray) -> np.ndarray:
        """Gridpoint interval k (m,) of local times ``tau``."""
        return np.clip(np.searchsorted(self.tk, tau, side="right") - 1, 0, self.s.size - 2)

    def path_state(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """s, ṡ, s̈ (m,) at local times ``tau`` (clamped to the segment)."""
        tau = np.clip(tau, 0.0, self.duration)
        k = self.interval(tau)
        dt = tau - self.tk[k]
        u = self.sdd[k]
        sd = np.maximum(self.sd[k] + u * dt, 0.0)
        s = np.minimum(self.s[k] + dt * (self.sd[k] + 0.5 * u * dt), self.s[k + 1])
        return s, sd, u

    def evaluate(self, tau: np.ndarray):
        """q, q̇, q̈ (m, n) and the global point index of the motion (m,) at local times ``tau``."""
        s, sd, sdd = self.path_state(tau)
        q, q1, q2 = self.spline.derivatives(s)
        if self.joints:
            q, q1, q2 = q[:, : self.joints], q1[:, : self.joints], q2[:, : self.joints]
        qd = q1 * sd[:, None]
        qdd = q1 * sdd[:, None] + q2 * (sd * sd)[:, None]
        end = tau >= self.duration
        if end.any():
            qd[end] = 0.0
            qdd[end] = 0.0
        i = np.clip(np.searchsorted(self.point_s, s, side="left"), 1, max(self.point_s.size - 1, 1))
        return q, qd, qdd, self.point_index[np.minimum(i, self.point_index.size - 1)]

    def time_at(self, s_query: np.ndarray) -> np.ndarray:
        """Local time (m,) at which the profile reaches parameter values ``s_query``."""
        k = np.clip(np.searchsorted(self.s, s_query, side="right") - 1, 0, self.s.size - 2)
        d = np.clip(s_query - self.s[k], 0.0, None)
        x = np.maximum(self.sd[k] ** 2 + 2.0 * self.sdd[k] * d, 0.0)
        den = self.sd[k] + np.sqrt(x)
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(den > 0, 2.0 * d / np.where(den > 0, den, 1.0), 0.0)
        return np.minimum(self.tk[k] + tau, self.tk[k + 1])

    def speed_at(self, s_query: np.ndarray) -> np.ndarray:
        """ṡ (m,) at parameter values ``s_query``."""
        k = np.clip(np.searchsorted(self.s, s_query, side="right") - 1, 0, self.s.size - 2)
        d = np.clip(s_query - self.s[k], 0.0, None)
        return np.sqrt(np.maximum(self.sd[k] ** 2 + 2.0 * self.sdd[k] * d, 0.0))

    def scaled(self, f: float) -> CPSegment:
        """The same path ``f`` times slower (f < 1 faster: tests inject violations this way)."""
        return replace(self, sd=self.sd / f, sdd=self.sdd / (f * f), tk=self.tk * f)


@dataclass(frozen=True, eq=False)
class PTPSegment:
    """A PTP move from ``q0`` to ``q1`` (n,), jerk-limited (ruckig), into global point ``point``."""

    t0: float
    plan: ruckig_adapter.PTPPlan
    q0: np.ndarray
    q1: np.ndarray
    point: int
    tool_id: int
    kind: str = "ptp"
    e1: np.ndarray | None = None  # external axes planned with the joints (their end values)

    @property
    def duration(self) -> float:
        return float(self.plan.duration)

    def rates(self, tau: np.ndarray):
        """q, q̇, q̈ (m, n + e) of every planned axis, the external ones included."""
        end = self.q1 if self.e1 is None else np.r_[self.q1, self.e1]
        return ruckig_adapter.evaluate(self.plan, end, np.clip(tau, 0.0, None))

    def evaluate(self, tau: np.ndarray):
        q, qd, qdd = self.rates(tau)
        n = self.q1.shape[0]
        return q[:, :n], qd[:, :n], qdd[:, :n], np.full(tau.shape[0], self.point, dtype=np.int64)

    def scaled(self, f: float) -> PTPSegment:
        return replace(self, plan=ruckig_adapter.scaled(self.plan, f))


@dataclass(frozen=True, eq=False)
class TrajectoryChunk:
    """Samples (m,): ``t`` s; ``q``, ``qd``, ``qdd`` (m, n) rad, rad/s, rad/s²; ``tcp`` (m, 3) mm
    in the robot base and ``tcp_speed`` (m,) mm/s (NaN when not asked for); ``point`` the
    global index of the motion's target point, ``line`` its source line; ``cp`` True on CP motions."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tcp: np.ndarray
    tcp_speed: np.ndarray
    point: np.ndarray
    line: np.ndarray
    cp: np.ndarray

    def __len__(self) -> int:
        return int(self.t.shape[0])


class Trajectory:
    """Segments laid end to end from t = 0. ``tools`` (T, 3) TCP offsets in the flange (mm),
    ``lines`` (N,) source lines of the points, ``q_start`` (n,) where the robot starts."""

    def __init__(self, robot, segments, tools: np.ndarray, lines: np.ndarray, q_start: np.ndarray, n_ext: int = 0):
        self.robot = robot
        self.n_ext = int(n_ext)  # external axes planned with the joints (verified, not written)
        self.segments = tuple(segments)
        self.tools = np.asarray(tools, dtype=np.float64).reshape(-1, 3)
        self.lines = np.asarray(lines)
        self.q_start = np.asarray(q_start, dtype=np.float64)
        self.starts = np.array([seg.t0 for seg in self.segments], dtype=np.float64)
        self.duration = float(self.segments[-1].t0 + self.segments[-1].duration) if self.segments else 0.0

    @property
    def axis_names(self) -> tuple[str, ...]:
        return tuple(self.robot.joint_names)

    def scaled(self, f: float) -> Trajectory:
        """Every segment ``f`` times slower (f < 1: faster, beyond the limits)."""
        return Trajectory(self.robot, [replace(seg.scaled(f), t0=seg.t0 * f) for seg in self.segments], self.tools, self.lines, self.q_start,
                          self.n_ext)

    def replaced(self, index: int, segment) -> Trajectory:
        """A copy with segment ``index`` replaced (same start time); later segments move up or down."""
        segs = list(self.segments)
        segs[index] = segment
        return Trajectory(self.robot, relay(segs), self.tools, self.lines, self.q_start, self.n_ext)

    def evaluate(self, t: np.ndarray, xyz: bool = True, speed: bool = True) -> TrajectoryChunk:
        """Samples at sorted times ``t`` (m,); after the end the robot rests at the last point."""
        t = np.asarray(t, dtype=np.float64)
        m = t.shape[0]
        n = self.q_start.shape[0]
        q = np.empty((m, n))
        qd = np.zeros((m, n))
        qdd = np.zeros((m, n))
        point = np.zeros(m, dtype=np.int64)
        cp = np.zeros(m, dtype=bool)
        tool = np.zeros(m, dtype=np.int64)
        if not self.segments:
            q[:] = self.q_start
        else:
            sid = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.segments) - 1)
            bounds = np.searchsorted(sid, np.arange(len(self.segments) + 1))
            for k in np.unique(sid):
                a, b = bounds[k], bounds[k + 1]
                seg = self.segments[k]
                q[a:b], qd[a:b], qdd[a:b], point[a:b] = seg.evaluate(t[a:b] - seg.t0)
                cp[a:b] = seg.kind == "cp"
                tool[a:b] = seg.tool_id
        tcp = np.full((m, 3), np.nan)
        tcp_speed = np.full(m, np.nan)
        if (xyz or speed) and m:
            from postproc.timing.path import tool_transform

            for tid in np.unique(tool):
                sel = tool == tid if self.tools.shape[0] > 1 else slice(None)
                tt = self.tools[tid] if self.tools.shape[0] else np.zeros(3)
                if xyz:
                    T = self.robot.fk(q[sel])
                    tcp[sel] = T[:, :3, 3] + T[:, :3, :3] @ tt
                if speed:
                    J = self.robot.jacobian(q[sel], tool_transform(tt))
                    v = np.einsum("mij,mj->mi", J[:, :3, :], qd[sel])
                    tcp_speed[sel] = np.sqrt(np.einsum("mi,mi->m", v, v))
        line = self.lines[point] if self.lines.size else np.zeros(m, dtype=np.int64)
        return TrajectoryChunk(t, q, qd, qdd, tcp, tcp_speed, point, line, cp)

    def sample_count(self, rate_hz: float) -> int:
        """Samples at k / rate_hz, k = 0 … ⌈duration · rate⌉ (the last one at rest at the end)."""
        return math.ceil(self.duration * rate_hz - 1e-9) + 1

    def chunks(self, rate_hz: float = 250.0, chunk: int = 65536, tcp: bool = True, speed: bool | None = None) -> Iterator[TrajectoryChunk]:
        """Fixed-rate samples t = k / rate_hz in chunks of at most ``chunk`` samples."""
        if rate_hz <= 0:
            raise ValueError(f"rate must be positive, got {rate_hz}")
        total = self.sample_count(rate_hz)
        for a in range(0, total, chunk):
            k = np.arange(a, min(total, a + chunk), dtype=np.float64)
            yield self.evaluate(k / rate_hz, xyz=tcp, speed=tcp if speed is None else speed)

    def csv_header(self) -> str:
        names = [a.lower() for a in self.axis_names]
        cols = ["t", *names, *(f"{a}_vel" for a in names), *(f"{a}_acc" for a in names), "x", "y", "z", "tcp_speed", "line"]
        return ",".join(cols)

    def write_csv(self, file: TextIO | None = None, rate_hz: float = 250.0, chunk: int = 65536) -> str | None:
        """Write the CSV to the open text ``file``; without one, return it as a string."""
        import io

        out = io.StringIO() if file is None else file
        out.write(self.csv_header() + "\n")
        n = self.q_start.shape[0]
        fmt = ",".join(["%.6f"] * (1 + 3 * n + 4)) + ",%d\n"
        for c in self.chunks(rate_hz, chunk=chunk):
            cols = np.concatenate(
                [c.t[:, None], np.rad2deg(c.q), np.rad2deg(c.qd), np.rad2deg(c.qdd), c.tcp, c.tcp_speed[:, None]], axis=1
            )
            cols = np.round(cols, 6) + 0.0  # no "-0.000000"
            rows = np.concatenate([cols, c.line[:, None].astype(np.float64)], axis=1).tolist()
            out.write("".join(fmt % tuple(r) for r in rows))
        return out.getvalue() if file is None else None


def relay(segments):
    """Segments with start times laid end to end from 0."""
    out = []
    t = 0.0
    for seg in segments:
        out.append(replace(seg, t0=t))
        t += seg.duration
    return out
