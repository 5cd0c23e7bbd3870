"""Closed-form kinematics of 4-axis palletizers (A1, A2, A3, A6; the flange always horizontal).

Arm-plane model (mm): A2 at radius ``a1`` and height ``d1``; upper arm ``L2`` at the
angle α from the vertical (forward positive); forearm ``L3`` at the angle β below
the horizontal (absolute: the parallelograms keep it so); the A6 axis at ``a4``
beyond the wrist pivot, the flange ``d5`` below it. The parallelograms keep the
flange horizontal, so the flange turns only about the vertical:
``R = Rz(s1·q1 + s6·q6 + o6) · F``.

Controller map: ``θ1 = s1·q1``; ``α = s2·q2 + o2``; ``β = b2·q2 + b3·q3 + o3``
(ABB IRB 460: α = A2, β = A3, "absolute" A3; KUKA PA: α = A2 + 90°, β = A2 + A3).

IK branch order (axis 1 of the ``(N, 4, 4)`` result): 0 front, elbow up; 1 front,
elbow down; 2 back (A1 + 180°), elbow up; 3 back, elbow down. "Elbow up": the elbow
above the line from A2 to the wrist pivot (cos(α − β) ≥ 0), the usual one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from postproc.kinematics.opw import (
    REACH_TOL,
    SHOULDER_EPS,
    TWO_PI,
    wrap_into,
    wrap_needed,
)

#: Tilt (rad) of a requested flange pose from the horizontal flange beyond which it is unreachable.
TILT_TOL = 1e-6


@dataclass(frozen=True)
class PalletizerParameters:
    """Lengths (mm), joint map and flange rotation of a 4-axis palletizer (see the module docstring)."""

    d1: float
    a1: float
    L2: float
    L3: float
    a4: float
    d5: float
    s1: float
    s2: float
    o2: float
    b2: float
    b3: float
    o3: float
    s6: float
    o6: float
    flange_rot: tuple[tuple[float, float, float], ...]

    @property
    def F(self) -> NDArray[np.float64]:
        return np.array(self.flange_rot, dtype=np.float64)


def _angles(p: PalletizerParameters, q: NDArray[np.float64]):
    th1 = p.s1 * q[:, 0]
    al = p.s2 * q[:, 1] + p.o2
    be = p.b2 * q[:, 1] + p.b3 * q[:, 2] + p.o3
    yaw = p.s1 * q[:, 0] + p.s6 * q[:, 3] + p.o6
    return th1, al, be, yaw


def fk(p: PalletizerParameters, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Flange poses ``(N, 4, 4)`` (mm) from joints ``q`` (N, 4) rad."""
    th1, al, be, yaw = _angles(p, q)
    r = p.a1 + p.L2 * np.sin(al) + p.L3 * np.cos(be) + p.a4
    z = p.d1 + p.L2 * np.cos(al) - p.L3 * np.sin(be) - p.d5
    c1, s1 = np.cos(th1), np.sin(th1)
    cy, sy = np.cos(yaw), np.sin(yaw)
    n = q.shape[0]
    Rz = np.zeros((n, 3, 3))
    Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = cy, -sy, sy, cy, 1.0
    T = np.zeros((n, 4, 4))
    T[:, :3, :3] = Rz @ p.F
    T[:, 0, 3] = r * c1
    T[:, 1, 3] = r * s1
    T[:, 2, 3] = z
    T[:, 3, 3] = 1.0
    return T


