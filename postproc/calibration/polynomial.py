"""Polynomial kinematics of a small work space (seed 002 §2.2), fitted by linear least squares.

Forward: the measured pose y = (x, y, z, wx, wy, wz) — position in mm and the rotation
vector (rad) of R_c⁻¹·R, R_c the orientation at the region's centre — as polynomials of
the joint angles; inverse: the joint angles as polynomials of y. Variables are centred
and scaled to [−1, 1] over the fitted region, so the least-squares problems stay well
conditioned.

Seed 002's equations (1), (2) are sums of per-joint polynomials, no products of joints
(``separable=True``). Over a 100 mm cube the joints move by a few degrees and the products
of joint deviations are worth millimetres (a term ∂²x/∂q₂∂q₃·Δq₂·Δq₃ with lengths of 1 m),
so the default basis is every monomial up to total degree 3 (84 terms; seed 002 fitted
500 poses), which contains the separable one. The fitted region is stored: the joint box
and the pose box of the fit, and evaluating outside it is an error.

The model predicts the pose of the *measured frame* (the three spheres, or a 6D target) in
the instrument frame. ``robot2world`` and ``marker2flange`` from a rigid fit of the nominal
robot are kept only to express the program's targets and tools in that frame.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from postproc.errors import InputError
from postproc.kinematics.frames import rotation_angle_between, transform

#: Fraction of the half range by which a value may leave the fitted box (rounding of data).
REGION_MARGIN = 1e-6


def monomials(n_vars: int, degree: int, separable: bool) -> NDArray[np.int64]:
    """Exponent table (K, n_vars): powers 0..degree of single variables (separable), or all
    monomials of total degree ≤ degree. Row 0 is the constant."""
    if degree < 1:
        raise InputError(f"polynomial degree must be at least 1, got {degree}")
    rows = [tuple([0] * n_vars)]
    if separable:
        for j in range(n_vars):
            for k in range(1, degree + 1):
                e = [0] * n_vars
                e[j] = k
                rows.append(tuple(e))
    else:
        for d in range(1, degree + 1):
            for combo in itertools.combinations_with_replacement(range(n_vars), d):
                e = [0] * n_vars
                for j in combo:
                    e[j] += 1
                rows.append(tuple(e))
    return np.array(rows, dtype=np.int64)


def design(u: NDArray[np.float64], exps: NDArray[np.int64]) -> NDArray[np.float64]:
    """Design matrix (N, K): Π_j u_j^e_kj."""
    n, nv = u.shape
    dmax = int(exps.max())
    pw = np.ones((dmax + 1, n, nv))
    for d in range(1, dmax + 1):
        pw[d] = pw[d - 1] * u
    V = np.ones((n, len(exps)))
    for j in range(nv):
        V *= pw[exps[:, j], :, j].T
    return V


def design_grad(u: NDArray[np.float64], exps: NDArray[np.int64]) -> NDArray[np.float64]:
    """d design / d u: (N, K, n_vars)."""
    n, nv = u.shape
    dmax = int(exps.max())
    pw = np.ones((dmax + 1, n, nv))
    for d in range(1, dmax + 1):
        pw[d] = pw[d - 1] * u
    G = np.empty((n, len(exps), nv))
    for i in range(nv):
        g = np.ones((n, len(exps)))
        for j in range(nv):
            if j == i:
                e = exps[:, j]
                g *= e * pw[np.maximum(e - 1, 0), :, j].T
            else:
                g *= pw[exps[:, j], :, j].T
        G[:, :, i] = g
    return G


def rotvec(R: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation vectors (N, 3) of rotations (N, 3, 3) (angles below π)."""
    w = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1) * 0.5
    s = np.linalg.norm(w, axis=1)
    c = (np.trace(R, axis1=1, axis2=2) - 1.0) * 0.5
    ang = np.arctan2(s, c)
    f = np.where(s > 1e-12, ang / np.maximum(s, 1e-300), 1.0)
    return w * f[:, None]


