"""Analytic kinematics of 6-axis arms with an ortho-parallel base and a spherical wrist (OPW).

Brandstötter, Angerer, Hofbaur 2014, "An analytical solution of the inverse
kinematics problem of industrial serial manipulators with an ortho-parallel
basis and a spherical wrist". Seven lengths (mm) describe the arm:

* ``a1`` A2 axis offset from the A1 axis (forward), ``c1`` A2 height above the base,
* ``c2`` upper arm (A2 → A3), ``a2`` elbow offset (A4 axis below A3 when > 0),
* ``c3`` forearm (A3 → wrist centre along A4), ``c4`` wrist centre → flange,
* ``b`` lateral offset of the arm plane.

OPW angles θ relate to the controller's joint values q by ``θ = sign·q − offset``.
The OPW flange frame has Z out of the flange; the controller's flange frame is
``flange2base = opwflange2base · F`` with ``F = flange_rot`` (KUKA: ``Ry(−90°)``, so
that X is out of the flange; ABB: identity).

Inverse kinematics branch order (index into axis 1 of the ``(N, 8, 6)`` result)::

    index  shoulder (A1)        elbow             wrist (A5, OPW sign)
    0      front  θ1 = atan2    θ3 + ψ3 ≥ 0       θ5 ≥ 0
    1      front                θ3 + ψ3 ≤ 0       θ5 ≥ 0
    2      back   θ1 − π        θ3 + ψ3 ≥ 0       θ5 ≥ 0
    3      back                 θ3 + ψ3 ≤ 0       θ5 ≥ 0
    4..7   as 0..3 with the wrist flipped: θ4 ± π, −θ5, θ6 ± π

This is the order of the C++ opw_kinematics solver. "front": the wrist centre
lies on the +x side of the arm plane of that A1 value; "back": behind it.
ψ3 = atan2(a2, c3). NaN marks branches whose arm triangle cannot close.

Wrist singularity (|sin θ5| < :data:`WRIST_EPS`, A5 = 0 or ±180°): only θ4 ± θ6 is
defined. A4 is then set to the hint (``q_hint[:, 3]``, the previous value) or 0,
and A6 is computed from it so that the pose is met exactly; both wrist branches
are then equal. Shoulder singularity (wrist centre within :data:`SHOULDER_EPS`
of the A1 axis, b = 0): A1 = ``q_hint[:, 0]`` or 0.

All functions are vectorized over N poses; the per-pose Python version
:func:`ik_reference` uses the same formulas and serves as a test oracle and as
the baseline of ``bench/ik.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: |sin θ5| below which the wrist is singular and A4 takes the hint.
WRIST_EPS = 1e-12
#: |sin θ5| below which A6 is recomputed from the chosen A4 (exact θ4 ± θ6 split).
WRIST_NEAR_EPS = 1e-5
#: Wrist-centre distance (mm) from the A1 axis below which A1 takes the hint (b = 0).
SHOULDER_EPS = 1e-10
#: Cosines of the arm triangle up to 1 + REACH_TOL count as 1 (stretched or folded arm).
REACH_TOL = 1e-10

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class OPWParameters:
    """OPW lengths (mm), joint map and flange rotation of one arm.

    ``offsets`` (rad) and ``signs`` (±1) map controller values q to OPW angles:
    ``θ = sign·q − offset``. ``flange_rot`` (3, 3) is the controller flange frame
    expressed in the OPW flange frame (KUKA: Ry(−90°)).
    """

    a1: float
    a2: float
    b: float
    c1: float
    c2: float
    c3: float
    c4: float
    offsets: tuple[float, float, float, float, float, float]
    signs: tuple[int, int, int, int, int, int]
    flange_rot: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    @property
    def kappa(self) -> float:
        """k = √(a2² + c3²), the A3 → wrist centre distance (mm)."""
        return math.hypot(self.a2, self.c3)

    @property
    def psi3(self) -> float:
        """ψ3 = atan2(a2, c3) (rad); the arm is stretched at θ3 = −ψ3."""
        return math.atan2(self.a2, self.c3)

    @property
    def F(self) -> NDArray[np.float64]:
        return np.array(self.flange_rot, dtype=np.float64)


# ---------------------------------------------------------------------------
# forward kinematics


def theta_from_q(p: OPWParameters, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """OPW angles ``(N, 6)`` from controller values ``(N, 6)`` (rad)."""
    return q * np.asarray(p.signs, dtype=np.float64) - np.asarray(p.offsets)


def q_from_theta(p: OPWParameters, theta: NDArray[np.float64]) -> NDArray[np.float64]:
    """Controller values from OPW angles (inverse of :func:`theta_from_q`)."""
    return (theta + np.asarray(p.offsets)) * np.asarray(p.signs, dtype=np.float64)


def _arm_terms(p: OPWParameters, th: NDArray[np.float64]):
    s1, c1 = np.sin(th[:, 0]), np.cos(th[:, 0])
    s2, c2 = np.sin(th[:, 1]), np.cos(th[:, 1])
    t23 = th[:, 1] + th[:, 2]
    s23, c23 = np.sin(t23), np.cos(t23)
    return s1, c1, s2, c2, s23, c23


def wrist_centre_arm(p: OPWParameters, q: NDArray[np.float64]):
    """Wrist centre in the arm frame that turns with A1: ``(cx1, cz1)`` (N,) mm, z from the base."""
    th = theta_from_q(p, q)
    s2, c2 = np.sin(th[:, 1]), np.cos(th[:, 1])
    t23 = th[:, 1] + th[:, 2]
    s23, c23 = np.sin(t23), np.cos(t23)
    cx1 = p.a1 + p.c2 * s2 + p.c3 * s23 + p.a2 * c23
    cz1 = p.c1 + p.c2 * c2 + p.c3 * c23 - p.a2 * s23
    return cx1, cz1


def fk(
    p: OPWParameters, q: NDArray[np.float64], out: NDArray[np.float64] | None = None, chunk: int = 8192
) -> NDArray[np.float64]:
    """Controller flange poses ``(N, 4, 4)`` (mm) in the base frame from joints ``q`` (N, 6) rad.

    Elementwise closed form: ``R = Rz(θ1)·Ry(θ2+θ3)·Rz(θ4)·Ry(θ5)·Rz(θ6)·F``,
    wrist centre ``c`` from the arm plane, flange at ``c + c4·z``. Chunked; each
    chunk is computed on contiguous (·, n) rows and copied to ``out`` once.
    """
    q = np.asarray(q, dtype=np.float64)
    n = q.shape[0]
    T = np.empty((n, 4, 4)) if out is None else out
    sg = np.asarray(p.signs, dtype=np.float64)
    off = np.asarray(p.offsets)
    F = p.F
    for s in range(0, n, chunk):
        e = min(n, s + chunk)
        th = (q[s:e] * sg - off).T.copy()  # (6, m)
        th[2] += th[1]  # θ2 + θ3
        S = np.sin(th)
        C = np.cos(th)
        buf = np.empty((4, 4, e - s))
        _fk_rows(p, F, S, C, buf)
        T[s:e] = buf.transpose(2, 0, 1)
    return T


def _fk_rows(p: OPWParameters, F: NDArray[np.float64], S, C, buf) -> None:
    """Fill ``buf`` (4, 4, m) from sin/cos rows (6, m) of θ1, θ2, θ2+θ3, θ4, θ5, θ6."""
    s1, s2, s23, s4, s5, s6 = S
    c1, c2, c23, c4, c5, c6 = C
    # R_ce = Rz(θ4) Ry(θ5) Rz(θ6), columns e_j
    c5c6, c5s6 = c5 * c6, c5 * s6
    e = (
        (c4 * c5c6 - s4 * s6, -c4 * c5s6 - s4 * c6, c4 * s5),
        (s4 * c5c6 + c4 * s6, -s4 * c5s6 + c4 * c6, s4 * s5),
        (-s5 * c6, s5 * s6, c5),
    )
    R = np.empty((3, 3, S.shape[1]))
    for j in range(3):
        u = c23 * e[0][j] + s23 * e[2][j]
        R[0, j] = c1 * u - s1 * e[1][j]
        R[1, j] = s1 * u + c1 * e[1][j]
        R[2, j] = c23 * e[2][j] - s23 * e[0][j]
    cx1 = p.c2 * s2 + p.c3 * s23 + p.a2 * c23 + p.a1
    cz1 = p.c2 * c2 + p.c3 * c23 - p.a2 * s23 + p.c1
    buf[0, 3] = cx1 * c1 - p.b * s1 + p.c4 * R[0, 2]
    buf[1, 3] = cx1 * s1 + p.b * c1 + p.c4 * R[1, 2]
    buf[2, 3] = cz1 + p.c4 * R[2, 2]
    for j in range(3):
        nz = [(k, F[k, j]) for k in range(3) if F[k, j] != 0.0]
        if len(nz) == 1 and nz[0][1] == 1.0:
            buf[:3, j] = R[:, nz[0][0]]
        elif len(nz) == 1 and nz[0][1] == -1.0:
            np.negative(R[:, nz[0][0]], out=buf[:3, j])
        else:
            buf[:3, j] = sum(f * R[:, k] for k, f in nz) if nz else 0.0
    buf[3, :3] = 0.0
    buf[3, 3] = 1.0


# ---------------------------------------------------------------------------
# joint value normalisation


def _principal(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Equivalent angle in [−π, π] (in place)."""
    x -= TWO_PI * np.rint(x * (1.0 / TWO_PI))
    return x


