"""Vectorized forward kinematics and Newton inverse of a 6-joint chain with constant link transforms.

The hot path of compensation. A chain is ``E0 · Π_k (M_k · Rot(axis_k, angle_k)) · End`` with
constant 4×4 ``M_k`` (nominal translation and identified link errors) and
``angle_k = coeff_k · (q[qi_k] + theta_k + kappa_k · lever_k(q)) + offset_k``. Poses are held
as ``(3, 4, m)`` blocks (rows, columns, points) over chunks of points, so that a constant
link is one small matrix product and a joint rotation four elementwise column updates.

:meth:`FastChain.solve` finds joints q* whose TCP pose equals a target by Newton's method
from the given joints. The step solves the exact 6×6 system through the spherical-wrist
structure: referred to the wrist centre (the A5 origin), the arm joints A1–A3 and the wrist
joints A4–A6 form 3×3 blocks ``[A C; B W]`` with a small coupling C (the identified wrist axes
pass near the centre), solved in closed form (cofactors) through the Schur complement
``W − B·A⁻¹·C``. The Jacobian is formed anew at every step (quadratic convergence): from
5 mm and 0.03 rad (the KR 210-2 sample) two steps reach 5e-5 mm and 1e-7 rad, where the chord
variant (the factors of q0 reused) needed four. The second step reuses the first one's factors
where the first step's contraction promises convergence with them (e1² / e0 below the
tolerance: small corrections, the chord error is about e1 · e1 / e0), saving a factorization.
Each point stops once within tolerance; only the others iterate on. Near the wrist singularity (|det| of the wrist block, ≈ |sin A5|,
below :data:`WRIST_SINGULAR`) a small orientation change needs large A4/A6 turns: there the
wrist takes :data:`WRIST_STEPS` damped least-squares steps on its current axes, and the arm
places the TCP exactly for the rotation the wrist achieved (position first); :class:`Solution`
marks such points ``partial`` when the position converged and the orientation error is no
larger than at the start.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

#: Points per chunk: the (3, 4, m) work arrays stay in the L2 cache.
CHUNK = 4096
#: |det| of the wrist block (the Schur complement, ≈ |sin A5|) below which the wrist step is
#: damped least squares.
WRIST_SINGULAR = 0.05
#: Damped wrist steps near the singularity; after them only the arm moves (position first).
WRIST_STEPS = 3
#: Newton steps every chunk takes; the points of all chunks left over then iterate together.
FIRST_STEPS = 2
#: Least share of a chunk's points whose first step promises convergence with the chord step for
#: the chunk's second step to reuse the first factors (the others are left over).
CHORD_SHARE = 0.9
#: Largest change of a link angle (rad) in one step for which its cos and sin are updated by
#: the addition theorem (:func:`_turn`) rather than evaluated anew.
TURN_MAX = 0.1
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
        self.icoeff = 1.0 / self.coeff
        self.offset = np.asarray(offset, dtype=np.float64)
        self.theta = np.asarray(theta, dtype=np.float64)
        self.kappa = np.asarray(kappa, dtype=np.float64)
        self.lever_opw = lever_opw  # OPWParameters (for the gravity lever) or None
        self._turnable = not np.any(self.kappa)  # link angles linear in q
        self._perm = sorted(self.qi) == list(range(6))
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
    def _frames(self, qT: NDArray[np.float64], keep: bool, CS=None):
        """(3, 4, m) TCP block; with ``keep`` also the joint axes ``Z`` and origins ``O``, each
        (3, 6, m) (component, link, point): the frame of link k just before its rotation; and the
        cos and sin (6, m) of the link angles (given as ``CS``, or computed from ``qT``)."""
        m = qT.shape[1]
        if CS is None:
            ang = self._angles(qT)
            CS = np.cos(ang), np.sin(ang)
        C, S = CS
        Z = O = None
        if keep:
            Z = np.empty((3, 6, m))
            O = np.empty((3, 6, m))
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
            Z[:, 0] = M0[:, a, None]
            O[:, 0] = M0[:, 3, None]
        for k in range(1, 6):
            T = np.matmul(self.MT[k], T)
            a = self.axes[k]
            j, l = (a + 1) % 3, (a + 2) % 3
            if keep:
                Z[:, k] = T[:, a]
                O[:, k] = T[:, 3]
            c, s = C[k], S[k]
            cj, cl = T[:, j], T[:, l]
            u = cj * c
            u += cl * s
            cl *= c
            cl -= cj * s
            cj[...] = u
        T = np.matmul(self.endT, T)
        return T, Z, O, CS

    def fk(self, q: NDArray[np.float64], out: NDArray[np.float64] | None = None, chunk: int = CHUNK) -> NDArray[np.float64]:
        """TCP poses (N, 4, 4) for controller joints (N, 6) rad."""
        q = np.asarray(q, dtype=np.float64)
        n = q.shape[0]
        res = np.empty((n, 4, 4)) if out is None else out
        res[:, 3, :3] = 0.0
        res[:, 3, 3] = 1.0
        for s in range(0, n, chunk):
            e = min(n, s + chunk)
            T = self._frames(np.ascontiguousarray(q[s:e].T), False)[0]
            res[s:e, :3, :] = T.transpose(2, 0, 1)
        return res

    # -- inverse ----------------------------------------------------------------
    def _factor(self, Z, O):
        """The Newton system at the current pose, factorized: the exact 6 × 6 system, split at the
        wrist centre ``wc`` (the A5 origin) into 3 × 3 blocks ``[A C; B W]`` (A, B: the linear
        velocity of ``wc`` and the angular velocity from A1–A3; C, W: those from A4–A6; C is small,
        the wrist axes of the identified chain pass near ``wc``, and its A5 column is zero), with
        ``A⁻¹`` and the inverse of the Schur complement ``S = W − B·A⁻¹·C`` in closed form
        (cofactors). The columns are those of the unit joint axes (the chain's coefficients divide
        the step). Also where the wrist is near its singularity (|det S| < :data:`WRIST_SINGULAR`;
        there the inverse of S is zero)."""
        wc = O[:, 4]
        J = _cross(Z, wc[:, None] - O)  # (3, 6, m) linear velocity of wc per unit joint rate
        B, W = Z[:, :3], Z[:, 3:]
        Ai = _cross(J[:, [1, 2, 0]], J[:, [2, 0, 1]])  # rows of det(A) · A⁻¹ (component, row)
        Ai *= _inv(_dot(J[:, 0], Ai[:, 0]))
        G = np.einsum("crm,cjm->rjm", Ai, J[:, 3::2])  # A⁻¹ C for the A4 and A6 columns
        Sm = W.copy()  # Schur complement (component, column); its A5 column is W's
        Sm[:, ::2] -= np.einsum("crm,rjm->cjm", B, G)
        Si = _cross(Sm[:, [1, 2, 0]], Sm[:, [2, 0, 1]])
        ds = _dot(Sm[:, 0], Si[:, 0])
        sing = np.abs(ds) < WRIST_SINGULAR
        Si *= np.divide(1.0, ds, out=np.zeros_like(ds), where=~sing)
        return Ai, G, Si, ds, sing, B.copy()

    def _step(self, fac, Z, O, p, ep, w, it: int):
        """The Newton step (6, m) from the factors ``fac`` (:meth:`_factor`, at this pose or, the
        chord step, at the previous one) and the current pose's errors ``ep``, ``w``. Near the wrist
        singularity the wrist takes a damped least-squares step on the current axes (none from step
        :data:`WRIST_STEPS` on) and the arm places the TCP for the rotation it achieves."""
        Ai, G, Si, ds, sing, B = fac
        wc = O[:, 4]
        v = ep - _cross(w, p - wc)  # wanted linear velocity of wc
        u = np.einsum("crm,cm->rm", Ai, v)  # A⁻¹ v
        b = w - np.einsum("crm,rm->cm", B, u)
        dq = np.empty((6,) + u.shape[1:])
        dq_w = dq[3:]
        np.einsum("cjm,cm->jm", Si, b, out=dq_w)
        dq[:3] = u
        dq[:3] -= np.einsum("rjm,jm->rm", G, dq_w[::2])
        if sing.any():
            # near A5 = 0: damped least squares on the current wrist axes; then the arm joints
            # place the TCP exactly for the rotation the wrist achieves (position first)
            js = np.flatnonzero(sing)
            cols = [Z[:, k, js] for k in range(3, 6)]
            fade = np.clip(1.0 - (ds[js] / WRIST_SINGULAR) ** 2, 0.0, 1.0)
            dqs = _dls(cols, b[:, js], WRIST_DAMPING**2 * fade)
            if it >= WRIST_STEPS:  # then the wrist stays and the arm finishes the position
                dqs[:] = 0.0
            dq_w[:, js] = dqs
            pj = p[:, js]
            rot = cols[0] * dqs[0] + cols[1] * dqs[1] + cols[2] * dqs[2]
            arm = [_cross(Z[:, k, js], pj - O[:, k, js]) for k in range(3)]
            dq[:3, js] = _solve3(arm, ep[:, js] - _cross(rot, pj - wc[:, js]))
        dq *= self.icoeff[:, None]
        return dq

    def solve(self, target: NDArray[np.float64], q0: NDArray[np.float64], *, target_tool: NDArray[np.float64] | None = None,
              tol_mm: float = 1e-4, tol_rad: float = 1e-6, max_iter: int = 10, chunk: int | None = None):
        """Joints (N, 6) whose TCP pose is ``target`` (N, 4, 4), by Newton from ``q0`` (N, 6).

        With ``target_tool`` (4, 4), ``target`` holds flange poses and the TCP target is
        ``target · target_tool`` (formed per chunk). Each point stops once within ``tol_mm`` and
        ``tol_rad``; only the others iterate on. The chunks take :data:`FIRST_STEPS` steps; the
        points left over from all of them then iterate together (a few stragglers do not cost
        every chunk a pass). Returns a :class:`Solution`.
        """
        chunk = chunk or CHUNK
        toolT = None if target_tool is None else np.ascontiguousarray(np.asarray(target_tool, dtype=np.float64).T)
        target = np.asarray(target, dtype=np.float64)
        q0 = np.asarray(q0, dtype=np.float64)
        n = q0.shape[0]
        res = (np.empty((n, 6)), np.zeros(n, dtype=bool), np.empty(n), np.empty(n), np.empty(n), np.zeros(n, dtype=bool))
        first = min(max_iter, FIRST_STEPS)
        left_g, left_q = [], []
        for s in range(0, n, chunk):
            e = min(n, s + chunk)
            pt, Rt = _tcp_targets(target[s:e], toolT)
            g, q = self._iterate(np.ascontiguousarray(q0[s:e].T), pt, Rt, np.arange(s, e), 0, first, res, tol_mm, tol_rad)
            if g.size:
                left_g.append(g)
                left_q.append(q)
        if left_g and first < max_iter:
            g, q = np.concatenate(left_g), np.concatenate(left_q, axis=1)
            for s in range(0, len(g), chunk):
                gs = g[s : s + chunk]
                pt, Rt = _tcp_targets(target[gs], toolT)
                self._iterate(np.ascontiguousarray(q[:, s : s + chunk]), pt, Rt, gs, first, max_iter, res, tol_mm, tol_rad)
        q_out, conv, rp, rr, rr0, near = res
        partial = near & ~conv & (rp < tol_mm) & (rr <= rr0)
        return Solution(q_out, conv, rp, rr, partial)

    def _iterate(self, qT, pt, Rt, g, it0: int, it1: int, res, tol_mm: float, tol_rad: float):
        """Newton iterations ``it0`` … ``it1`` (the last one only checks) of the points ``g`` (global
        indices) from joints ``qT`` (6, m) to TCP targets ``pt`` (3, m), ``Rt`` (3, 3, m); results into
        ``res``. Returns the indices and joints of the points not converged at ``it1``."""
        q_out, conv, rp, rr, rr0, near = res
        qi = list(self.qi)
        CS = fac = ne0 = nw0 = None
        for it in range(it0, it1 + 1):
            # the last check needs the pose only; the axes follow where a step is taken
            T, Z, O, CS = self._frames(qT, it != it1, CS)
            p = T[:, 3]
            ep = pt - p
            # w = vee(Rt·Rᵀ − R·Rtᵀ) / 2 = Σ_k r_k × t_k / 2 over the columns: the world-frame
            # rotation that takes R to Rt (small)
            w = _cross(T[:, :3], Rt).sum(axis=1)
            w *= 0.5
            ne = np.sqrt(_dot(ep, ep))
            nw = np.sqrt(_dot(w, w))
            done = (ne < tol_mm) & (nw < tol_rad)
            rp[g] = ne
            rr[g] = nw
            conv[g] = done
            q_out[g] = qT.T
            if it == 0:
                rr0[g] = nw
            if it == it1 or done.all():
                keep = ~done
                return g[keep], qT[:, keep]
            # the second step reuses the first one's factors (chord) where the first step's
            # contraction promises convergence with them: the chord error is about e1 · (e1 / e0)
            chord = it == 1 and ((ne * ne < tol_mm * ne0) & (nw * nw < tol_rad * nw0) & ~fac[4]).mean() >= CHORD_SHARE
            if done.any():  # carry on with the points not yet converged only
                keep = ~done
                g, qT, pt, Rt = g[keep], qT[:, keep], pt[:, keep], Rt[:, :, keep]
                p, ep, w, ne, nw = p[:, keep], ep[:, keep], w[:, keep], ne[keep], nw[keep]
                CS = CS[0][:, keep], CS[1][:, keep]
                if Z is not None:
                    Z, O = Z[:, :, keep], O[:, :, keep]
                if chord:
                    fac = tuple(f[..., keep] for f in fac)
            if Z is None:
                _, Z, O, _ = self._frames(qT, True, CS)
            if not chord:
                fac = self._factor(Z, O)
            dq = self._step(fac, Z, O, p, ep, w, it)
            if it == 0:
                near[g] = fac[4]
                ne0, nw0 = ne, nw
            if self._perm:
                qT[qi] += dq
            else:
                for k in range(6):
                    qT[qi[k]] += dq[k]
            # the link angles move by coeff · dq (without compliance): turn their cos and sin
            # instead of evaluating them anew
            d = dq * self.coeff[:, None] if self._turnable else None
            CS = _turn(CS[0], CS[1], d) if d is not None and np.abs(d).max(initial=0.0) <= TURN_MAX else None
        return g[:0], qT[:, :0]


def _tcp_targets(target, toolT):
    """TCP target positions (3, m) and rotations (3, 3, m) of flange (or TCP) poses (m, 4, 4)."""
    blk = np.ascontiguousarray(target[:, :3, :].transpose(1, 2, 0))  # (3, 4, m)
    if toolT is not None:
        blk = np.matmul(toolT, blk)
    return blk[:, 3], blk[:, :3]


def _inv(det):
    return np.divide(1.0, det, out=np.zeros_like(det), where=np.abs(det) > 1e-300)


def _cross(a, b):
    """a × b over the first axis (3, ...), broadcasting the rest."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    t = np.empty(out.shape[1:])
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        np.multiply(a[j], b[k], out=out[i])
        np.multiply(a[k], b[j], out=t)
        out[i] -= t
    return out


def _turn(C, S, d):
    """cos and sin of the angles turned by ``d`` (|d| ≤ :data:`TURN_MAX`), from their cos ``C``
    and sin ``S``: the addition theorem with the Taylor series of cos d and sin d to d⁸ and d⁷
    (truncation below 3e-15 at |d| = 0.1)."""
    d2 = d * d
    cd = d2 * (1.0 / 40320.0)
    cd -= 1.0 / 720.0
    cd *= d2
    cd += 1.0 / 24.0
    cd *= d2
    cd -= 0.5
    cd *= d2
    cd += 1.0
    sd = d2 * (-1.0 / 5040.0)
    sd += 1.0 / 120.0
    sd *= d2
    sd -= 1.0 / 6.0
    sd *= d2
    sd += 1.0
    sd *= d
    Cn = C * cd
    Cn -= S * sd
    S = S * cd
    S += C * sd
    return Cn, S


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
