"""Per-sample kernels of the timing stage: the TCP speed ‖J_v(q)·q̇‖ in closed form.

The verification evaluates the TCP speed at every 1 kHz sample of a CP run (9.6 million
samples for a 2.7-hour program). Building the (m, 6, 6) Jacobian there costs about 250 ns a
sample; :func:`tcp_speed` computes only the TCP's linear velocity, for OPW arms in closed
form, in rows of one value per sample (no (m, 6, 6) temporaries):

- the speed does not change under the A1 rotation, so the velocity is taken in the arm
  frame that turns with A1: ``v = θ̇1 ẑ × p' + ẇ' + ω' × d`` with ``p'`` the TCP, ``w'`` the
  wrist centre (from θ2, θ2+θ3), ``d = R'·(c4 ẑ + F t)`` the wrist centre → TCP vector and
  ``ω'`` the wrist's angular velocity in that frame (θ̇2+θ̇3 about y, θ̇4, θ̇5, θ̇6 about the
  wrist axes). No sin/cos of θ1 is needed, and none of θ6 when the TCP lies on the flange
  axis (θ6 then only spins d about itself);
- float64 throughout: it equals the Jacobian's ‖J_v q̇‖ to rounding (tests:
  ``tests/timing/test_kernels.py``).

Robots without OPW parameters (palletizers) use :meth:`Robot.jacobian`.
"""

from __future__ import annotations

import numpy as np


def _rows(a, n: int) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] != n:
        raise ValueError(f"expected rows of shape ({n}, m), got {a.shape}")
    return a


def _wrist_tcp(p, t: np.ndarray) -> np.ndarray:
    """The TCP seen from the wrist centre in the OPW wrist frame after θ6: c4 ẑ + F·t."""
    return np.array([0.0, 0.0, p.c4]) + p.F @ np.asarray(t, dtype=np.float64).reshape(3)


def tcp_joints(robot, tools) -> list[int]:
    """The joints whose positions :func:`tcp_speed` reads (rows of ``q``; the others may hold
    anything) for every tool offset in ``tools`` (T, 3): OPW arms A2–A5, A6 too where a TCP
    lies off the flange axis; other robots all."""
    p = robot.opw
    if p is None:
        return list(range(robot.n_axes))
    tools = np.asarray(tools, dtype=np.float64).reshape(-1, 3)
    off = any(w[0] != 0.0 or w[1] != 0.0 for w in (_wrist_tcp(p, t) for t in tools))
    return [1, 2, 3, 4, 5] if off else [1, 2, 3, 4]


def tcp_velocity_rows(robot, q, qd, tool_t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """TCP linear velocity components (3 × (m,)), mm per unit of ``qd``'s time, at joints
    ``q`` (n, m) rad (rows: one joint each) with joint rates ``qd`` (n, m), tool offset
    ``tool_t`` (3,) mm in the flange. OPW arms: in the arm frame that turns with A1 (the
    speed is that of the base frame; the direction is turned by −θ1); others: the base frame."""
    n = robot.n_axes
    q = _rows(q, n)
    qd = _rows(qd, n)
    t = np.asarray(tool_t, dtype=np.float64).reshape(3)
    p = robot.opw
    if p is None:
        from postproc.timing.path import tool_transform

        J = robot.jacobian(q.T, tool_transform(t))
        v = np.einsum("mij,jm->im", J[:, :3, :], qd)
        return v[0], v[1], v[2]
    sg = np.asarray(p.signs, dtype=np.float64)
    off = np.asarray(p.offsets, dtype=np.float64)
    w = _wrist_tcp(p, t)  # wrist centre -> TCP in the OPW wrist frame after θ6
    # joint angles and rates (θ = sign·q − offset)
    th2 = sg[1] * q[1] - off[1]
    th23 = th2 + (sg[2] * q[2] - off[2])
    th4 = sg[3] * q[3] - off[3]
    th5 = sg[4] * q[4] - off[4]
    on_axis = w[0] == 0.0 and w[1] == 0.0

    def rate(j):
        return qd[j] if sg[j] == 1.0 else sg[j] * qd[j]

    d1, d2, d3, d4, d5 = (rate(j) for j in range(5))
    d23 = d2 + d3
    S2, C2 = np.sin(th2), np.cos(th2)
    S23, C23 = np.sin(th23), np.cos(th23)
    S4, C4 = np.sin(th4), np.cos(th4)
    S5, C5 = np.sin(th5), np.cos(th5)
    if on_axis:  # u = Rz(θ6)·w = w
        wz = w[2]
        ax = S5 * wz
        az = C5 * wz
        bx = C4 * ax
        by = S4 * ax
    else:
        th6 = sg[5] * q[5] - off[5]
        S6, C6 = np.sin(th6), np.cos(th6)
        ux = C6 * w[0] - S6 * w[1]
        uy = S6 * w[0] + C6 * w[1]
        ax = C5 * ux + S5 * w[2]
        az = C5 * w[2] - S5 * ux
        bx = C4 * ax - S4 * uy
        by = S4 * ax + C4 * uy
    bz = az
    # d = Ry(θ23)·b
    dx = C23 * bx + S23 * bz
    dy = by
    dz = C23 * bz - S23 * bx
    # wrist centre in the arm frame and its velocity
    k1 = p.c3 * C23 - p.a2 * S23  # d(cx1)/dθ23
    k2 = p.c3 * S23 + p.a2 * C23  # −d(cz1)/dθ23
    cx1 = p.a1 + p.c2 * S2 + k2
    wvx = (p.c2 * C2) * d2 + k1 * d23
    wvz = -(p.c2 * S2) * d2 - k2 * d23
    # wrist angular velocity ω' (arm frame): θ̇23 ŷ + θ̇4 z4 + θ̇5 z5 (+ θ̇6 z6)
    c4s = C23 * S4
    ox = S23 * d4 - c4s * d5
    oy = d23 + C4 * d5
    oz = C23 * d4 + (S23 * S4) * d5
    if not on_axis:  # z6 = Ry(θ23)·Rz(θ4)·(S5, 0, C5)
        d6 = rate(5)
        e = C4 * S5
        ox = ox + (C23 * e + S23 * C5) * d6
        oy = oy + (S4 * S5) * d6
        oz = oz + (C23 * C5 - S23 * e) * d6
    # v = θ̇1 ẑ × p' + ẇ' + ω' × d, p' = (cx1 + dx, b + dy, ·)
    vx = wvx + (oy * dz - oz * dy) - d1 * (p.b + dy)
    vy = (oz * dx - ox * dz) + d1 * (cx1 + dx)
    vz = wvz + (ox * dy - oy * dx)
    return vx, vy, vz


def tcp_speed(robot, q, qd, tool_t) -> np.ndarray:
    """‖J_v(q)·q̇‖ (m,) for joints ``q`` and rates ``qd`` given as rows (n, m) (see
    :func:`tcp_velocity_rows`); exact to rounding, float64."""
    vx, vy, vz = tcp_velocity_rows(robot, q, qd, tool_t)
    out = vx * vx
    out += vy * vy
    out += vz * vz
    return np.sqrt(out, out=out)