def wrap_needed(lo: float, hi: float) -> bool:
    """Whether a joint's limits reach outside (−π, π), so that a principal value may need ±2π."""
    return lo <= -math.pi + 1e-12 or hi >= math.pi - 1e-12


def wrap_into(x: NDArray[np.float64], lo: float, hi: float) -> NDArray[np.float64]:
    """Bring principal values inside ``[lo, hi]`` by ±2π where that helps (in place).

    A value already inside stays; one above ``hi`` moves down by 2π if that lands
    inside, one below ``lo`` moves up by 2π if that lands inside; otherwise it is
    left as is (and the configurator reports the limit). NaN stays NaN.
    """
    # x > hi and x − 2π ≥ lo  ⇔  x ≥ max(lo + 2π, next(hi))
    down = max(lo + TWO_PI, float(np.nextafter(hi, np.inf)))
    up = min(hi - TWO_PI, float(np.nextafter(lo, -np.inf)))
    if down <= math.pi + 1e-9:
        np.subtract(x, TWO_PI, out=x, where=x >= down)
    if up >= -math.pi - 1e-9:
        np.add(x, TWO_PI, out=x, where=x <= up)
    return x


# ---------------------------------------------------------------------------
# inverse kinematics


def _rot_opw(p: OPWParameters, T: NDArray[np.float64]):
    """Rows (N,) of the flange pose in OPW form: ``(r, pos)`` with ``r[i][k]`` the entries
    of ``R_ctrl · Fᵀ`` and ``pos`` the three coordinates; one transposing copy of ``T``."""
    n = T.shape[0]
    Tt = np.empty((12, n))
    Tt[...] = T.reshape(n, 16)[:, :12].T
    F = p.F
    perm = np.all((np.abs(F) == 1.0).sum(axis=1) == 1) and np.all((F != 0).sum(axis=0) == 1)
    rows = [[Tt[4 * i + j] for j in range(4)] for i in range(3)]
    pos = [rows[i][3] for i in range(3)]
    r: list[list[NDArray[np.float64]]] = [[None] * 3 for _ in range(3)]  # type: ignore[list-item]
    if perm:
        for k in range(3):
            j = int(np.flatnonzero(F[k])[0])
            if F[k, j] < 0:
                for i in range(3):
                    np.negative(rows[i][j], out=rows[i][j])
            for i in range(3):
                r[i][k] = rows[i][j]
    else:
        for k in range(3):
            for i in range(3):
                r[i][k] = sum(F[k, j] * rows[i][j] for j in range(3))
    return r, pos


