"""Reference forward kinematics as a chain (a tree) of joints, with passive joints.

In the style of Cristoiu & Nicolescu 2017 (seed 000): at the zero pose every joint
frame keeps the base orientation. Each joint is a translation ``xyz`` (mm) from its
parent joint's frame, then a rotation about its own ``x``, ``y`` or ``z`` axis by
``angle = Σ coeffs[i]·q[i] + offset`` (rad), ``q`` the controller's joint values.
An active joint has one coefficient (its axis, with a sign); a passive joint of a
closed chain (a palletizer's parallelogram) has a linear combination, and a
"reset" joint that restores the base orientation is just a passive joint with
the negated sum. A joint without an axis is a fixed point (a link pin).

``closures`` list pairs of joints linked by a rigid bar outside the tree: their
distance is constant (``distance_mm``) for every q, which the loader checks.

Frames: ``joint2base`` transforms ``(N, 4, 4)`` in mm. All vectorized over N.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from postproc.kinematics.frames import rot_axis

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class ChainJoint:
    """One joint: parent, translation (mm), rotation axis and the angle map."""

    name: str
    parent: str  # "base" or an earlier joint
    xyz: tuple[float, float, float]
    axis: str | None  # "x", "y", "z", or None for a fixed point
    coeffs: tuple[float, ...]  # d angle / d q_i for each controller axis i
    offset: float = 0.0  # rad
    passive: bool = False


@dataclass(frozen=True)
class Closure:
    """Two joints kept at a constant distance by a bar that is not in the tree."""

    a: str
    b: str
    distance_mm: float


@dataclass(frozen=True)
class Chain:
    """A kinematic tree and its flange: ``flange2base = parent2base · Trans(xyz) · rot``."""

    joints: tuple[ChainJoint, ...]
    flange_parent: str
    flange_xyz: tuple[float, float, float]
    flange_rot: tuple[tuple[float, float, float], ...]
    closures: tuple[Closure, ...] = field(default_factory=tuple)

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)

    def path_to(self, name: str) -> list[int]:
        """Indices of the joints from the base to ``name`` (inclusive), base first."""
        path = []
        while name != "base":
            i = self.index(name)
            path.append(i)
            name = self.joints[i].parent
        return path[::-1]


def joint_angles(chain: Chain, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles ``(N, J)`` (rad) of every chain joint for controller values ``q`` (N, n)."""
    C = np.array([j.coeffs for j in chain.joints], dtype=np.float64)  # (J, n)
    off = np.array([j.offset for j in chain.joints])
    return q @ C.T + off


def frames(chain: Chain, q: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """``joint2base`` ``(N, 4, 4)`` for every joint (passive ones too) and ``"flange"``."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    n = q.shape[0]
    ang = joint_angles(chain, q)
    base = np.broadcast_to(np.eye(4), (n, 4, 4))
    out: dict[str, NDArray[np.float64]] = {}
    for k, j in enumerate(chain.joints):
        P = base if j.parent == "base" else out[j.parent]
        L = np.zeros((n, 4, 4))
        L[:, 3, 3] = 1.0
        L[:, :3, 3] = j.xyz
        L[:, :3, :3] = np.eye(3) if j.axis is None else rot_axis(j.axis, ang[:, k])
        out[j.name] = P @ L
    P = base if chain.flange_parent == "base" else out[chain.flange_parent]
    Fl = np.eye(4)
    Fl[:3, :3] = np.array(chain.flange_rot)
    Fl[:3, 3] = chain.flange_xyz
    out["flange"] = P @ Fl
    return out


def fk(chain: Chain, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Flange poses ``(N, 4, 4)`` (mm) from the chain."""
    path = chain.path_to(chain.flange_parent) if chain.flange_parent != "base" else []
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    n = q.shape[0]
    ang = joint_angles(chain, q)
    T = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    for k in path:
        j = chain.joints[k]
        L = np.zeros((n, 4, 4))
        L[:, 3, 3] = 1.0
        L[:, :3, 3] = j.xyz
        L[:, :3, :3] = np.eye(3) if j.axis is None else rot_axis(j.axis, ang[:, k])
        T = T @ L
    Fl = np.eye(4)
    Fl[:3, :3] = np.array(chain.flange_rot)
    Fl[:3, 3] = chain.flange_xyz
    return T @ Fl


def jacobian(chain: Chain, q: NDArray[np.float64], tcp: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Geometric Jacobian ``(N, 6, n)`` of the flange (or TCP) from the chain, base frame.

    Rows (v mm/rad; ω rad/rad). Column i sums ``coeff_ji · [a_j × (p − o_j); a_j]``
    over the joints j on the path to the flange, ``a_j`` the joint's world axis and
    ``o_j`` its origin, so passive joints contribute through their couplings.
    """
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    fr = frames(chain, q)
    Tf = fr["flange"]
    p = Tf[:, :3, 3]
    if tcp is not None:
        p = p + Tf[:, :3, :3] @ np.asarray(tcp, dtype=np.float64)[:3, 3]
    n_ax = q.shape[1]
    J = np.zeros((q.shape[0], 6, n_ax))
    path = chain.path_to(chain.flange_parent) if chain.flange_parent != "base" else []
    for k in path:
        j = chain.joints[k]
        if j.axis is None:
            continue
        Tj = fr[j.name]
        a = Tj[:, :3, _AXES[j.axis]]
        lin = np.cross(a, p - Tj[:, :3, 3])
        for i, c in enumerate(j.coeffs):
            if c != 0.0:
                J[:, :3, i] += c * lin
                J[:, 3:, i] += c * a
    return J


def closure_distances(chain: Chain, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distances ``(N, K)`` (mm) between the joint pairs of every closure."""
    fr = frames(chain, q)
    cols = [np.linalg.norm(fr[c.a][:, :3, 3] - fr[c.b][:, :3, 3], axis=-1) for c in chain.closures]
    return np.stack(cols, axis=-1) if cols else np.zeros((np.atleast_2d(q).shape[0], 0))
