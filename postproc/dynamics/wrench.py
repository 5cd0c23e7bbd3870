"""Wrenches and joint torques, vectorized over M samples.

A wrench ``w`` (M, 6) is (fx, fy, fz in N; mx, my, mz in N·m), the force and moment the
tool applies to the workpiece, the moment taken about a stated point. The Jacobian of
:meth:`postproc.kinematics.Robot.jacobian` has linear rows in mm/rad and angular rows in
rad/rad; the torques are N·m, so the force part is divided by 1000:

    τ = J_vᵀ·f / 1000 + J_ωᵀ·m        (N·m; J at the point the moment is taken about)

τ is the static torque the drives supply in addition to what the motion needs (seed 001's
differential torque: process minus dry run), positive in the controller's positive sense
of each axis. Virtual work: τ·δq = w·(δp, δφ), so ``J`` and ``m`` must refer to the same
point; taking the flange Jacobian with moments about the TCP is wrong (tests show by how much).
"""

from __future__ import annotations

import numpy as np

MM_PER_M = 1000.0


def rotate_wrench(R: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(M, 6) wrench with force and moment rotated by ``R`` (M, 3, 3) or (3, 3): a wrench in
    frame A and ``R = A2B`` give it in frame B (the reference point does not change)."""
    w = np.asarray(w, dtype=np.float64)
    R = np.asarray(R, dtype=np.float64)
    sub = "ij" if R.ndim == 2 else "mij"
    f = np.einsum(f"{sub},mj->mi", R, w[:, :3])
    m = np.einsum(f"{sub},mj->mi", R, w[:, 3:])
    return np.concatenate([f, m], axis=1)


def move_wrench(w: np.ndarray, from_mm: np.ndarray, to_mm: np.ndarray) -> np.ndarray:
    """The same wrench (M, 6) with its moment about ``to_mm`` instead of ``from_mm`` (M, 3) or
    (3,), millimetres in the wrench's frame: ``m_to = m_from + (from − to) × f`` (mm → m)."""
    w = np.asarray(w, dtype=np.float64)
    r = (np.asarray(from_mm, dtype=np.float64) - np.asarray(to_mm, dtype=np.float64)) / MM_PER_M
    r = np.broadcast_to(r, w[:, :3].shape)
    out = w.copy()
    out[:, 3:] += np.cross(r, w[:, :3])
    return out


def joint_torques(J: np.ndarray, w: np.ndarray) -> np.ndarray:
    """τ (M, n) N·m from Jacobians ``J`` (M, 6, n) (mm/rad; rad/rad) and wrenches ``w`` (M, 6)
    (N; N·m) about the point ``J`` was taken at."""
    J = np.asarray(J, dtype=np.float64)
    w = np.asarray(w, dtype=np.float64)
    return np.einsum("mij,mi->mj", J[:, :3, :], w[:, :3]) / MM_PER_M + np.einsum("mij,mi->mj", J[:, 3:, :], w[:, 3:])


def torque_stats(tau: np.ndarray) -> dict[str, np.ndarray]:
    """Per joint (n,): ``min``, ``max``, ``range`` (max − min) and ``peak`` (max |τ|), N·m,
    as in seed 001 tables 1 and 2; NaN for no samples."""
    tau = np.asarray(tau, dtype=np.float64)
    if tau.shape[0] == 0:
        nan = np.full(tau.shape[1], np.nan)
        return {"min": nan, "max": nan.copy(), "range": nan.copy(), "peak": nan.copy()}
    lo, hi = tau.min(axis=0), tau.max(axis=0)
    return {"min": lo, "max": hi, "range": hi - lo, "peak": np.maximum(-lo, hi)}