def _arm_plane(p: OPWParameters, X, Z, th2, th3, s23, c23) -> None:
    """Solve the arm triangle for wrist centres at (X, Z) (k, N) relative to the A2 axis,
    each in its arm plane; fills the two elbow branches (elbow +, elbow −) of θ2, θ3
    and sin/cos(θ2+θ3), each (k, 2, N). Unreachable points give NaN.

    θ3 comes from the elbow cosine; θ2 is then computed from that θ3 so that the arm
    meets the wrist-centre direction exactly (rounding in the elbow angle only moves
    the wrist centre to second order near the stretched arm).
    """
    c2l, a2, c3 = p.c2, p.a2, p.c3
    kap2 = a2 * a2 + c3 * c3
    kap = math.sqrt(kap2)
    psi = math.atan2(a2, c3)
    d2 = X * X
    d2 += Z * Z
    cB = d2 - (c2l * c2l + kap2)
    cB *= 1.0 / (2.0 * c2l * kap)
    bad = np.abs(cB) > 1.0 + REACH_TOL
    np.clip(cB, -1.0, 1.0, out=cB)
    np.copyto(cB, np.nan, where=bad)  # NaN propagates to every angle of the branch
    t11 = np.arccos(cB)
    sB = cB * cB
    np.subtract(1.0, sB, out=sB)
    np.sqrt(sB, out=sB)
    wx = kap * sB
    wz = kap * cB
    wz += c2l
    delta = np.arctan2(wx, wz)
    tdir = np.arctan2(X, Z)
    np.subtract(tdir, delta, out=th2[:, 0])
    np.add(tdir, delta, out=th2[:, 1])
    np.subtract(t11, psi, out=th3[:, 0])
    np.negative(t11, out=th3[:, 1])
    th3[:, 1] -= psi
    # φ = θ2 + θ3 + ψ = tdir ± μ with μ = t11 − δ
    inv_w = wx * wx
    inv_w += wz * wz
    np.sqrt(inv_w, out=inv_w)
    np.divide(1.0, inv_w, out=inv_w)
    wx *= inv_w  # sin δ
    wz *= inv_w  # cos δ
    cmu = cB * wz
    cmu += sB * wx
    smu = sB * wz
    smu -= cB * wx
    np.sqrt(d2, out=d2)
    np.divide(1.0, d2, out=d2)
    sdir = X * d2
    cdir = Z * d2
    a_ = sdir * cmu
    b_ = cdir * smu
    c_ = cdir * cmu
    d_ = sdir * smu
    cps, sps = c3 / kap, a2 / kap
    for i, (sphi, cphi) in enumerate(((a_ + b_, c_ - d_), (a_ - b_, c_ + d_))):
        np.multiply(sphi, cps, out=s23[:, i])
        s23[:, i] -= cphi * sps
        np.multiply(cphi, cps, out=c23[:, i])
        c23[:, i] += sphi * sps


