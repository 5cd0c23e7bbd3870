"""Vectorized forward kinematics and Newton inverse of a 6-joint chain with constant link transforms.

The hot path of compensation. A chain is ``E0 · Π_k (M_k · Rot(axis_k, angle_k)) · End`` with
constant 4×4 ``M_k`` (nominal translation and identified link errors) and
``angle_k = coeff_k · (q[qi_k] + theta_k + kappa_k · lever_k(q)) + offset_k``. Poses are held
as ``(3, 4, m)`` blocks (rows, columns, points) over chunks of points, so that a constant
link is one small matrix product and a joint rotation four elementwise column updates.

:meth:`FastChain.solve` finds joints q* whose TCP pose equals a target by Newton's method
from the given joints. The step uses the spherical-wrist structure: the wrist centre (the
A5 origin) moves with A1–A3 only, so the 6×6 system splits into two 3×3 ones, inverted in
closed form (Cramer's rule). The inverses are formed once at the nominal joints and reused (the
chord variant of Newton's method): the Jacobian moves by O(|Δq|) ≈ 1e-3 over the correction
and the neglected coupling is of the order of the link errors, so each step still gains
about three digits; two steps reach 1e-4 mm from millimetre errors. Near the wrist
singularity (|det| of the wrist block, ≈ |sin A5|, below :data:`WRIST_SINGULAR`) a small
orientation change needs large A4/A6 turns: there the wrist takes :data:`WRIST_STEPS` damped
least-squares steps on its current axes, and the arm places the TCP exactly for the rotation
the wrist achieved (position first); :class:`Solution` marks such points ``partial`` when the
position converged and the orientation error is no larger than at the start.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

#: Points per chunk: the (3, 4, m) work arrays stay in the L2 cache.
CHUNK = 4096
#: |det| of the wrist block (≈ |sin A5|) below which the wrist step is damped least squares,
#: refreshed every iteration; above it the undamped inverse of the first iteration is reused.
WRIST_SINGULAR = 0.05
#: Damped wrist steps near the singularity; after them only the arm moves (position first).
WRIST_STEPS = 3
#: Largest damping λ of the wrist block (at A5 = 0); it fades out towards WRIST_SINGULAR.
WRIST_DAMPING = 0.1


class Solution(NamedTuple):
    """Result of :meth:`FastChain.solve` (arrays over N)."""

    q: NDArray[np.float64]  # (N, 6) rad
    converged: NDArray[np.bool_]  # position and orientation within tolerance
    residual_mm: NDArray[np.float64]
    residual_rad: NDArray[np.float64]
    partial: NDArray[np.bool_]  # near the wrist singularity: position converged, orientation no worse than at q0


class FastChain:
    """Constants of one chain; see the module docstring. ``end`` (4, 4): flange · tool2flange."""

    def __init__(self, M: NDArray[np.float64], axes, qi, coeff, offset, theta, kappa, lever_opw,
                 end: NDArray[np.float64]):
        self.M = np.asarray(M, dtype=np.float64)
        self.MT = np.ascontiguousarray(np.transpose(self.M, (0, 2, 1)))
        self.axes = tuple(int(a) for a in axes)
        self.qi = tuple(int(i) for i in qi)
        self.coeff = np.asarray(coeff, dtype=np.float64)
        self.offset = np.asarray(offset, dtype=np.float64)
        self.theta = np.asarray(theta, dtype=np.float64)
        self.kappa = np.asarray(kappa, dtype=np.float64)
        self.lever_opw = lever_opw  # OPWParameters (for the gravity lever) or None
        self.end = np.asarray(end, dtype=np.float64)
        self.endT = np.ascontiguousarray(self.end.T)

    # -- angles -----------------------------------------------------------------
    def _angles(self, qT: NDArray[np.float64]) -> NDArray[np.float64]:
        """Chain angles (6, m) per link from controller values ``qT`` (6, m)."""
        A = (qT if self.qi == (0, 1, 2, 3, 4, 5) else qT[list(self.qi)]) * self.coeff[:, None]
        A += (self.coeff * self.theta + self.offset)[:, None]
        if np.any(self.kappa):
            p = self.lever_opw
            t2 = qT[1] * p.signs[1] - p.offsets[1]
            t23 = t2 + qT[2] * p.signs[2] - p.offsets[2]
            r3 = (p.c3 * np.sin(t23) + p.a2 * np.cos(t23)) * 1e-3
            lev = {1: p.c2 * 1e-3 * np.sin(t2) + r3, 2: r3}
            for k in range(6):
                if self.kappa[k] != 0.0 and self.qi[k] in lev:
                    A[k] += (self.coeff[k] * self.kappa[k]) * lev[self.qi[k]]
        return A

    # -- forward ----------------------------------------------------------------
    def _frames(self, qT: NDArray[np.float64], keep: bool):
        """(3, 4, m) TCP block; with ``keep`` also per link the axis (3, m) and origin (3, m)."""
        m = qT.shape[1]
        ang = self._angles(qT)
        C, S = np.cos(ang), np.sin(ang)
        Z, O = [], []
        # first link: M0 · Rot(axis, angle) from the constants directly
        a = self.axes[0]
        j, l = (a + 1) % 3, (a + 2) % 3
        M0 = self.M[0, :3]
        T = np.empty((3, 4, m))
        T[:, a] = M0[:, a, None]
        T[:, 3] = M0[:, 3, None]
        np.multiply.outer(M0[:, j], C[0], out=T[:, j])
        T[:, j] += np.multiply.outer(M0[:, l], S[0])
        np.multiply.outer(M0[:, l], C[0], out=T[:, l])
        T[:, l] -= np.multiply.outer(M0[:, j], S[0])
        if keep:
            Z.append(T[:, a])
            O.append(T[:, 3])
        for k in range(1, 6):
            T = np.matmul(self.MT[k], T)
            a = self.axes[k]
            j, l = (a + 1) % 3, (a + 2) % 3
            if keep:
                Z.append(T[:, a])
                O.append(T[:, 3])
            c, s = C[k], S[k]
            cj, cl = T[:, j], T[:, l]
            u = cj * c
            u += cl * s
            cl *= c
            cl -= cj * s
            cj[...] = u
        T = np.matmul(self.endT, T)
        return T, Z, O

    def fk(self, q: NDArray[np.float64], out: NDArray[np.float64] | None = None, chunk: int = CHUNK) -> NDArray[np.float64]:
        """TCP poses (N, 4, 4) for controller joints (N, 6) rad."""
        q = np.asarray(q, dtype=np.float64)
        n = q.shape[0]
        res = np.empty((n, 4, 4)) if out is None else out
        res[:, 3, :3] = 0.0
        res[:, 3, 3] = 1.0
        for s in range(0, n, chunk):
            e = min(n, s + chunk)
            T, _, _ = self._frames(np.ascontiguousarray(q[s:e].T), False)
            res[s:e, :3, :] = T.transpose(2, 0, 1)
        return res

    def _factors(self, Z, O, wc):
        """Inverse blocks of the decoupled Jacobian at one pose: ``Ai`` (3, 3, m) maps the wrist-centre
        displacement to A1–A3, ``Bz`` (3, 3, m) their angular velocity columns, ``Wi`` (3, 3, m) maps
        the remaining rotation to A4–A6, and ``sing`` (m,) where the wrist is near its singularity
        (there ``Wi`` is zero: the step is damped least squares, formed every iteration)."""
        a, b, c = (_cross(Z[k], wc - O[k]) * self.coeff[k] for k in range(3))
        bc, ca, ab = _cross(b, c), _cross(c, a), _cross(a, b)
        det = _dot(a, bc)
        inv = np.divide(1.0, det, out=np.zeros_like(det), where=np.abs(det) > 1e-300)
        Ai = np.stack([bc, ca, ab]) * inv
        Bz = np.stack([Z[k] * self.coeff[k] for k in range(3)])
        z4, z5, z6 = (Z[k] * self.coeff[k] for k in range(3, 6))
        c56, c64, c45 = _cross(z5, z6), _cross(z6, z4), _cross(z4, z5)
        dw = _dot(z4, c56)
        sing = np.abs(dw) < WRIST_SINGULAR
        Wi = np.stack([c56, c64, c45]) * np.divide(1.0, dw, out=np.zeros_like(dw), where=~sing)
        return Ai, Bz, Wi, sing

    # -- inverse ----------------------------------------------------------------
    def solve(self, target: NDArray[np.float64], q0: NDArray[np.float64], *, target_tool: NDArray[np.float64] | None = None,
              tol_mm: float = 1e-4, tol_rad: float = 1e-6, max_iter: int = 10, chunk: int = CHUNK):
        """Joints (N, 6) whose TCP pose is ``target`` (N, 4, 4), by Newton from ``q0`` (N, 6).

        With ``target_tool`` (4, 4), ``target`` holds flange poses and the TCP target is
        ``target · target_tool`` (formed per chunk). Returns a :class:`Solution`.
        """
        toolT = None if target_tool is None else np.ascontiguousarray(np.asarray(target_tool, dtype=np.float64).T)
        target = np.asarray(target, dtype=np.float64)
        q0 = np.asarray(q0, dtype=np.float64)
        n = q0.shape[0]
        q_out = np.empty((n, 6))
        conv = np.zeros(n, dtype=bool)
        rp = np.empty(n)
        rr = np.empty(n)
        rr0 = np.empty(n)
        near = np.zeros(n, dtype=bool)
        for s in range(0, n, chunk):
            e = min(n, s + chunk)
            qc = np.ascontiguousarray(q0[s:e].T)  # (6, m): the chunk's result
            blk = np.ascontiguousarray(target[s:e, :3, :].transpose(1, 2, 0))  # (3, 4, m)
            if toolT is not None:
                blk = np.matmul(toolT, blk)
            pt = np.ascontiguousarray(blk[:, 3])  # (3, m)
            Rt = np.ascontiguousarray(blk[:, :3])  # (3, 3, m)
            idx = None  # indices of the points still iterating (None: all)
            qT = qc.copy()
            for it in range(max_iter + 1):
                T, Z, O = self._frames(qT, True)
                p = T[:, 3]
                ep = pt - p
                R = T[:, :3]
                # w = vee(Rt·Rᵀ − R·Rtᵀ) / 2, the world-frame rotation that takes R to Rt (small)
                d01 = Rt[0, 0] * R[1, 0] + Rt[0, 1] * R[1, 1] + Rt[0, 2] * R[1, 2]
                d10 = Rt[1, 0] * R[0, 0] + Rt[1, 1] * R[0, 1] + Rt[1, 2] * R[0, 2]
                d02 = Rt[0, 0] * R[2, 0] + Rt[0, 1] * R[2, 1] + Rt[0, 2] * R[2, 2]
                d20 = Rt[2, 0] * R[0, 0] + Rt[2, 1] * R[0, 1] + Rt[2, 2] * R[0, 2]
                d12 = Rt[1, 0] * R[2, 0] + Rt[1, 1] * R[2, 1] + Rt[1, 2] * R[2, 2]
                d21 = Rt[2, 0] * R[1, 0] + Rt[2, 1] * R[1, 1] + Rt[2, 2] * R[1, 2]
                w = np.stack([d21 - d12, d02 - d20, d10 - d01]) * 0.5
                ne = np.sqrt(ep[0] ** 2 + ep[1] ** 2 + ep[2] ** 2)
                nw = np.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
                done = (ne < tol_mm) & (nw < tol_rad)
                sel = slice(None) if idx is None else idx
                rp[s:e][sel] = ne
                rr[s:e][sel] = nw
                conv[s:e][sel] = done
                qc[:, sel] = qT
                if it == 0:
                    rr0[s:e] = nw
                if it == max_iter or done.all():
                    break
                wc = O[4]
                if it == 0:  # factorize once (chord Newton): the Jacobian moves by O(|dq|) ≈ 1e-3
                    Ai, Bz, Wi, sing = self._factors(Z, O, wc)
                    near[s:e] = sing
                v = ep - _cross(w, p - wc)
                dq_arm = Ai[:, 0] * v[0] + Ai[:, 1] * v[1] + Ai[:, 2] * v[2]
                b = w - (Bz[0] * dq_arm[0] + Bz[1] * dq_arm[1] + Bz[2] * dq_arm[2])
                dq_w = Wi[:, 0] * b[0] + Wi[:, 1] * b[1] + Wi[:, 2] * b[2]
                if sing.any():
                    # near A5 = 0: damped least squares on the current wrist axes; then the arm
                    # joints place the TCP exactly for the rotation the wrist achieves (position first)
                    js = np.flatnonzero(sing)
                    cols = [Z[k][:, js] * self.coeff[k] for k in range(3, 6)]
                    dw = _dot(cols[0], _cross(cols[1], cols[2]))
                    fade = np.clip(1.0 - (dw / WRIST_SINGULAR) ** 2, 0.0, 1.0)
                    dqs = _dls(cols, b[:, js], WRIST_DAMPING**2 * fade)
                    if it >= WRIST_STEPS:  # then the wrist stays and the arm finishes the position
                        dqs[:] = 0.0
                    dq_w[:, js] = dqs
                    pj = p[:, js]
                    rot = cols[0] * dqs[0] + cols[1] * dqs[1] + cols[2] * dqs[2]
                    arm = [_cross(Z[k][:, js], pj - O[k][:, js]) * self.coeff[k] for k in range(3)]
                    dq_arm[:, js] = _solve3(arm, ep[:, js] - _cross(rot, pj - wc[:, js]))
                for k in range(3):
                    qT[self.qi[k]] += dq_arm[k]
                    qT[self.qi[k + 3]] += dq_w[k]
                if done.any():  # carry on with the points not yet converged only
                    keep = ~done
                    idx = np.flatnonzero(keep) if idx is None else idx[keep]
                    qT, pt, Rt = qT[:, keep], pt[:, keep], Rt[:, :, keep]
                    Ai, Bz, Wi, sing = Ai[:, :, keep], Bz[:, :, keep], Wi[:, :, keep], sing[keep]
            q_out[s:e] = qc.T
        partial = near & ~conv & (rp < tol_mm) & (rr <= rr0)
        return Solution(q_out, conv, rp, rr, partial)


def _cross(a, b):
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _solve3(cols, v):
    """x (3, m) with [c0 c1 c2]·x = v by Cramer's rule; 0 where the matrix is singular."""
    a, b, c = cols
    bc, ca, ab = _cross(b, c), _cross(c, a), _cross(a, b)
    det = _dot(a, bc)
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=np.abs(det) > 1e-300)
    return np.stack([_dot(v, bc), _dot(v, ca), _dot(v, ab)]) * inv


