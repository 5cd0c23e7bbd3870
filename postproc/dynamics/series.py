"""Joint torques along the timed path: τ(t) = J(q(t))ᵀ·w(t).

For each kept sample of the force log: the joints of the timed trajectory at its program
time, the wrench turned into the robot base frame and moved to the TCP, the Jacobian at the
TCP, τ. Everything is one numpy expression over the samples (per tool, for the Jacobian).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from postproc.dynamics.align import Alignment, Window, align, window_of
from postproc.dynamics.forces import ForceLog
from postproc.dynamics.wrench import (
    joint_torques,
    move_wrench,
    rotate_wrench,
    torque_stats,
)
from postproc.errors import InputError
from postproc.kinematics import pose_from_xyzabc
from postproc.kinematics.frames import invert_transforms


@dataclass(frozen=True, eq=False)
class TorqueSeries:
    """Per kept sample (K,): ``t`` program time (s), ``point`` the motion's target point,
    ``line`` its source line, ``cp`` on a CP motion; ``q`` (K, n) rad; ``flange`` (K, 4, 4)
    flange2base (mm); ``tool2flange`` (K, 4, 4); ``wrench`` (K, 6) in the robot base frame
    about the TCP (N, N·m); ``tau`` (K, n) N·m. ``alignment`` says how the log was placed."""

    t: np.ndarray
    point: np.ndarray
    line: np.ndarray
    cp: np.ndarray
    q: np.ndarray
    flange: np.ndarray
    tool2flange: np.ndarray
    wrench: np.ndarray
    tau: np.ndarray
    alignment: Alignment
    log: ForceLog

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def tcp(self) -> np.ndarray:
        """(K, 4, 4) TCP poses in the robot base (mm)."""
        return self.flange @ self.tool2flange

    def stats(self) -> dict[str, np.ndarray]:
        return torque_stats(self.tau)


def tool_transforms(toolpath) -> np.ndarray:
    """(T, 4, 4) tool2flange of every tool of the toolpath (an identity when there is none)."""
    if not toolpath.tools:
        return np.eye(4)[None]
    return np.stack([pose_from_xyzabc(f.as_array()) for f in toolpath.tools])


def base_transforms(toolpath) -> np.ndarray:
    """(B, 4, 4) base2robot of every BASE of the toolpath."""
    if not toolpath.bases:
        return np.eye(4)[None]
    return np.stack([pose_from_xyzabc(f.as_array()) for f in toolpath.bases])


def wrench_in_base(log: ForceLog, kept: np.ndarray, flange: np.ndarray, tool2flange: np.ndarray,
                   base2robot: np.ndarray, world2robot: np.ndarray | None = None) -> np.ndarray:
    """The kept samples' wrenches (K, 6) in the robot base frame, moments about the TCP.

    ``flange`` (K, 4, 4) flange2base, ``tool2flange`` (K, 4, 4), ``base2robot`` (K, 4, 4) the
    workpiece BASE of each sample's point in robot coordinates (used for ``frame ==
    "workpiece"``; with external axes ROBROOT(E)⁻¹ · TABLES(E) · BASE), ``world2robot`` (K, 4, 4)
    ROBROOT(E)⁻¹ of each sample on a track (``frame == "base"`` is then WORLD; None: the robot
    base is WORLD)."""
    w = log.wrench[kept]
    tcp = flange @ tool2flange
    if log.frame == "tool":
        w = rotate_wrench(tcp[:, :3, :3], w)
    elif log.frame == "workpiece":
        w = rotate_wrench(base2robot[:, :3, :3], w)
    elif log.frame == "base" and world2robot is not None:
        w = rotate_wrench(world2robot[:, :3, :3], w)
    if log.moments_at == "flange":
        w = move_wrench(w, flange[:, :3, 3], tcp[:, :3, 3])
    return w


def external_at_samples(toolpath, time_s: np.ndarray, point: np.ndarray, t: np.ndarray) -> np.ndarray:
    """E1..E6 (K, 6) of the samples at program times ``t`` on the motions into ``point``: the
    targets' E values interpolated over the motion by time (E is constant where the program
    holds it; a missing value is taken from the other end of the motion, else 0)."""
    e = np.asarray(toolpath.external, dtype=np.float64)
    time_s = np.asarray(time_s, dtype=np.float64)
    prev = np.maximum(point - 1, 0)
    e0, e1 = e[prev], e[point]
    e0 = np.where(np.isnan(e0), e1, e0)
    e1 = np.where(np.isnan(e1), e0, e1)
    t0, t1 = time_s[prev], time_s[point]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(t1 - t0 > 1e-12, (t - t0) / np.where(t1 - t0 > 1e-12, t1 - t0, 1.0), 1.0)
    u = np.clip(np.nan_to_num(u, nan=1.0), 0.0, 1.0)
    return np.nan_to_num(e0 + u[:, None] * (e1 - e0), nan=0.0)


def tcp_jacobians(robot, q: np.ndarray, tool_ids: np.ndarray, tools: np.ndarray) -> np.ndarray:
    """(K, 6, n) geometric Jacobians at each sample's TCP (one call per tool)."""
    J = np.empty((q.shape[0], 6, robot.n_axes))
    for tid in np.unique(tool_ids):
        sel = tool_ids == tid
        J[sel] = robot.jacobian(q[sel], tcp=tools[tid])
    return J


