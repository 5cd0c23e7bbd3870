"""toppra behind a status: the time-optimal path profile of one CP run, never None.

Constraints at the gridpoints (all vectorized here, toppra only runs its passes):

- joint velocity and the programmed TCP speed, both first order, as one bound on x = ṡ²:
  x ≤ min_j (v_j / |q′_j(s)|)² and x ≤ (v_cp / ‖p′(s)‖)², p′ = J_v(q) q′ the TCP's
  derivative along the path (toppra has no TCP-speed constraint of its own). Each
  gridpoint gets the least bound over its two intervals, sampled inside them: x is linear
  in s between gridpoints, so the profile then holds the bound between them too;
- joint acceleration, the form of toppra's ``JointAccelerationConstraint`` with the
  Interpolation discretization (enforced at both ends of every interval), with a
  planning margin for what happens between gridpoints.

The path parameter is s ∈ [0, 1] (the spline's, normalised); toppra (TOPPRA, seidel
solver) is handed σ = s·T, T an estimate of the run's duration, so that dσ/dt ≈ 1 and
x = σ̇² ≈ 1 whatever the run's length: toppra's constants are absolute (1e-8 tolerances, x
capped near 1e4 in places, 1e8 for "no bound"). Measured on s ∈ [0, 1] directly the cycle
times agree within 0.01 % for runs from 10 ms to 30 min, so this is a safety margin, not a
fix for a failure seen here. The profile is then read as ParametrizeConstAccel does
(constant s̈ on every interval), but evaluated by :mod:`postproc.timing.trajectory`.

toppra is imported only in :func:`_toppra`, on the first call of :func:`solve` or
:func:`solve_many`, and without matplotlib (``toppra.algorithm`` imports pyplot for its
plots: :func:`_import_toppra`).
"""

from __future__ import annotations

import functools
import importlib
import logging
import sys
import types
from dataclasses import dataclass

import numpy as np

from postproc.timing.path import JointSpline

_BIG = 1e30


@dataclass(frozen=True, eq=False)
class Bounds:
    """Constraint data at gridpoints ``s`` (K,): ``q1``, ``q2`` (K, n) path derivatives,
    ``p1`` (K,) ‖dp/ds‖ mm, bounds on x = ṡ²: ``x_vel`` (joint velocity), ``x_tcp`` (programmed
    TCP speed), ``x_acc`` (joint acceleration with s̈ chosen freely: the largest steady x);
    ``spread`` (K−1,) max / min of the first-order bound over each interval's samples (≥ 1):
    how much the envelope costs there."""

    s: np.ndarray
    q1: np.ndarray
    q2: np.ndarray
    p1: np.ndarray
    x_vel: np.ndarray
    x_tcp: np.ndarray
    x_acc: np.ndarray
    spread: np.ndarray
    lo: float = float("nan")  # least first-order bound over all samples of the run (bounds_many)
    hi: float = float("nan")  # largest

    @property
    def x_first(self) -> np.ndarray:
        return np.minimum(self.x_vel, self.x_tcp)

    @property
    def x_joint(self) -> np.ndarray:
        """The largest x the joint limits allow (the maximum velocity curve without the TCP cap)."""
        return np.minimum(self.x_vel, self.x_acc)


def acceleration_mvc(q1: np.ndarray, q2: np.ndarray, amax: np.ndarray) -> np.ndarray:
    """Largest x (K,) for which some s̈ satisfies |q′_j s̈ + q″_j x| ≤ a_j for every joint.

    For every pair (j, k) the two intervals of s̈ intersect iff
    x ≤ (a_j|q′_k| + a_k|q′_j|) / |q′_j q″_k − q′_k q″_j|; a joint with q′_j = 0 needs x ≤ a_j / |q″_j|."""
    K, n = q1.shape
    x = np.full(K, _BIG)
    a1 = np.abs(q1)
    for j in range(n):
        for k in range(j + 1, n):
            num = amax[j] * a1[:, k] + amax[k] * a1[:, j]
            den = np.abs(q1[:, j] * q2[:, k] - q1[:, k] * q2[:, j])
            with np.errstate(divide="ignore", invalid="ignore"):
                x = np.minimum(x, np.where(den > 0, num / np.where(den > 0, den, 1.0), _BIG))
    tiny = a1.max(axis=1, keepdims=True) * 1e-12 + 1e-300
    still = a1 <= tiny  # joints that do not move along the path here
    with np.errstate(divide="ignore"):
        single = np.where(still & (np.abs(q2) > 0), amax / np.where(np.abs(q2) > 0, np.abs(q2), 1.0), _BIG)
    return np.minimum(x, single.min(axis=1))


