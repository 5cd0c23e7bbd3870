"""Rotations, homogeneous transforms and KUKA X, Y, Z, A, B, C.

Conventions (see ``docs/conventions.md``):

* Lengths in millimetres, angles in radians inside, degrees in X, Y, Z, A, B, C.
* KUKA A, B, C: ``R = Rz(A) · Ry(B) · Rx(C)`` (intrinsic Z, Y', X'').
* A transform ``A2B`` maps coordinates in frame A to frame B; a pose of the
  flange in the base frame is ``flange2base``. Arrays of transforms have shape
  ``(..., 4, 4)``, of rotations ``(..., 3, 3)``.

Everything is vectorized over leading dimensions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from postproc.errors import InputError

#: ``cos B`` below which B counts as ±90° (gimbal lock); there C is set to 0
#: and A carries the whole rotation about the (then common) Z/X axis.
GIMBAL_EPS = 1e-12

_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def check_transforms(T: ArrayLike, name: str = "T") -> NDArray[np.float64]:
    """Coerce to float64 and check the shape ``(..., 4, 4)``; raise :class:`InputError` otherwise."""
    arr = np.asarray(T, dtype=np.float64)
    if arr.ndim < 2 or arr.shape[-2:] != (4, 4):
        raise InputError(f"{name} must have shape (..., 4, 4), got {arr.shape}")
    return arr


def rot_axis(axis: str, angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation about a base axis ``'x'``, ``'y'`` or ``'z'`` by ``angle`` (rad), shape ``angle.shape + (3, 3)``."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i = _AXIS_INDEX[axis]
    j, k = (i + 1) % 3, (i + 2) % 3
    R[..., i, i] = 1.0
    R[..., j, j] = c
    R[..., k, k] = c
    R[..., k, j] = s
    R[..., j, k] = -s
    return R


def rot_x(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation about X by ``angle`` (rad): ``(..., 3, 3)``."""
    return rot_axis("x", angle)


