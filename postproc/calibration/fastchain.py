"""Vectorized forward kinematics and Newton inverse of a 6-joint chain with constant link transforms.

The hot path of compensation. A chain is ``E0 · Π_k (M_k · Rot(axis_k, angle_k)) · End`` with
constant 4×4 ``M_k`` (nominal translation and identified link errors) and
``angle_k = coeff_k · (q[qi_k] + theta_k + kappa_k · lever_k(q)) + offset_k``. Poses are held
as ``(3, 4, m)`` blocks (rows, columns, points) over chunks of points, so that a constant
link is one small matrix product and a joint rotation four elementwise column updates.

:meth:`FastChain.solve` finds joints q* whose TCP pose equals a target by Newton's method
from the given joints. The step uses the spherical-wrist structure: the wrist centre (the
A5 origin) moves with A1–A3 only, so the 6×6 system splits into two 3×3 ones, solved in
closed form (Cramer; damped least squares for the wrist block, λ = 1e-3, so that A5 ≈ 0
stays finite). For the real chain this drops terms of the order of the link errors, which
costs one iteration at most.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Points per chunk: the (3, 4, m) work arrays stay in the L2 cache.
CHUNK = 4096
#: Damping of the wrist block (rad): columns are unit axes.
WRIST_DAMPING = 1e-3


class FastChain:
    """Constants of one chain; see the module docstring. ``end`` (4, 4): flange · tool2flange."""

    def __init__(self, M: NDArray[np.float64], axes, qi, coeff, offset, theta, kappa, lever_opw,
                 end: NDArray[np.float64], base: NDArray[np.float64] | None = None):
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
        if base is not None:
            self.M = self.M.copy()
            self.M[0] = np.asarray(base) @ self.M[0]
            self.MT = np.ascontiguousarray(np.transpose(self.M, (0, 2, 1)))

    def with_end(self, end: NDArray[np.float64]) -> FastChain:
        """The same chain with another end transform (flange · tool)."""
        f = FastChain.__new__(FastChain)
        f.__dict__.update(self.__dict__)
        f.end = np.asarray(end, dtype=np.float64)
        f.endT = np.ascontiguousarray(f.end.T)
        return f

    # -- angles -----------------------------------------------------------------
    def _angles(self, qT: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        """Chain angles per link from controller values ``qT`` (6, m)."""
        lev = None
        if np.any(self.kappa):
            p = self.lever_opw
            t2 = qT[1] * p.signs[1] - p.offsets[1]
            t23 = t2 + qT[2] * p.signs[2] - p.offsets[2]
            r3 = (p.c3 * np.sin(t23) + p.a2 * np.cos(t23)) * 1e-3
            lev = {1: p.c2 * 1e-3 * np.sin(t2) + r3, 2: r3}
        out = []
        for k in range(6):
            a = qT[self.qi[k]] + self.theta[k]
            if self.kappa[k] != 0.0 and lev is not None:
                a = a + self.kappa[k] * lev[self.qi[k]]
            out.append(self.coeff[k] * a + self.offset[k])
        return out

    # -- forward ----------------------------------------------------------------
    def _frames(self, qT: NDArray[np.float64], keep: bool):
        """(3, 4, m) TCP block; with ``keep`` also per link the axis (3, m) and origin (3, m)."""
        m = qT.shape[1]
        ang = self._angles(qT)
        Z, O = [], []
        T = None
        for k in range(6):
            if T is None:
                T = np.repeat(self.M[0, :3, :, None], m, axis=2)
            else:
                T = np.matmul(self.MT[k], T)
            a = self.axes[k]
            j, l = (a + 1) % 3, (a + 2) % 3
            if keep:
                Z.append(T[:, a])
                O.append(T[:, 3])
            c, s = np.cos(ang[k]), np.sin(ang[k])
            cj = T[:, j].copy()
            cl = T[:, l]
            T[:, j] = cj * c + cl * s
            T[:, l] = cl * c - cj * s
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

    # -- inverse ----------------------------------------------------------------
    def solve(self, target: NDArray[np.float64], q0: NDArray[np.float64], *, tol_mm: float = 1e-4,
              tol_rad: float = 1e-6, max_iter: int = 10, chunk: int = CHUNK):
        """Joints (N, 6) whose TCP pose is ``target`` (N, 4, 4), by Newton from ``q0`` (N, 6).

        Returns (q, converged (N,) bool, position residual (N,) mm, rotation residual (N,) rad).
        """
        target = np.asarray(target, dtype=np.float64)
        q0 = np.asarray(q0, dtype=np.float64)
        n = q0.shape[0]
        q_out = np.empty((n, 6))
        conv = np.zeros(n, dtype=bool)
        rp = np.empty(n)
        rr = np.empty(n)
        for s in range(0, n, chunk):
            e = min(n, s + chunk)
            qT = np.ascontiguousarray(q0[s:e].T)
            tg = target[s:e]
            pt = np.ascontiguousarray(tg[:, :3, 3].T)  # (3, m)
            Rt = np.ascontiguousarray(tg[:, :3, :3].transpose(1, 2, 0))  # (3, 3, m)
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
                if it == max_iter or done.all():
                    break
                wc = O[4]
                r = p - wc
                v = ep - _cross(w, r)
                # arm block: columns c_k · z_k × (wc − o_k), k = 0..2
                cols = [_cross(Z[k], wc - O[k]) * self.coeff[k] for k in range(3)]
                dq_arm = _cramer(cols, v)
                b = w - sum(Z[k] * (self.coeff[k] * dq_arm[k]) for k in range(3))
                wcols = [Z[k] * self.coeff[k] for k in range(3, 6)]
                dq_w = _dls(wcols, b, WRIST_DAMPING)
                for k in range(3):
                    qT[self.qi[k]] += dq_arm[k]
                    qT[self.qi[k + 3]] += dq_w[k]
            q_out[s:e] = qT.T
            conv[s:e] = done
            rp[s:e] = ne
            rr[s:e] = nw
        return q_out, conv, rp, rr


def _cross(a, b):
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cramer(cols, v):
    """x (3, m) with [c0 c1 c2]·x = v, by Cramer's rule; 0 where the matrix is singular."""
    a, b, c = cols
    bc, ca, ab = _cross(b, c), _cross(c, a), _cross(a, b)
    det = _dot(a, bc)
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=np.abs(det) > 1e-300)
    return np.stack([_dot(v, bc), _dot(v, ca), _dot(v, ab)]) * inv


def _dls(cols, v, lam: float):
    """Damped least squares min ‖C·x − v‖² + λ²‖x‖² for C = [c0 c1 c2] (3×3 per point)."""
    c0, c1, c2 = cols
    l2 = lam * lam
    m00 = _dot(c0, c0) + l2
    m11 = _dot(c1, c1) + l2
    m22 = _dot(c2, c2) + l2
    m01, m02, m12 = _dot(c0, c1), _dot(c0, c2), _dot(c1, c2)
    r0, r1, r2 = _dot(c0, v), _dot(c1, v), _dot(c2, v)
    # symmetric 3×3 inverse by cofactors
    a00 = m11 * m22 - m12 * m12
    a01 = m02 * m12 - m01 * m22
    a02 = m01 * m12 - m02 * m11
    a11 = m00 * m22 - m02 * m02
    a12 = m01 * m02 - m00 * m12
    a22 = m00 * m11 - m01 * m01
    det = m00 * a00 + m01 * a01 + m02 * a02
    inv = 1.0 / det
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