def _ik_chunk(
    p: OPWParameters,
    T: NDArray[np.float64],
    hint: NDArray[np.float64] | None,
    wrap: tuple[tuple[float, float] | None, ...],
    out: NDArray[np.float64],
) -> None:
    """IK of one chunk: ``T`` (n, 4, 4) → ``out`` (n, 8, 6).

    ``wrap[j]``: the limits (lo, hi) of joint j when principal values may need ±2π, else None.
    Every array op works on all 4 arm branches (or all 8 branches) at once, to keep
    the number of numpy calls per chunk low.
    """
    n = T.shape[0]
    a1, b, c1l, c4l = p.a1, p.b, p.c1, p.c4
    sg, off = p.signs, p.offsets
    r, pos = _rot_opw(p, T)
    r00, r01, r02 = r[0]
    r10, r11, r12 = r[1]
    r20, r21, r22 = r[2]
    # wrist centre and A1
    cx = pos[0] - c4l * r02
    cy = pos[1] - c4l * r12
    cz = pos[2] - c4l * r22
    rho2 = cx * cx
    rho2 += cy * cy
    th1 = np.empty((2, n))  # front, back
    np.arctan2(cy, cx, out=th1[0])
    hint_used = False
    if b == 0.0:
        rho = np.sqrt(rho2)
        on_axis = rho < SHOULDER_EPS
        hint_used = bool(on_axis.any())
        if hint_used:  # wrist centre on the A1 axis: A1 from the hint
            rho = np.maximum(rho, SHOULDER_EPS)
            th_h = np.zeros(n) if hint is None else hint[:, 0] * sg[0] - off[0]
            np.copyto(th1[0], th_h, where=on_axis)
        cos1 = cx / rho
        sin1 = cy / rho
        if hint_used:
            np.copyto(cos1, np.cos(th1[0]), where=on_axis)
            np.copyto(sin1, np.sin(th1[0]), where=on_axis)
            np.copyto(rho, cx * cos1 + cy * sin1, where=on_axis)
        nx1 = rho - a1
        np.subtract(th1[0], np.copysign(math.pi, th1[0]), out=th1[1])
        cos1b, sin1b = -cos1, -sin1
    else:
        with np.errstate(invalid="ignore"):
            nx1 = np.sqrt(rho2 - b * b) - a1
        t2 = np.arctan2(b, nx1 + a1)
        np.add(th1[0], t2 - math.pi, out=th1[1])
        th1[0] -= t2
        cos1, sin1 = np.cos(th1[0]), np.sin(th1[0])
        cos1b, sin1b = np.cos(th1[1]), np.sin(th1[1])
    # arm planes: front (wrist centre at +nx1) and back (at −(nx1 + 2·a1))
    X = np.empty((2, n))
    X[0] = nx1
    np.add(nx1, 2.0 * a1, out=X[1])
    np.negative(X[1], out=X[1])
    Z = cz - c1l
    th2 = np.empty((2, 2, n))
    th3 = np.empty((2, 2, n))
    s23 = np.empty((2, 2, n))
    c23 = np.empty((2, 2, n))
    _arm_plane(p, X, Z, th2, th3, s23, c23)
    if b != 0.0:
        badb = rho2 < b * b
        if badb.any():
            th2[..., badb] = np.nan
            th3[..., badb] = np.nan
            s23[..., badb] = np.nan
    th2 = th2.reshape(4, n)
    th3 = th3.reshape(4, n)
    s23 = s23.reshape(4, n)
    c23 = c23.reshape(4, n)
    # wrist: R_ce = Ry(−θ23)·M, M = Rz(−θ1)·R; needed: M row 0, M[1, 2], R row 2
    M = np.empty((4, 4, n))  # component (m0x, m0y, m0z, m1z), branch, pose
    for k, (c_, s_) in enumerate(((cos1, sin1), (cos1b, sin1b))):
        sl = slice(2 * k, 2 * k + 2)
        np.multiply(c_, r00, out=M[0, 2 * k])
        M[0, 2 * k] += s_ * r10
        np.multiply(c_, r01, out=M[1, 2 * k])
        M[1, 2 * k] += s_ * r11
        np.multiply(c_, r02, out=M[2, 2 * k])
        M[2, 2 * k] += s_ * r12
        np.multiply(c_, r12, out=M[3, 2 * k])
        M[3, 2 * k] -= s_ * r02
        M[:, 2 * k + 1] = M[:, 2 * k]
        del sl
    mx, my, mz, m1 = M
    buf = np.empty((8, 6, n))  # branch, joint, pose; copied to out once at the end
    th4 = buf[:, 3, :].reshape(2, 4, n)
    th5 = buf[:, 4, :].reshape(2, 4, n)
    th6 = buf[:, 5, :].reshape(2, 4, n)
    e02 = c23 * mz
    e02 -= s23 * r22
    e22 = s23 * mz
    e22 += c23 * r22
    e20 = s23 * mx
    e20 += c23 * r20
    np.negative(e20, out=e20)
    e21 = s23 * my
    e21 += c23 * r21
    np.arctan2(m1, e02, out=th4[0])
    sn5 = e02 * e02
    sn5 += m1 * m1
    np.sqrt(sn5, out=sn5)
    np.arctan2(sn5, e22, out=th5[0])
    np.arctan2(e21, e20, out=th6[0])
    # near the wrist singularity: θ4 from the hint (exactly singular) and θ6 consistent with θ4
    near = sn5 < WRIST_NEAR_EPS
    any_near = bool(near.any())
    exact = sn5 < WRIST_EPS if any_near else None
    if any_near:
        _fix_wrist(p, near, exact, hint, th4[0], th5[0], th6[0], s23, c23, M, r)
    # the flipped wrist
    np.subtract(th4[0], np.copysign(math.pi, th4[0]), out=th4[1])
    np.negative(th5[0], out=th5[1])
    np.subtract(th6[0], np.copysign(math.pi, th6[0]), out=th6[1])
    if any_near and exact.any():  # both wrist branches equal at the singularity
        np.copyto(th4[1], th4[0], where=exact)
        np.copyto(th5[1], th5[0], where=exact)
        np.copyto(th6[1], th6[0], where=exact)
    # controller values q = sign·(θ + offset), principal values, then inside the limits
    q1 = th1
    if off[0] != 0.0:
        q1 += off[0]
    if sg[0] != 1:
        q1 *= sg[0]
    if off[0] != 0.0 or hint_used:
        _principal(q1)
    if wrap[0] is not None:
        wrap_into(q1, *wrap[0])
    for j, th in ((1, th2), (2, th3)):
        dst = buf[0:4, j, :]
        np.add(th, off[j], out=dst)
        if sg[j] != 1:
            dst *= sg[j]
        _principal(dst)
        if wrap[j] is not None:
            wrap_into(dst, *wrap[j])
        buf[4:8, j, :] = dst
    # A1 per branch, NaN where the branch is unreachable
    a1v = buf[0:4, 0, :].reshape(2, 2, n)
    np.multiply(th3.reshape(2, 2, n), 0.0, out=a1v)
    a1v += q1[:, None, :]
    buf[4:8, 0, :] = buf[0:4, 0, :]
    for j in (3, 4, 5):
        v = buf[:, j, :]
        if off[j] != 0.0:
            v += off[j]
        if sg[j] != 1:
            np.multiply(v, sg[j], out=v)
        if off[j] != 0.0:
            _principal(v)
        if wrap[j] is not None:
            wrap_into(v, *wrap[j])
    out[...] = buf.transpose(2, 0, 1)