def bounds(robot, spline: JointSpline, s: np.ndarray, tool_t: np.ndarray, vmax, amax, cap_fn, interior: int = 3) -> Bounds:
    """Constraint data at gridpoints ``s``; ``cap_fn(s)`` the TCP speed cap (mm/s) at parameter values.

    The first-order bounds at gridpoint k are the least over [s_k−1, s_k+1] sampled at
    ``interior`` points inside each interval: x is linear in s between gridpoints (constant
    s̈), so a profile under them stays under the bounds at those points too, where the
    TCP's ‖p′(s)‖ bulges between the spline's knots."""
    from postproc.timing.path import tool_transform

    K = s.size
    f = np.arange(1, interior + 1) / (interior + 1)
    s_in = (s[:-1, None] + f[None, :] * np.diff(s)[:, None]).ravel()  # ((K−1)·interior,)
    s_all = np.r_[s, s_in]
    q = spline(s_all)
    q1_all = spline(s_all, 1)
    J = robot.jacobian(q, tool_transform(tool_t))
    p1_all = np.linalg.norm(np.einsum("kij,kj->ki", J[:, :3, :], q1_all), axis=1)
    aq = np.abs(q1_all)
    with np.errstate(divide="ignore"):
        xv_all = np.where(aq > 0, (vmax / np.where(aq > 0, aq, 1.0)) ** 2, _BIG).min(axis=1)
        xt_all = np.where(p1_all > 0, (cap_fn(s_all) / np.where(p1_all > 0, p1_all, 1.0)) ** 2, _BIG)

    def envelope(x_all):
        x = x_all[:K].copy()
        if interior and K > 1:
            mid = x_all[K:].reshape(K - 1, interior).min(axis=1)  # per interval
            x[:-1] = np.minimum(x[:-1], mid)
            x[1:] = np.minimum(x[1:], mid)
        return np.minimum(x, _BIG)

    q1 = q1_all[:K]
    q2 = spline(s, 2)
    xa = acceleration_mvc(q1, q2, amax)
    xf = np.minimum(xv_all, xt_all)
    if interior and K > 1:
        inner = xf[K:].reshape(K - 1, interior)
        lo = np.minimum(np.minimum(xf[: K - 1], xf[1:K]), inner.min(axis=1))
        hi = np.maximum(np.maximum(xf[: K - 1], xf[1:K]), inner.max(axis=1))
    else:
        lo = np.minimum(xf[: K - 1], xf[1:K])
        hi = np.maximum(xf[: K - 1], xf[1:K])
    spread = np.sqrt(np.maximum(hi, 1e-300) / np.maximum(lo, 1e-300))
    return Bounds(s, q1, q2, p1_all[:K], envelope(xv_all), envelope(xt_all), xa, spread)