def ik(
    p: PalletizerParameters,
    T: NDArray[np.float64],
    q_hint: NDArray[np.float64] | None = None,
    limits: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """All 4 solutions ``(N, 4, 4)`` (rad) for flange poses ``T`` (N, 4, 4); branch order in the module docstring.

    NaN rows: the arm cannot reach, or the flange is tilted more than :data:`TILT_TOL`
    from horizontal. Wrist point on the A1 axis: A1 = ``q_hint[:, 0]`` or 0.
    """
    n = T.shape[0]
    M = T[:, :3, :3] @ p.F.T  # = Rz(yaw)
    tilt = np.sqrt(M[:, 0, 2] ** 2 + M[:, 1, 2] ** 2 + M[:, 2, 0] ** 2 + M[:, 2, 1] ** 2)
    yaw = np.arctan2(M[:, 1, 0], M[:, 0, 0])
    x, y, zf = T[:, 0, 3], T[:, 1, 3], T[:, 2, 3]
    rho = np.hypot(x, y)
    th1 = np.arctan2(y, x)
    on_axis = rho < SHOULDER_EPS
    if on_axis.any():
        h1 = np.zeros(n) if q_hint is None else p.s1 * q_hint[:, 0]
        th1 = np.where(on_axis, h1, th1)
        rho = np.where(on_axis, x * np.cos(th1) + y * np.sin(th1), rho)
    h = zf + p.d5 - p.d1
    out = np.empty((n, 4, 4))
    for side in (0, 1):
        t1 = th1 if side == 0 else th1 - np.copysign(math.pi, th1)
        r = (rho if side == 0 else -rho) - p.a1 - p.a4
        D2 = r * r + h * h
        D = np.sqrt(D2)
        with np.errstate(invalid="ignore", divide="ignore"):
            ce = (p.L2 * p.L2 + D2 - p.L3 * p.L3) / (2.0 * p.L2 * D)
        bad = ~(np.abs(ce) <= 1.0 + REACH_TOL) | (tilt > TILT_TOL)
        eps = np.arccos(np.clip(ce, -1.0, 1.0))
        phiw = np.arctan2(r, h)
        for elbow in (0, 1):
            al = phiw - eps if elbow == 0 else phiw + eps
            be = np.arctan2(-(h - p.L2 * np.cos(al)), r - p.L2 * np.sin(al))
            q1 = t1 / p.s1
            q2 = (al - p.o2) / p.s2
            q3 = (be - p.o3 - p.b2 * q2) / p.b3
            q6 = (yaw - p.s1 * q1 - p.o6) / p.s6
            sol = np.stack([q1, q2, q3, q6], axis=-1)
            sol -= TWO_PI * np.rint(sol / TWO_PI)
            if limits is not None:
                for j in range(4):
                    lo, hi = float(limits[j][0]), float(limits[j][1])
                    if wrap_needed(lo, hi):
                        col = np.ascontiguousarray(sol[:, j])
                        sol[:, j] = wrap_into(col, lo, hi)
            sol[bad] = np.nan
            out[:, 2 * side + elbow] = sol
    return out


def jacobian(p: PalletizerParameters, q: NDArray[np.float64], tcp: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Geometric Jacobian ``(N, 6, 4)`` (v mm/rad; ω rad/rad) of the flange or a TCP, base frame."""
    th1, al, be, yaw = _angles(p, q)
    n = q.shape[0]
    c1, s1 = np.cos(th1), np.sin(th1)
    T = fk(p, q)
    pt = T[:, :3, 3]
    if tcp is not None:
        pt = pt + T[:, :3, :3] @ np.asarray(tcp, dtype=np.float64)[:3, 3]
    dr_da, dz_da = p.L2 * np.cos(al), -p.L2 * np.sin(al)
    dr_db, dz_db = -p.L3 * np.sin(be), -p.L3 * np.cos(be)
    J = np.zeros((n, 6, 4))
    # A1: rotation about +z (times s1) through the origin
    J[:, 0, 0] = -pt[:, 1] * p.s1
    J[:, 1, 0] = pt[:, 0] * p.s1
    J[:, 5, 0] = p.s1
    # A2, A3 through α and β
    dal = (p.s2, 0.0)
    dbe = (p.b2, p.b3)
    for k in (0, 1):
        dr = dr_da * dal[k] + dr_db * dbe[k]
        dz = dz_da * dal[k] + dz_db * dbe[k]
        J[:, 0, 1 + k] = dr * c1
        J[:, 1, 1 + k] = dr * s1
        J[:, 2, 1 + k] = dz
    # A6: rotation about the vertical A6 axis; the TCP moves if it is off that axis
    axis_pt = T[:, :3, 3]
    d = pt - axis_pt
    J[:, 0, 3] = -d[:, 1] * p.s6
    J[:, 1, 3] = d[:, 0] * p.s6
    J[:, 5, 3] = p.s6
    return J


def singularity(p: PalletizerParameters, q: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """Per-point measures ``(N,)``: ``wrist`` = 1 (no wrist), ``shoulder_mm`` = A6 axis distance
    from the A1 axis, ``elbow`` = |cos(α − β)| (0 with upper arm and forearm aligned),
    ``manipulability`` = |det J₄| / L³ of the rows (x, y, z, ω_z), L = L2 + L3."""
    _, al, be, _ = _angles(p, q)
    r = p.a1 + p.L2 * np.sin(al) + p.L3 * np.cos(be) + p.a4
    J = jacobian(p, q)[:, [0, 1, 2, 5], :]
    L = p.L2 + p.L3
    return {
        "wrist": np.ones(q.shape[0]),
        "shoulder_mm": np.abs(r),
        "elbow": np.abs(np.cos(al - be)),
        "manipulability": np.abs(np.linalg.det(J)) / L**3,
    }


def arm_angles(p: PalletizerParameters, q: NDArray[np.float64]):
    """(α, β) (N,) rad: upper arm from the vertical, forearm below the horizontal."""
    _, al, be, _ = _angles(p, q)
    return al, be