def rot_y(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation about Y by ``angle`` (rad): ``(..., 3, 3)``."""
    return rot_axis("y", angle)


def rot_z(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation about Z by ``angle`` (rad): ``(..., 3, 3)``."""
    return rot_axis("z", angle)


def transform(R: ArrayLike | None = None, p: ArrayLike | None = None) -> NDArray[np.float64]:
    """Homogeneous transform from a rotation ``(..., 3, 3)`` and a translation ``(..., 3)`` (mm)."""
    Rm = np.eye(3) if R is None else np.asarray(R, dtype=np.float64)
    pv = np.zeros(3) if p is None else np.asarray(p, dtype=np.float64)
    shape = np.broadcast_shapes(Rm.shape[:-2], pv.shape[:-1])
    T = np.zeros(shape + (4, 4))
    T[..., :3, :3] = Rm
    T[..., :3, 3] = pv
    T[..., 3, 3] = 1.0
    return T


def invert_transforms(T: ArrayLike) -> NDArray[np.float64]:
    """Inverse of rigid transforms ``(..., 4, 4)``: ``[Rᵀ, -Rᵀp]``."""
    T = check_transforms(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def rotation_from_abc(abc_rad: ArrayLike) -> NDArray[np.float64]:
    """``Rz(A)·Ry(B)·Rx(C)`` from ``(..., 3)`` angles A, B, C in radians → ``(..., 3, 3)``."""
    v = np.asarray(abc_rad, dtype=np.float64)
    ca, sa = np.cos(v[..., 0]), np.sin(v[..., 0])
    cb, sb = np.cos(v[..., 1]), np.sin(v[..., 1])
    cc, sc = np.cos(v[..., 2]), np.sin(v[..., 2])
    R = np.empty(v.shape[:-1] + (3, 3))
    R[..., 0, 0] = ca * cb
    R[..., 0, 1] = ca * sb * sc - sa * cc
    R[..., 0, 2] = ca * sb * cc + sa * sc
    R[..., 1, 0] = sa * cb
    R[..., 1, 1] = sa * sb * sc + ca * cc
    R[..., 1, 2] = sa * sb * cc - ca * sc
    R[..., 2, 0] = -sb
    R[..., 2, 1] = cb * sc
    R[..., 2, 2] = cb * cc
    return R


def abc_from_rotation(R: ArrayLike) -> NDArray[np.float64]:
    """KUKA A, B, C in radians ``(..., 3)`` from rotations ``(..., 3, 3)``.

    B = atan2(-r20, √(r00² + r10²)) ∈ [-π/2, π/2]; A = atan2(r10, r00) ∈ (-π, π].
    C is computed from A so that ``Rz(A)·Ry(B)·Rx(C)`` reproduces R to rounding even
    near gimbal lock. At B = ±90° (cos B < :data:`GIMBAL_EPS`) only A ∓ C is
    defined: C = 0 there and A = atan2(-r01, r11).
    """
    R = np.asarray(R, dtype=np.float64)
    r00, r10, r20 = R[..., 0, 0], R[..., 1, 0], R[..., 2, 0]
    r01, r11, r02, r12 = R[..., 0, 1], R[..., 1, 1], R[..., 0, 2], R[..., 1, 2]
    cb = np.sqrt(r00 * r00 + r10 * r10)
    b = np.arctan2(-r20, cb)
    gimbal = cb < GIMBAL_EPS
    a = np.where(gimbal, np.arctan2(-r01, r11), np.arctan2(r10, r00))
    ca, sa = np.cos(a), np.sin(a)
    c = np.arctan2(sa * r02 - ca * r12, ca * r11 - sa * r01)
    c = np.where(gimbal, 0.0, c)
    return np.stack([a, b, c], axis=-1)


def pose_from_xyzabc(v: ArrayLike) -> NDArray[np.float64]:
    """Transforms ``(..., 4, 4)`` from KUKA frames ``(..., 6)``: X, Y, Z in mm, A, B, C in degrees."""
    v = np.asarray(v, dtype=np.float64)
    if v.shape[-1:] != (6,):
        raise InputError(f"an X, Y, Z, A, B, C array must have shape (..., 6), got {v.shape}")
    return transform(rotation_from_abc(np.deg2rad(v[..., 3:])), v[..., :3])


def xyzabc_from_pose(T: ArrayLike) -> NDArray[np.float64]:
    """KUKA frames ``(..., 6)`` (mm, degrees) from transforms ``(..., 4, 4)``; see :func:`abc_from_rotation`."""
    T = check_transforms(T)
    out = np.empty(T.shape[:-2] + (6,))
    out[..., :3] = T[..., :3, 3]
    out[..., 3:] = np.rad2deg(abc_from_rotation(T[..., :3, :3]))
    return out


def rotation_angle_between(R1: ArrayLike, R2: ArrayLike) -> NDArray[np.float64]:
    """Angle (rad) of ``R1ᵀ·R2`` for rotations ``(..., 3, 3)``, accurate for small angles."""
    R1 = np.asarray(R1, dtype=np.float64)
    R2 = np.asarray(R2, dtype=np.float64)
    D = np.einsum("...ji,...jk->...ik", R1, R2)
    w = np.stack([D[..., 2, 1] - D[..., 1, 2], D[..., 0, 2] - D[..., 2, 0], D[..., 1, 0] - D[..., 0, 1]], -1)
    s = 0.5 * np.linalg.norm(w, axis=-1)
    c = 0.5 * (np.trace(D, axis1=-2, axis2=-1) - 1.0)
    return np.arctan2(s, c)


def framed(left: np.ndarray, left_id: np.ndarray, poses: np.ndarray, right: np.ndarray, right_id: np.ndarray) -> np.ndarray:
    """``left[left_id] · poses · right[right_id]`` (M, 4, 4) for frame tables ``left`` (K, 4, 4) and
    ``right`` (J, 4, 4): one product per (left, right) pair, no (M, 4, 4) copies of the frames."""
    if len(poses) == 0:
        return np.array(poses, dtype=np.float64, copy=True)
    pair = left_id * right.shape[0] + right_id
    first = int(pair[0])
    if (pair == first).all():
        return left[first // right.shape[0]] @ poses @ right[first % right.shape[0]]
    out = np.empty_like(poses)
    for p in np.unique(pair).tolist():
        sel = pair == p
        out[sel] = left[p // right.shape[0]] @ poses[sel] @ right[p % right.shape[0]]
    return out