def bounds_many(robot, items, tool_t: np.ndarray, vmax, amax, interior: int = 3) -> list[Bounds]:
    """:func:`bounds` of many runs with one tool in one vectorized pass (the Jacobian in blocks:
    :func:`_sample_bounds`).

    The splines may carry columns beyond the robot's joints (external axes moving with the
    path): their velocity and acceleration bounds ``vmax``, ``amax`` (n + e,) apply to them
    like a joint's; the Jacobian (TCP speed) takes the joints only.

    ``items``: (spline, gridpoints s, knots, knot_cap) per run, the cap of knot interval k
    being ``knot_cap[k]`` (mm/s; the least of the two intervals at a knot, as ``_Run.cap_at``).
    Returns the per-run :class:`Bounds`; each also gets ``lo``/``hi``, the least and largest
    first-order bound over the run's samples (see :func:`constant_profile`)."""
    R = len(items)
    if R == 0:
        return []
    G = np.array([it[1].size for it in items])
    gst = np.r_[0, np.cumsum(G)]
    rid_g = np.repeat(np.arange(R), G)
    s = np.concatenate([it[1] for it in items])
    Kn = np.array([it[0].s_knots.size for it in items])
    kst = np.r_[0, np.cumsum(Kn)]
    key_k = np.concatenate([it[0].s_knots + 2.0 * r for r, it in enumerate(items)])
    C = np.concatenate([it[0].c for it in items], axis=1)
    caps = [it[3] for it in items]
    capc = np.concatenate([c if c.size else np.full(1, np.inf) for c in caps])
    cst = np.r_[0, np.cumsum([max(c.size, 1) for c in caps])]
    # interior samples of every interval inside a run
    inner = np.ones(s.size - 1, bool)
    inner[gst[1:-1] - 1] = False
    iv = np.flatnonzero(inner)
    f = np.arange(1, interior + 1) / (interior + 1)
    s_in = (s[iv, None] + f[None, :] * (s[iv + 1] - s[iv])[:, None]).ravel()
    rid_in = np.repeat(rid_g[iv], interior)
    s_all = np.r_[s, s_in]
    rid_all = np.r_[rid_g, rid_in]
    key = s_all + 2.0 * rid_all
    k = np.clip(np.searchsorted(key_k, key, side="right") - 1, kst[rid_all], kst[rid_all + 1] - 2)
    d = (s_all - key_k[k] + 2.0 * rid_all)[:, None]
    # TCP cap: the least of the two knot intervals at s (as _Run.cap_at)
    hi_k = Kn - 2
    kl = np.clip(np.searchsorted(key_k, key, side="right") - 1 - kst[rid_all], 0, hi_k[rid_all])
    kr = np.clip(np.searchsorted(key_k, key, side="left") - 1 - kst[rid_all], 0, hi_k[rid_all])
    has_cap = np.array([c.size > 0 for c in caps])[rid_all]
    cap = np.where(has_cap, np.minimum(capc[cst[rid_all] + kl], capc[cst[rid_all] + kr]), np.inf)
    S = s.size
    q1, q2, p1_all, xv_all, xt_all = _sample_bounds(robot, C, k, d, S, cap, tool_t, vmax)
    xt_all = np.minimum(xt_all, _BIG)
    ni = iv.size

    def envelope(x_all):
        x = x_all[:S].copy()
        if interior and ni:
            mid = x_all[S:].reshape(ni, interior).min(axis=1)
            x[iv] = np.minimum(x[iv], mid)
            x[iv + 1] = np.minimum(x[iv + 1], mid)
        return np.minimum(x, _BIG)

    xa = acceleration_mvc(q1, q2, amax)
    xf = np.minimum(xv_all, xt_all)
    lo = np.minimum(xf[iv], xf[iv + 1])
    hi = np.maximum(xf[iv], xf[iv + 1])
    if interior and ni:
        inn = xf[S:].reshape(ni, interior)
        lo = np.minimum(lo, inn.min(axis=1))
        hi = np.maximum(hi, inn.max(axis=1))
    spread = np.sqrt(np.maximum(hi, 1e-300) / np.maximum(lo, 1e-300))
    xv, xt = envelope(xv_all), envelope(xt_all)
    run_lo = np.full(R, np.inf)
    run_hi = np.zeros(R)
    np.minimum.at(run_lo, rid_all, xf)
    np.maximum.at(run_hi, rid_all, xf)
    out = []
    for r in range(R):
        a, b = gst[r], gst[r + 1]
        ia, ib = a - r, b - r - 1  # interval slots of run r
        out.append(Bounds(s[a:b], q1[a:b], q2[a:b], p1_all[a:b], xv[a:b], xt[a:b], xa[a:b], spread[ia:ib],
                          float(run_lo[r]), float(run_hi[r])))
    return out


SAMPLE_BLOCK = 8192  # samples of bounds_many evaluated together (the Jacobian's block: cache-sized, never (M, 6, 6) whole)


