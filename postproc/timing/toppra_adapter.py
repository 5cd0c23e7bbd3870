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

``import toppra`` loads matplotlib (``toppra.algorithm`` imports pyplot): it happens only
inside :func:`solve`.
"""

from __future__ import annotations

import logging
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


def solve(spline: JointSpline, bnd: Bounds, amax: np.ndarray, scale: float | None = None) -> Profile:
    """Time-optimal rest-to-rest profile on gridpoints ``bnd.s`` by TOPPRA (seidel solver)."""
    try:
        import toppra  # noqa: F401  (loads matplotlib through toppra.algorithm: only here)
        from toppra.algorithm import TOPPRA
        from toppra.constraint import DiscretizationType
        from toppra.constraint.linear_constraint import (
            LinearConstraint,
            canlinear_colloc_to_interpolate,
        )
        from toppra.interpolator import AbstractGeometricPath
    except Exception as exc:  # noqa: BLE001  # pragma: no cover - toppra is a dependency
        return _failed(f"toppra cannot be imported: {type(exc).__name__}: {exc}")
    logging.getLogger("toppra").setLevel(logging.ERROR)

    s = bnd.s
    x_first = bnd.x_first
    T = scale if scale is not None else duration_estimate(s, np.minimum(x_first, bnd.x_acc))
    T = float(min(max(T, 1e-3), 1e7))
    n = spline.dof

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

    class _XBound(LinearConstraint):
        """First-order bound on x (joint velocity and TCP speed), precomputed at the gridpoints."""

        def __init__(self, xb):
            super().__init__()
            self.dof = n
            self._xb = xb

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            return None, None, None, None, None, None, self._xb

    xb = np.zeros((s.size, 2))
    xb[:, 1] = np.minimum(x_first * T * T, 1e8)

    class _Acc(LinearConstraint):
        """Joint acceleration |q′ s̈ + q″ ṡ²| ≤ a, interpolation discretization: toppra's
        JointAccelerationConstraint without its per-instance string formatting."""

        def __init__(self):
            super().__init__()
            self.dof = n
            self.identical = True
            self.set_discretization_type(DiscretizationType.Interpolation)

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            ps = bnd.q1 / T
            pss = bnd.q2 / (T * T)
            F = np.r_[np.eye(n), -np.eye(n)]
            g = np.r_[amax, amax]
            return canlinear_colloc_to_interpolate(ps, pss, np.zeros_like(ps), F, g, None, None, gridpoints, identical=True)

    acc = _Acc()
    try:
        inst = TOPPRA([_XBound(xb), acc], _Path(), gridpoints=s * T, solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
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