def _fix_wrist(p, near, exact, hint, th4, th5, th6, s23, c23, M, r) -> None:
    """θ4 (the hint at the exact singularity) and θ6 consistent with it, for rows in ``near`` (4, n)."""
    r20, r21, r22 = r[2]
    bi, rows = np.nonzero(near)
    mx, my, mz = M[0][bi, rows], M[1][bi, rows], M[2][bi, rows]
    s, c = s23[bi, rows], c23[bi, rows]
    # column 0 of R_ce = Ry(−θ23)·M; row 1 of M is M2 × M0 (rows of a rotation)
    e00 = c * mx - s * r20[rows]
    e20 = s * mx + c * r20[rows]
    e10 = r21[rows] * mz - r22[rows] * my
    t4 = th4[bi, rows]
    ex = exact[bi, rows]
    if ex.any():
        h = np.zeros(rows.size) if hint is None else hint[rows, 3] * p.signs[3] - p.offsets[3]
        t4 = np.where(ex, h, t4)
        th4[bi, rows] = t4
    t5 = th5[bi, rows]
    ct4, st4 = np.cos(t4), np.sin(t4)
    ct5, st5 = np.cos(t5), np.sin(t5)
    th6[bi, rows] = np.arctan2(ct4 * e10 - st4 * e00, ct5 * (ct4 * e00 + st4 * e10) - st5 * e20)