def _sample_bounds(robot, C, k, d, S, cap, tool_t, vmax):
    """The per-sample part of :func:`bounds_many`, in blocks of SAMPLE_BLOCK samples: spline
    pieces ``C`` (4, K, n[+e]) at intervals ``k`` (M,) and offsets ``d`` (M, 1); returns q′ and
    q″ at the first ``S`` samples (the gridpoints), and per sample ‖dp/ds‖ mm, the joint-velocity
    bound and the TCP-speed bound on x (cap ``cap`` (M,) mm/s). Each value is computed by the
    operations of the whole-array form (all elementwise or per row): the same to the bit."""
    from postproc.timing.path import tool_transform

    M = k.size
    nj = robot.n_axes  # the robot's joints; further columns: external axes (mm or deg)
    T = tool_transform(tool_t)
    q1 = np.empty((S, C.shape[2]))
    q2 = np.empty((S, C.shape[2]))
    p1_all = np.empty(M)
    xv_all = np.empty(M)
    xt_all = np.empty(M)
    for a in range(0, M, SAMPLE_BLOCK):
        b = min(M, a + SAMPLE_BLOCK)
        kk, dd = k[a:b], d[a:b]
        c0, c1, c2 = C[0, kk], C[1, kk], C[2, kk]
        q = ((c0[:, :nj] * dd + c1[:, :nj]) * dd + c2[:, :nj]) * dd + C[3, kk, :nj]
        q1b = (3.0 * c0 * dd + 2.0 * c1) * dd + c2
        J = robot.jacobian(q, T)
        p1 = np.linalg.norm(np.einsum("kij,kj->ki", J[:, :3, :], q1b[:, :nj]), axis=1)
        p1_all[a:b] = p1
        aq = np.abs(q1b)
        with np.errstate(divide="ignore"):
            xv_all[a:b] = np.where(aq > 0, (vmax / np.where(aq > 0, aq, 1.0)) ** 2, _BIG).min(axis=1)
            xt_all[a:b] = np.where(p1 > 0, (cap[a:b] / np.where(p1 > 0, p1, 1.0)) ** 2, _BIG)
        if a < S:  # gridpoints come first
            g = min(b, S) - a
            q1[a : a + g] = q1b[:g]
            q2[a : a + g] = 6.0 * c0[:g] * dd[:g] + 2.0 * c1[:g]
    return q1, q2, p1_all, xv_all, xt_all