def _dls(cols, v, lam2):
    """Damped least squares min ‖C·x − v‖² + λ²‖x‖² for C = [c0 c1 c2] (3×3 per point), λ² (m,)."""
    c0, c1, c2 = cols
    m00 = _dot(c0, c0) + lam2
    m11 = _dot(c1, c1) + lam2
    m22 = _dot(c2, c2) + lam2
    m01, m02, m12 = _dot(c0, c1), _dot(c0, c2), _dot(c1, c2)
    r0, r1, r2 = _dot(c0, v), _dot(c1, v), _dot(c2, v)
    a00 = m11 * m22 - m12 * m12
    a01 = m02 * m12 - m01 * m22
    a02 = m01 * m12 - m02 * m11
    a11 = m00 * m22 - m02 * m02
    a12 = m01 * m02 - m00 * m12
    a22 = m00 * m11 - m01 * m01
    det = m00 * a00 + m01 * a01 + m02 * a02
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=np.abs(det) > 1e-300)
    return np.stack([(a00 * r0 + a01 * r1 + a02 * r2) * inv,
                     (a01 * r0 + a11 * r1 + a12 * r2) * inv,
                     (a02 * r0 + a12 * r1 + a22 * r2) * inv])


def chain_for(model, values: NDArray[np.float64], tool2flange: NDArray[np.float64] | None = None) -> FastChain:
    """The :class:`FastChain` of an :class:`~postproc.calibration.geometric.ErrorModel` at ``values``
    (robot base frame, base parameters not applied), ending at ``flange · tool2flange``."""
    M = model.link_transforms(values)
    th, co = model.joint_terms(values)
    L = model.links
    end = model.flange if tool2flange is None else model.flange @ np.asarray(tool2flange, dtype=np.float64)
    return FastChain(M, [lk.axis for lk in L], [lk.qi for lk in L], [lk.coeff for lk in L],
                     [lk.offset for lk in L], th, co, model.robot.opw, end)


__all__ = ["CHUNK", "FastChain", "chain_for"]