def torque_series(robot, toolpath, timing, log: ForceLog, mode: str = "time", offset_s: float = 0.0,
                  lines: tuple[int, int] | None = None) -> TorqueSeries:
    """Torques of the force ``log`` along the timed path of ``toolpath`` (``timing``: a
    :class:`postproc.timing.TimingResult` that did not fail); ``mode``, ``offset_s`` and
    ``lines``: see :mod:`postproc.dynamics.align`. Raises InputError when no sample of the log
    falls on the program."""
    traj = timing.trajectory
    window: Window = window_of(toolpath.line, timing.time_s, timing.cycle_time_s, lines)
    al = align(log.t, traj, window, mode, offset_s)
    if al.t.size == 0:
        raise InputError(
            f"{log.source}: no sample of the force log falls on the program: the log spans {log.duration:g} s "
            f"placed at {window.t0 + offset_s:g} s, the window is {window.t0:g} to {window.t1:g} s (see --time-offset, --align fraction)")
    ch = traj.evaluate(al.t, xyz=False, speed=False)
    # a sample at the very end of the window is at rest on its last point (the trajectory
    # counts that instant to the next motion, which starts there)
    point = np.clip(ch.point, window.first, window.last)
    line = toolpath.line[point]
    cp = np.where(point == ch.point, ch.cp, toolpath.continuous[point])
    tools = tool_transforms(toolpath)
    bases = base_transforms(toolpath)
    tool_id = toolpath.tool_id[point]
    base_id = toolpath.base_id[point]
    flange = robot.fk(ch.q)
    t2f = tools[tool_id]
    base2robot = bases[base_id]
    world2robot = None
    axes = getattr(toolpath, "external_axes", ())
    if axes:
        # the robot rides on the track and the workpiece turns on the tables: per sample, the
        # log's fixed frames in robot coordinates; q already is in robot coordinates (ROBROOT(E))
        from postproc.external import robroot, tables

        e = external_at_samples(toolpath, timing.time_s, point, al.t)
        world2robot = invert_transforms(robroot(axes, e))
        base2robot = world2robot @ tables(axes, e) @ base2robot
    w = wrench_in_base(log, al.kept, flange, t2f, base2robot, world2robot)
    J = tcp_jacobians(robot, ch.q, tool_id, tools)
    tau = joint_torques(J, w)
    return TorqueSeries(al.t, point, line, cp, ch.q, flange, t2f, w, tau, al, log)