def constant_profile(bnd: Bounds, amax: np.ndarray, spread: float = 1.002, curvature: float = 0.5, loss: float = 2e-2):
    """The rest-to-rest profile of a run whose bounds are nearly constant, in closed form, or None.

    Applies when the first-order bound varies by at most ``spread`` (ratio of x = ṡ²) over the
    run's samples and the path curvature uses at most ``curvature`` of every joint's
    acceleration at that speed: then cruise at x_c = the least bound, start with the largest
    constant s̈ that every joint allows at every gridpoint of the ramp for any x ≤ x_c
    (q′_j s̈ + q″_j x within ±a_j; linear in x, so x = 0 and x = x_c are the cases), stop
    likewise: a trapezoid (or a triangle) of 3 intervals, never faster than the bounds allow
    at the gridpoints, within ≈ (spread − 1) / 2 of toppra's cruise. The ramps (whose constant
    s̈ is what toppra would beat, by about the share of the acceleration the curvature takes)
    may cost at most ``loss`` of the run's time: ramp share × curvature share ≤ ``loss``."""
    lo, hi = bnd.lo, bnd.hi
    if not (np.isfinite(lo) and lo > 0 and hi <= spread * lo):
        return None
    xc = lo
    s = bnd.s
    q1, q2 = bnd.q1, bnd.q2
    curv = float((np.abs(q2) * xc / amax).max())
    if curv > curvature:
        return None
    aq = np.abs(q1)
    sg = np.sign(q1)
    with np.errstate(divide="ignore", invalid="ignore"):
        # s̈ = +u: q′u ≤ a − q″x on the side q′ points to, for x in {0, x_c}
        ua = np.where(aq > 0, (amax - np.maximum(0.0, sg * q2 * xc)) / np.where(aq > 0, aq, 1.0), np.inf).min(axis=1)
        ud = np.where(aq > 0, (amax - np.maximum(0.0, -sg * q2 * xc)) / np.where(aq > 0, aq, 1.0), np.inf).min(axis=1)
    if not (np.all(ua > 0) and np.all(ud > 0)):
        return None
    u_a, u_d = ua.min(), ud.min()
    for _ in range(3):  # the ramps only need the gridpoints they cross (and the one beyond)
        ka = int(np.searchsorted(s, xc / (2.0 * u_a), side="left"))
        kd = int(np.searchsorted(s, 1.0 - xc / (2.0 * u_d), side="right")) - 1
        u_a = ua[: min(ka, s.size - 1) + 1].min()
        u_d = ud[max(kd, 0) :].min()
    if not (np.isfinite(u_a) and np.isfinite(u_d)):
        return None
    ra, rd = xc / (2.0 * u_a), xc / (2.0 * u_d)
    if ra + rd >= 1.0 or curv * 2.0 * (ra + rd) > loss * (2.0 * (ra + rd) + (1.0 - ra - rd)):
        return None  # ramp time 2(ra+rd)/√xc against the cruise's (1−ra−rd)/√xc
    if ra + rd < 1.0:
        ss = np.array([0.0, ra, 1.0 - rd, 1.0])
        sd = np.array([0.0, np.sqrt(xc), np.sqrt(xc), 0.0])
    else:
        xp = 2.0 / (1.0 / u_a + 1.0 / u_d)
        ss = np.array([0.0, xp / (2.0 * u_a), 1.0])
        sd = np.array([0.0, np.sqrt(xp), 0.0])
    return profile_from_sd(ss, sd)