def ik(
    p: OPWParameters,
    T: NDArray[np.float64],
    q_hint: NDArray[np.float64] | None = None,
    limits: NDArray[np.float64] | None = None,
    chunk: int = 2048,
    out: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """All 8 IK solutions ``(N, 8, 6)`` (rad, controller convention) of flange poses ``T`` (N, 4, 4), mm.

    ``q_hint`` (N, 6): previous joints, used only at singularities (A4 at the wrist,
    A1 at the shoulder). ``limits`` (6, 2) rad: principal values are brought inside
    by ±2π where possible; solutions outside the limits are still returned.
    Branch order: see the module docstring. NaN rows: unreachable branches.
    ``out`` (N, 8, 6): optional preallocated result. ``chunk``: poses per inner
    block (the work arrays of one block stay in the L2 cache).
    """
    n = T.shape[0]
    if out is None:
        out = np.empty((n, 8, 6))
    wrap: list[tuple[float, float] | None] = [None] * 6
    if limits is not None:
        for j in range(6):
            lo, hi = float(limits[j][0]), float(limits[j][1])
            if wrap_needed(lo, hi) and not (lo <= -math.pi and hi >= math.pi):
                wrap[j] = (lo, hi)
    with np.errstate(invalid="ignore", divide="ignore"):
        for s in range(0, n, chunk):
            e = min(n, s + chunk)
            _ik_chunk(p, T[s:e], None if q_hint is None else q_hint[s:e], tuple(wrap), out[s:e])
    return out


# ---------------------------------------------------------------------------
# per-pose reference (same formulas, plain Python)


def ik_reference(
    p: OPWParameters,
    T: NDArray[np.float64],
    q_hint: ArrayLike | None = None,
    limits: NDArray[np.float64] | None = None,
) -> list[list[float]]:
    """IK of a single pose ``T`` (4, 4) with the same formulas as :func:`ik`, in plain Python.

    Returns 8 lists of 6 floats (NaN for unreachable branches), same order.
    Used as an independent-code oracle in tests and as the per-pose baseline of the benchmark.
    """
    F = p.F
    R = [[sum(float(T[i][j]) * F[k][j] for j in range(3)) for k in range(3)] for i in range(3)]
    a1, a2, b, c1l, c2l, c3, c4l = p.a1, p.a2, p.b, p.c1, p.c2, p.c3, p.c4
    sg, off = p.signs, p.offsets
    hint = None if q_hint is None else [float(v) for v in q_hint]
    cx = float(T[0][3]) - c4l * R[0][2]
    cy = float(T[1][3]) - c4l * R[1][2]
    cz = float(T[2][3]) - c4l * R[2][2]
    rho = math.hypot(cx, cy)
    if b == 0.0 and rho < SHOULDER_EPS:
        th1 = 0.0 if hint is None else hint[0] * sg[0] - off[0]
        xf = cx * math.cos(th1) + cy * math.sin(th1)
        nx1 = xf - a1
        t2 = 0.0
        tmp1 = th1
    else:
        if rho * rho < b * b:
            return [[math.nan] * 6 for _ in range(8)]
        nx1 = math.sqrt(rho * rho - b * b) - a1
        tmp1 = math.atan2(cy, cx)
        t2 = math.atan2(b, nx1 + a1)
    th1_i = tmp1 - t2
    th1_ii = tmp1 + t2 - math.pi
    tmp3 = cz - c1l
    tmp4 = nx1 + 2 * a1
    kap2 = a2 * a2 + c3 * c3
    kap = math.sqrt(kap2)
    psi = math.atan2(a2, c3)

    def acos_clip(x: float) -> float:
        if abs(x) > 1.0 + REACH_TOL or math.isnan(x):
            return math.nan
        return math.acos(max(-1.0, min(1.0, x)))

    def arm(X: float, Z: float):
        cB = (X * X + Z * Z - c2l * c2l - kap2) / (2 * c2l * kap)
        t11 = acos_clip(cB)
        if math.isnan(t11):
            return None
        cB = max(-1.0, min(1.0, cB))
        delta = math.atan2(kap * math.sqrt(1.0 - cB * cB), c2l + kap * cB)
        tdir = math.atan2(X, Z)
        return (tdir - delta, t11 - psi), (tdir + delta, -t11 - psi)

    arms = []
    for th1, X in ((th1_i, nx1), (th1_ii, -tmp4)):
        res = arm(X, tmp3)
        if res is None:
            arms += [(th1, math.nan, math.nan), (th1, math.nan, math.nan)]
        else:
            arms += [(th1, res[0][0], res[0][1]), (th1, res[1][0], res[1][1])]
    sols: list[list[float]] = []
    wrists = []
    for th1, th2, th3 in arms:
        if math.isnan(th3):
            wrists.append(None)
            continue
        s_1, c_1 = math.sin(th1), math.cos(th1)
        s_23, c_23 = math.sin(th2 + th3), math.cos(th2 + th3)
        # R_ce = Ry(−θ23) Rz(−θ1) R
        M = [[c_1 * R[0][j] + s_1 * R[1][j] for j in range(3)], [c_1 * R[1][j] - s_1 * R[0][j] for j in range(3)], R[2]]
        E = [[c_23 * M[0][j] - s_23 * M[2][j] for j in range(3)], M[1], [s_23 * M[0][j] + c_23 * M[2][j] for j in range(3)]]
        th4 = math.atan2(E[1][2], E[0][2])
        sn5 = math.sqrt(E[0][2] ** 2 + E[1][2] ** 2)
        th5 = math.atan2(sn5, E[2][2])
        th6 = math.atan2(E[2][1], -E[2][0])
        if abs(math.sin(th5)) < WRIST_NEAR_EPS:
            if abs(math.sin(th5)) < WRIST_EPS:
                th4 = 0.0 if hint is None else hint[3] * sg[3] - off[3]
            ct4, st4, ct5, st5 = math.cos(th4), math.sin(th4), math.cos(th5), math.sin(th5)
            th6 = math.atan2(ct4 * E[1][0] - st4 * E[0][0], ct5 * (ct4 * E[0][0] + st4 * E[1][0]) - st5 * E[2][0])
        wrists.append((th1, th2, th3, th4, th5, th6, abs(math.sin(th5)) < WRIST_EPS))
    for flip in (False, True):
        for w in wrists:
            if w is None:
                sols.append([math.nan] * 6)
                continue
            th1, th2, th3, th4, th5, th6, exact = w
            if flip and not exact:
                th4 = th4 - math.copysign(math.pi, th4)
                th5 = -th5
                th6 = th6 - math.copysign(math.pi, th6)
            th = (th1, th2, th3, th4, th5, th6)
            q = []
            for j in range(6):
                v = (th[j] + off[j]) * sg[j]
                if j in (0, 1, 2) or off[j] != 0.0:
                    v -= TWO_PI * round(v / TWO_PI)
                if limits is not None and wrap_needed(float(limits[j][0]), float(limits[j][1])):
                    lo, hi = float(limits[j][0]), float(limits[j][1])
                    if v > hi and lo <= v - TWO_PI <= hi:
                        v -= TWO_PI
                    elif v < lo <= v + TWO_PI <= hi:
                        v += TWO_PI
                q.append(v)
            sols.append(q)
    return sols


# ---------------------------------------------------------------------------
# Jacobian and singularity measures


def jacobian(
    p: OPWParameters, q: NDArray[np.float64], tcp: NDArray[np.float64] | None = None, chunk: int = 8192
) -> NDArray[np.float64]:
    """Geometric Jacobian ``(N, 6, 6)`` in the base frame, rows (v mm/rad; ω rad/rad).

    Columns are derivatives with respect to the controller values (OPW signs
    included). ``tcp`` (4, 4): tool2flange transform (mm) in the controller flange
    frame; the linear rows are then those of the TCP origin. Elementwise closed form:
    joint axes z_i and points o_i from the arm angles, columns z_i × (p − o_i), z_i.
    """
    q = np.asarray(q, dtype=np.float64)
    n = q.shape[0]
    J = np.empty((n, 6, 6))
    sg = np.asarray(p.signs, dtype=np.float64)
    off = np.asarray(p.offsets)
    t_tool = None if tcp is None else np.asarray(tcp, dtype=np.float64)[:3, 3]
    F = p.F
    for s in range(0, n, chunk):
        e = min(n, s + chunk)
        m = e - s
        th = (q[s:e] * sg - off).T.copy()
        th[2] += th[1]
        S = np.sin(th)
        C = np.cos(th)
        s1, s2, s23, s4, s5, _ = S
        c1, c2, c23, c4, c5, _ = C
        # joint axes in the base frame
        z4 = (c1 * s23, s1 * s23, c23)
        w5x = -s4 * c23
        z5 = (c1 * w5x - s1 * c4, s1 * w5x + c1 * c4, s4 * s23)
        a_ = c4 * s5
        w6x = c23 * a_ + s23 * c5
        w6y = s4 * s5
        z6 = (c1 * w6x - s1 * w6y, s1 * w6x + c1 * w6y, c23 * c5 - s23 * a_)
        # points: shoulder, elbow, wrist centre, TCP
        ex = p.c2 * s2 + p.a1
        ez = p.c2 * c2 + p.c1
        cx1 = ex + p.c3 * s23 + p.a2 * c23
        cz1 = ez + p.c3 * c23 - p.a2 * s23
        wc = (cx1 * c1 - p.b * s1, cx1 * s1 + p.b * c1, cz1)
        pt = [wc[i] + p.c4 * z6[i] for i in range(3)]
        if t_tool is not None:
            buf = np.empty((4, 4, m))
            _fk_rows(p, F, S, C, buf)
            for i in range(3):
                pt[i] = buf[i, 3] + buf[i, 0] * t_tool[0] + buf[i, 1] * t_tool[1] + buf[i, 2] * t_tool[2]
        out = np.empty((6, 6, m))
        # A1: z = (0, 0, 1) through the origin
        out[0, 0] = -pt[1]
        out[1, 0] = pt[0]
        out[2, 0] = 0.0
        out[3:5, 0] = 0.0
        out[5, 0] = 1.0
        # A2, A3: z = (−s1, c1, 0) through the shoulder and the elbow
        for j, (ox, oy, oz) in ((1, (p.a1 * c1 - p.b * s1, p.a1 * s1 + p.b * c1, p.c1)),
                                (2, (ex * c1 - p.b * s1, ex * s1 + p.b * c1, ez))):
            dx, dy, dz = pt[0] - ox, pt[1] - oy, pt[2] - oz
            out[0, j] = c1 * dz
            out[1, j] = s1 * dz
            out[2, j] = -s1 * dy - c1 * dx
            out[3, j] = -s1
            out[4, j] = c1
            out[5, j] = 0.0
        d = [pt[i] - wc[i] for i in range(3)]
        for j, z in ((3, z4), (4, z5), (5, z6)):
            out[0, j] = z[1] * d[2] - z[2] * d[1]
            out[1, j] = z[2] * d[0] - z[0] * d[2]
            out[2, j] = z[0] * d[1] - z[1] * d[0]
            out[3, j] = z[0]
            out[4, j] = z[1]
            out[5, j] = z[2]
        out *= sg[None, :, None]
        J[s:e] = out.transpose(2, 0, 1)
    return J


def singularity(p: OPWParameters, q: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """Per-point singularity measures ``(N,)`` for an OPW arm.

    * ``wrist``: |sin θ5| (0 at A5 = 0 or ±180°),
    * ``shoulder_mm``: wrist-centre distance from the A1 axis (mm),
    * ``elbow``: |sin(θ3 + ψ3)| (0 with the arm stretched or folded),
    * ``manipulability``: Yoshikawa √det(J Jᵀ) of the Jacobian whose linear rows are
      divided by the length L = c2 + k (dimensionless); for a 6×6 J this is
      |det J| / L³ = c2·k·|sin(θ3+ψ3)|·|r_wc|·|sin θ5| / L³ (b = 0).
    """
    th = theta_from_q(p, q)
    s2 = np.sin(th[:, 1])
    t23 = th[:, 1] + th[:, 2]
    s23, c23 = np.sin(t23), np.cos(t23)
    cx1 = p.a1 + p.c2 * s2 + p.c3 * s23 + p.a2 * c23
    shoulder = np.sqrt(cx1 * cx1 + p.b * p.b)
    wrist = np.abs(np.sin(th[:, 4]))
    elbow = np.abs(np.sin(th[:, 2] + p.psi3))
    k = p.kappa
    L = p.c2 + k
    if p.b == 0.0:
        manip = p.c2 * k * elbow * np.abs(cx1) * wrist / L**3
    else:
        J = jacobian(p, q)
        J[:, :3, :] /= L
        manip = np.abs(np.linalg.det(J))
    return {"wrist": wrist, "shoulder_mm": shoulder, "elbow": elbow, "manipulability": manip}