def rotmat(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotations (N, 3, 3) from rotation vectors (N, 3) (Rodrigues)."""
    ang = np.linalg.norm(w, axis=1)
    k = w / np.maximum(ang, 1e-300)[:, None]
    K = np.zeros((len(w), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    return np.eye(3) + np.sin(ang)[:, None, None] * K + (1 - np.cos(ang))[:, None, None] * (K @ K)


@dataclass
class PolynomialModel:
    """Fitted forward and inverse polynomials and their region (module docstring).

    ``q_centre``, ``q_scale`` (6,) rad; ``p_centre`` (3,) mm, ``R_centre`` (3, 3); ``y_scale``
    (6,) (mm, rad); ``exponents`` (K, 6); ``forward_coef`` (K, 6); ``inverse_coef`` (K, 6);
    ``q_box`` (6, 2) rad, ``p_box`` (3, 2) mm, ``w_max`` rad: the fitted region.
    """

    degree: int
    separable: bool
    exponents: NDArray[np.int64]
    q_centre: NDArray[np.float64]
    q_scale: NDArray[np.float64]
    p_centre: NDArray[np.float64]
    R_centre: NDArray[np.float64]
    y_scale: NDArray[np.float64]
    forward_coef: NDArray[np.float64]
    inverse_coef: NDArray[np.float64]
    q_box: NDArray[np.float64]
    p_box: NDArray[np.float64]
    w_max: float
    robot2world: NDArray[np.float64]
    marker2flange: NDArray[np.float64]

    # -- coordinates --------------------------------------------------------------
    def _u(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        return (q - self.q_centre) / self.q_scale

    def pose_coords(self, T: NDArray[np.float64]) -> NDArray[np.float64]:
        """y (N, 6): position (mm) and rotation vector (rad) relative to the centre orientation."""
        T = np.asarray(T, dtype=np.float64).reshape(-1, 4, 4)
        w = rotvec(np.einsum("ji,njk->nik", self.R_centre, T[:, :3, :3]))
        return np.concatenate([T[:, :3, 3], w], axis=1)

    def pose_from_coords(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        return transform(self.R_centre @ rotmat(y[:, 3:]), y[:, :3])

    def _v(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        c = np.concatenate([self.p_centre, np.zeros(3)])
        return (y - c) / self.y_scale

    # -- region ---------------------------------------------------------------------
    def joints_inside(self, q: ArrayLike) -> NDArray[np.bool_]:
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        m = REGION_MARGIN * self.q_scale
        return np.all((q >= self.q_box[:, 0] - m) & (q <= self.q_box[:, 1] + m), axis=1)

    def pose_inside(self, T: ArrayLike) -> NDArray[np.bool_]:
        y = self.pose_coords(np.asarray(T, dtype=np.float64))
        m = REGION_MARGIN * self.y_scale[:3]
        ok = np.all((y[:, :3] >= self.p_box[:, 0] - m) & (y[:, :3] <= self.p_box[:, 1] + m), axis=1)
        return ok & (np.linalg.norm(y[:, 3:], axis=1) <= self.w_max * (1 + REGION_MARGIN))

    def _refuse(self, what: str, bad: NDArray[np.bool_], detail: str) -> None:
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"{what} {i + 1} ({int(bad.sum())} of {len(bad)}) is outside the region the polynomial "
                         f"model was fitted in: {detail}")

    # -- forward / inverse ------------------------------------------------------------
    def forward(self, q: ArrayLike, *, check: bool = True) -> NDArray[np.float64]:
        """Predicted measured-frame poses (N, 4, 4) in the instrument frame for joints (N, 6) rad."""
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        if check:
            bad = ~self.joints_inside(q)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                lo, hi = np.rad2deg(self.q_box[:, 0]), np.rad2deg(self.q_box[:, 1])
                j = int(np.argmax((q[i] < self.q_box[:, 0]) | (q[i] > self.q_box[:, 1])))
                self._refuse("pose", bad, f"A{j + 1} = {math.degrees(q[i, j]):.4f}° not in [{lo[j]:.4f}, {hi[j]:.4f}]")
        return self.pose_from_coords(self.forward_coords(q))

    def forward_coords(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        return design(self._u(q), self.exponents) @ self.forward_coef * self.y_scale + np.concatenate(
            [self.p_centre, np.zeros(3)])

    def inverse(self, T: ArrayLike, *, check: bool = True, refine: bool = True, tol_mm: float = 1e-5,
                max_iter: int = 8) -> NDArray[np.float64]:
        """Joints (N, 6) rad whose predicted pose is T (N, 4, 4): the inverse polynomial, then
        (``refine``) Newton on the forward polynomial to ``tol_mm``."""
        T = np.asarray(T, dtype=np.float64).reshape(-1, 4, 4)
        if check:
            bad = ~self.pose_inside(T)
            if bad.any():
                y = self.pose_coords(T)
                i = int(np.flatnonzero(bad)[0])
                self._refuse("target", bad, f"position {np.round(y[i, :3], 3).tolist()} mm, box "
                             f"{np.round(self.p_box, 3).tolist()}, rotation {math.degrees(np.linalg.norm(y[i, 3:])):.3f}° "
                             f"(fitted up to {math.degrees(self.w_max):.3f}°)")
        yt = self.pose_coords(T)
        q = design(self._v(yt), self.exponents) @ self.inverse_coef * self.q_scale + self.q_centre
        if not refine:
            return q
        for _ in range(max_iter):
            u = self._u(q)
            r = yt - self.forward_coords(q)
            if np.all(np.linalg.norm(r[:, :3], axis=1) < tol_mm) and np.all(np.linalg.norm(r[:, 3:], axis=1) < tol_mm * 1e-3):
                break
            G = design_grad(u, self.exponents)  # (N, K, 6)
            J = np.einsum("nkj,ki->nij", G, self.forward_coef) * self.y_scale[None, :, None] / self.q_scale[None, None, :]
            q = q + np.linalg.solve(J, r[:, :, None])[:, :, 0]
        return q


def _rigid_fit(robot, q: NDArray[np.float64], M: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """robot2world B and marker2flange X minimizing Σ ‖B·F(q)·X − M‖ (positions, rotations × 1 m)."""
    from postproc.calibration.geometric import kabsch

    F = robot.fk(q)
    L = 1000.0
    X0 = np.eye(4)
    B0 = kabsch(F[:, :3, 3], M[:, :3, 3])
    # rotation estimate of X from the orientations: R_X ≈ mean of F⁻¹·B⁻¹·M
    Rx = np.einsum("nji,jk,nkl->nil", F[:, :3, :3], B0[:3, :3].T, M[:, :3, :3]).mean(axis=0)
    U, _, Vt = np.linalg.svd(Rx)
    X0[:3, :3] = U @ np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))]) @ Vt

    def unpack(z):
        B = B0 @ transform(rotmat(z[None, 3:6])[0], z[:3])
        X = X0 @ transform(rotmat(z[None, 9:12])[0], z[6:9])
        return B, X

    def fun(z):
        B, X = unpack(z)
        P = B @ F @ X
        dp = (P[:, :3, 3] - M[:, :3, 3]).ravel()
        dr = (P[:, :3, :3] - M[:, :3, :3]).reshape(len(q), -1).ravel() * L
        return np.concatenate([dp, dr])

    res = least_squares(fun, np.zeros(12), method="lm")
    return unpack(res.x)


def fit_polynomial(robot, joints: ArrayLike, poses: ArrayLike, *, degree: int = 3, separable: bool = False) -> PolynomialModel:
    """Fit forward and inverse polynomials to measured poses (N, 4, 4) at joints (N, 6) rad."""
    q = np.asarray(joints, dtype=np.float64)
    T = np.asarray(poses, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 6 or T.shape != (len(q), 4, 4):
        raise InputError(f"polynomial fit needs joints (N, 6) and poses (N, 4, 4), got {q.shape} and {T.shape}")
    exps = monomials(6, degree, separable)
    if len(q) < 1.5 * len(exps):
        raise InputError(f"{len(q)} poses are too few for {len(exps)} polynomial terms (need at least "
                         f"{math.ceil(1.5 * len(exps))}; lower --degree or measure more)")
    q_lo, q_hi = q.min(axis=0), q.max(axis=0)
    qc = 0.5 * (q_lo + q_hi)
    qs = np.maximum(0.5 * (q_hi - q_lo), 1e-9)
    p = T[:, :3, 3]
    pc = 0.5 * (p.min(axis=0) + p.max(axis=0))
    # centre orientation: the measured orientation nearest to the chordal mean
    Rm = T[:, :3, :3].mean(axis=0)
    U, _, Vt = np.linalg.svd(Rm)
    Rc = U @ np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    w = rotvec(np.einsum("ji,njk->nik", Rc, T[:, :3, :3]))
    y = np.concatenate([p, w], axis=1)
    ys = np.concatenate([np.maximum(0.5 * (p.max(axis=0) - p.min(axis=0)), 1e-6),
                         np.maximum(np.abs(w).max(axis=0), 1e-9)])
    yc = np.concatenate([pc, np.zeros(3)])
    Vf = design((q - qc) / qs, exps)
    cf, *_ = np.linalg.lstsq(Vf, (y - yc) / ys, rcond=None)
    Vi = design((y - yc) / ys, exps)
    ci, *_ = np.linalg.lstsq(Vi, (q - qc) / qs, rcond=None)
    B, X = _rigid_fit(robot, q, T)
    return PolynomialModel(degree, separable, exps, qc, qs, pc, Rc, ys, cf, ci,
                           np.stack([q_lo, q_hi], axis=1), np.stack([p.min(axis=0), p.max(axis=0)], axis=1),
                           float(np.linalg.norm(w, axis=1).max()), B, X)


def pose_errors(A: NDArray[np.float64], B: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Position (mm) and rotation (deg) differences of pose stacks (N, 4, 4)."""
    return (np.linalg.norm(A[:, :3, 3] - B[:, :3, 3], axis=1),
            np.rad2deg(rotation_angle_between(A[:, :3, :3], B[:, :3, :3])))