def constant_profiles(bnds: list[Bounds], amax: np.ndarray, spread: float = 1.002, curvature: float = 0.5,
                      loss: float = 2e-2) -> list:
    """:func:`constant_profile` of many runs in one vectorized pass (the same profiles to the
    bit): a :class:`Profile` or None per run. The per-run reductions are ``reduceat`` over
    the runs' gridpoints laid end to end; the searches of the ramps' ends are counts."""
    R = len(bnds)
    out: list = [None] * R
    if R == 0:
        return out
    lo = np.array([b.lo for b in bnds])
    hi = np.array([b.hi for b in bnds])
    G = np.array([b.s.size for b in bnds])
    with np.errstate(invalid="ignore"):
        cand = np.flatnonzero(np.isfinite(lo) & (lo > 0) & (hi <= spread * lo) & (G > 0))
    if cand.size == 0:
        return out
    Gc = G[cand]
    st = np.r_[0, np.cumsum(Gc)]
    starts = st[:-1]
    rid = np.repeat(np.arange(cand.size), Gc)
    s = np.concatenate([bnds[i].s for i in cand])
    q1 = np.concatenate([bnds[i].q1 for i in cand])
    q2 = np.concatenate([bnds[i].q2 for i in cand])
    xc_r = lo[cand]
    xc = xc_r[rid][:, None]
    curv = np.maximum.reduceat((np.abs(q2) * xc / amax).max(axis=1), starts)
    aq = np.abs(q1)
    sg = np.sign(q1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ua = np.where(aq > 0, (amax - np.maximum(0.0, sg * q2 * xc)) / np.where(aq > 0, aq, 1.0), np.inf).min(axis=1)
        ud = np.where(aq > 0, (amax - np.maximum(0.0, -sg * q2 * xc)) / np.where(aq > 0, aq, 1.0), np.inf).min(axis=1)
    ok = ~(curv > curvature) & np.logical_and.reduceat((ua > 0) & (ud > 0), starts)
    u_a = np.minimum.reduceat(ua, starts)
    u_d = np.minimum.reduceat(ud, starts)
    local = np.arange(s.size) - starts[rid]
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(3):  # the ramps only need the gridpoints they cross (and the one beyond)
            ta = (xc_r / (2.0 * u_a))[rid]
            td = (1.0 - xc_r / (2.0 * u_d))[rid]
            ka = np.add.reduceat((s < ta).astype(np.int64), starts)  # searchsorted(s, ·, "left")
            kd = np.add.reduceat((s <= td).astype(np.int64), starts) - 1  # searchsorted(s, ·, "right") − 1
            u_a = np.minimum.reduceat(np.where(local <= np.minimum(ka, Gc - 1)[rid], ua, np.inf), starts)
            u_d = np.minimum.reduceat(np.where(local >= np.maximum(kd, 0)[rid], ud, np.inf), starts)
        ok &= np.isfinite(u_a) & np.isfinite(u_d)
        ra, rd = xc_r / (2.0 * u_a), xc_r / (2.0 * u_d)
        tot = ra + rd
        ok &= ~(tot >= 1.0) & ~(curv * 2.0 * tot > loss * (2.0 * tot + (1.0 - ra - rd)))
    sel = np.flatnonzero(ok)
    if sel.size == 0:
        return out
    # the trapezoids, as profile_from_sd reads them (row by row: the same operations)
    v = np.sqrt(xc_r[sel])
    zero = np.zeros(sel.size)
    ss = np.stack([zero, ra[sel], 1.0 - rd[sel], zero + 1.0], axis=1)
    sd = np.stack([zero, v, v, zero], axis=1)
    ds = np.diff(ss, axis=1)
    x = sd * sd
    sdd = (x[:, 1:] - x[:, :-1]) / (2.0 * ds)
    tt = np.concatenate([np.zeros((sel.size, 1)), np.cumsum(2.0 * ds / (sd[:, 1:] + sd[:, :-1]), axis=1)], axis=1)
    for j, i in enumerate(sel.tolist()):
        out[int(cand[i])] = Profile(True, "", ss[j], sd[j], sdd[j], tt[j])
    return out


@dataclass(frozen=True, eq=False)
class Profile:
    """Path profile at gridpoints ``s`` (K,): ``sd`` (K,) ds/dt, ``sdd`` (K−1,) constant on each
    interval, ``t`` (K,) times from the run's start. ``ok`` False: ``message`` says why (arrays empty)."""

    ok: bool
    message: str
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    t: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if self.ok and self.t.size else float("nan")


def _failed(msg: str) -> Profile:
    e = np.zeros(0)
    return Profile(False, msg, e, e, e, e)


def profile_from_sd(s: np.ndarray, sd: np.ndarray) -> Profile:
    """Const-acceleration profile (ParametrizeConstAccel's reading) from gridpoint velocities."""
    ds = np.diff(s)
    x = sd * sd
    sdd = (x[1:] - x[:-1]) / (2.0 * ds)
    vsum = sd[1:] + sd[:-1]
    if np.any(vsum <= 0):
        k = int(np.argmax(vsum <= 0))
        return _failed(f"the path profile stops inside the path (interval {k} of {ds.size})")
    dt = 2.0 * ds / vsum
    return Profile(True, "", s, sd, sdd, np.r_[0.0, np.cumsum(dt)])


def duration_estimate(s: np.ndarray, x_max: np.ndarray) -> float:
    """Time (s) along the path at the maximum velocity curve: Σ Δs / √min(x_k, x_k+1)."""
    xm = np.minimum(x_max[1:], x_max[:-1])
    sd = np.sqrt(np.maximum(xm, 1e-300))
    return float(np.sum(np.diff(s) / sd))


class _Deferred(types.ModuleType):
    """Stands in for a module that toppra imports at import time for its plotting helpers
    only (matplotlib, pyplot): the real module is imported on the first attribute access."""

    def __getattr__(self, name: str):
        return getattr(importlib.import_module(self.__name__), name)


def _import_toppra():
    """``import toppra`` without matplotlib: toppra imports ``matplotlib.pyplot`` (≈ 0.5 s, a
    GUI backend probe) for plots this module never asks for. Where matplotlib is not loaded
    yet, stand-ins are registered for the time of the import only, so toppra's modules bind
    ``plt`` to a :class:`_Deferred` (their plotting helpers still work: the first use imports
    the real pyplot), and the process's own ``import matplotlib`` stays the real one."""
    names = ("matplotlib", "matplotlib.pyplot")
    if "toppra" in sys.modules or any(nm in sys.modules for nm in names):
        import toppra

        return
    mpl, plt = _Deferred(names[0]), _Deferred(names[1])
    mpl.__path__ = []  # a package: "import matplotlib.pyplot" looks the submodule up in sys.modules
    mpl.pyplot = plt
    sys.modules.update({names[0]: mpl, names[1]: plt})
    try:
        import toppra
        import toppra.algorithm  # the modules that import pyplot, while the stand-ins are there
        import toppra.parametrizer  # noqa: F401
        deferred = True
    except Exception:  # noqa: BLE001 - a toppra that needs matplotlib while importing: the plain import below
        deferred = False
    finally:
        for nm, mod in zip(names, (mpl, plt)):
            if sys.modules.get(nm) is mod:
                del sys.modules[nm]
    if not deferred:
        for nm in [m for m in sys.modules if m == "toppra" or m.startswith("toppra.")]:
            del sys.modules[nm]
        import toppra
        import toppra.algorithm
        import toppra.parametrizer  # noqa: F401


@functools.lru_cache(maxsize=1)
def _toppra():
    """toppra's solver and path base, and this module's two constraints, made once.
    toppra is imported here (:func:`_import_toppra`), on the first call of :func:`solve` or
    :func:`solve_many`, not with this module."""
    _import_toppra()
    from toppra.algorithm import TOPPRA
    from toppra.constraint import DiscretizationType
    from toppra.constraint.linear_constraint import (
        LinearConstraint,
        canlinear_colloc_to_interpolate,
    )
    from toppra.interpolator import AbstractGeometricPath

    logging.getLogger("toppra").setLevel(logging.ERROR)

    class XBound(LinearConstraint):
        """First-order bound on x (joint velocity and TCP speed), precomputed at the gridpoints: xb (G, 2)."""

        def __init__(self, dof: int, xb: np.ndarray):
            super().__init__()
            self.dof = dof
            self._xb = xb

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            return None, None, None, None, None, None, self._xb

    class JointAcc(LinearConstraint):
        """Joint acceleration |q′ s̈ + q″ ṡ²| ≤ a, q′ and q″ (G, n) given at the gridpoints,
        interpolation discretization: toppra's JointAccelerationConstraint without its
        per-instance string formatting."""

        def __init__(self, dof: int, amax: np.ndarray, ps: np.ndarray, pss: np.ndarray):
            super().__init__()
            self.dof = dof
            self.identical = True
            self.set_discretization_type(DiscretizationType.Interpolation)
            self._amax, self._ps, self._pss = amax, ps, pss

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            F = np.r_[np.eye(self.dof), -np.eye(self.dof)]
            g = np.r_[self._amax, self._amax]
            return canlinear_colloc_to_interpolate(self._ps, self._pss, np.zeros_like(self._ps), F, g, None, None,
                                                   gridpoints, identical=True)

    return TOPPRA, AbstractGeometricPath, XBound, JointAcc


def solve(spline: JointSpline, bnd: Bounds, amax: np.ndarray, scale: float | None = None) -> Profile:
    """Time-optimal rest-to-rest profile on gridpoints ``bnd.s`` by TOPPRA (seidel solver)."""
    try:
        TOPPRA, AbstractGeometricPath, XBound, JointAcc = _toppra()
    except Exception as exc:  # noqa: BLE001  # pragma: no cover - toppra is a dependency
        return _failed(f"toppra cannot be imported: {type(exc).__name__}: {exc}")

    s = bnd.s
    x_first = bnd.x_first
    T = scale if scale is not None else duration_estimate(s, np.minimum(x_first, bnd.x_acc))
    T = float(min(max(T, 1e-3), 1e7))
    n = bnd.q1.shape[1]

    class _Path(AbstractGeometricPath):
        def __init__(self):
            self._iv = np.array([0.0, T])

        def __call__(self, ss, order=0):
            return spline(np.asarray(ss) / T, order) / T**order

        @property
        def dof(self):
            return n

        @property
        def path_interval(self):
            return self._iv

    xb = np.zeros((s.size, 2))
    xb[:, 1] = np.minimum(x_first * T * T, 1e8)
    try:
        inst = TOPPRA([XBound(n, xb), JointAcc(n, amax, bnd.q1 / T, bnd.q2 / (T * T))], _Path(), gridpoints=s * T, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
        out = inst.compute_parameterization(0.0, 0.0)
    except Exception as exc:  # noqa: BLE001 - toppra raises assorted errors on bad input: a status, not a crash
        return _failed(f"toppra failed: {type(exc).__name__}: {exc}")
    sd = out[1]
    if sd is None or np.any(~np.isfinite(sd)):
        code = getattr(inst.problem_data, "return_code", "unknown")
        return _failed(f"toppra found no parameterization ({code})")
    sd = np.maximum(np.asarray(sd, dtype=np.float64), 0.0) / T
    sd[0] = 0.0
    sd[-1] = 0.0
    return profile_from_sd(s, sd)


def solve_many(bnds: list[Bounds], amax: np.ndarray) -> list[Profile]:
    """:func:`solve` of many runs in one TOPPRA problem: the runs' grids laid end to end in σ
    (each scaled by its own duration estimate), x = 0 forced at every run's first and last
    gridpoint, an idle interval between runs (x = 0 at both ends: s̈ = 0, no constraint
    binds). One call instead of one per run: toppra's set-up costs more than a short run's
    passes. Should the joint problem fail, the runs are solved one by one (the failing one
    then reports its own message)."""
    R = len(bnds)
    if R == 0:
        return []
    if R == 1:
        return [solve(None, bnds[0], amax)]
    try:
        TOPPRA, AbstractGeometricPath, XBound, JointAcc = _toppra()
    except Exception as exc:  # noqa: BLE001  # pragma: no cover
        return [_failed(f"toppra cannot be imported: {type(exc).__name__}: {exc}")] * R
    n = bnds[0].q1.shape[1]
    Ts = np.array([float(min(max(duration_estimate(b.s, np.minimum(b.x_first, b.x_acc)), 1e-3), 1e7)) for b in bnds])
    sizes = np.array([b.s.size for b in bnds])
    st = np.r_[0, np.cumsum(sizes)]
    offs = np.r_[0.0, np.cumsum(Ts + 1.0)[:-1]]
    Tg = np.repeat(Ts, sizes)
    grid = np.concatenate([offs[r] + b.s * Ts[r] for r, b in enumerate(bnds)])
    xf = np.concatenate([b.x_first for b in bnds])
    xb = np.zeros((grid.size, 2))
    xb[:, 1] = np.minimum(xf * Tg * Tg, 1e8)
    xb[st[:-1], 1] = 0.0
    xb[st[1:] - 1, 1] = 0.0
    ps = np.concatenate([b.q1 for b in bnds]) / Tg[:, None]
    pss = np.concatenate([b.q2 for b in bnds]) / (Tg * Tg)[:, None]
    end = float(grid[-1])

    class _Path(AbstractGeometricPath):
        def __call__(self, ss, order=0):  # pragma: no cover - the constraints are precomputed
            raise NotImplementedError

        @property
        def dof(self):
            return n

        @property
        def path_interval(self):
            return np.array([0.0, end])

    sd = None
    try:
        inst = TOPPRA([XBound(n, xb), JointAcc(n, amax, ps, pss)], _Path(), gridpoints=grid, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
        sd = inst.compute_parameterization(0.0, 0.0)[1]
    except Exception:  # noqa: BLE001 - fall back to one call per run below
        sd = None
    if sd is None or np.any(~np.isfinite(sd)):
        return [solve(None, b, amax) for b in bnds]
    sd = np.maximum(np.asarray(sd, dtype=np.float64), 0.0)
    out = []
    for r, b in enumerate(bnds):
        v = sd[st[r] : st[r + 1]] / Ts[r]
        v[0] = 0.0
        v[-1] = 0.0
        out.append(profile_from_sd(b.s, v))
    if any(not p.ok for p in out):
        return [p if p.ok else solve(None, b, amax) for p, b in zip(out, bnds)]
    return out
