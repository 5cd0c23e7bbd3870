"""The compensate stage: commanded poses that make the calibrated robot reach the CAM's targets.

``compensate(calibration, robot, flange2robot, joints, tool2flange=...)`` is vectorized over
N points and returns a :class:`Compensation`:

* **geometric** model: joints q* such that the identified model's TCP pose equals the target
  (Newton from the nominal joints, :mod:`postproc.calibration.fastchain`, to 1e-4 mm and
  1e-6 rad); the pose to write is the *nominal* FK of q*, so the controller's nominal IK
  lands on q*;
* **error map**: the commanded TCP point c with c + d(c) = target (fixed point to 1e-4 mm),
  same orientation; joints by Newton on the nominal model from the nominal joints;
* **polynomial**: joints from the inverse polynomial (refined on the forward one) for the
  measured frame rigidly attached to the flange; the pose to write is their nominal FK.

Frames: ``flange2robot`` is in the robot base frame of the calibration, i.e. a target
given in the calibration's world frame W is ``calibration.world2robot @ W``.

Points that cannot be compensated get ``ok = False`` and a reason bit (:data:`REASONS`);
their command stays the nominal one. ``correction_mm`` is the distance the commanded TCP
moved (computed also for refused points where it could be, NaN otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from postproc.calibration.fastchain import FastChain, chain_for
from postproc.calibration.files import Calibration
from postproc.errors import InputError
from postproc.kinematics import Robot
from postproc.kinematics.frames import (
    check_transforms,
    rotation_angle_between,
    rotation_from_abc,
)

OUTSIDE = 1
ORIENTATION = 2
NOT_CONVERGED = 4
TOO_LARGE = 8
LIMITS = 16
CONFIGURATION = 32
REGION = 64
NO_JOINTS = 128

#: Reason bits and their text.
REASONS = {
    OUTSIDE: "outside the measured volume of the error map",
    ORIENTATION: "tool orientation too far from the error map's",
    NOT_CONVERGED: "compensation did not converge",
    TOO_LARGE: "correction above the bound",
    LIMITS: "compensated joints outside the limits",
    CONFIGURATION: "configuration differs from the error map's",
    REGION: "outside the fitted region of the polynomial model",
    NO_JOINTS: "no nominal joints",
}
_TABLE = np.array(["; ".join(t for b, t in REASONS.items() if c & b) for c in range(256)])

#: Default largest accepted correction (mm).
MAX_CORRECTION_MM = 5.0


@dataclass
class Compensation:
    """Result of :func:`compensate` (arrays over the N points).

    ``flange2robot_cmd`` (N, 4, 4) the pose to write; ``joints_cmd`` (N, 6) rad; ``correction_mm``
    (N,); ``ok`` (N,) bool; ``codes`` (N,) uint8 reason bits (0 where ok); ``warnings`` (N,)
    uint8 bits that did not refuse the point (orientation with ``orientation="warn"``);
    ``residual_mm`` (N,) remaining model error at the command; ``angle_deg`` (N,) tool
    orientation from the map's (error map only, else NaN).
    """

    model: str
    flange2robot_cmd: NDArray[np.float64]
    joints_cmd: NDArray[np.float64]
    correction_mm: NDArray[np.float64]
    ok: NDArray[np.bool_]
    codes: NDArray[np.uint8]
    warnings: NDArray[np.uint8]
    residual_mm: NDArray[np.float64]
    angle_deg: NDArray[np.float64]

    @property
    def reasons(self) -> NDArray[np.str_]:
        """Reason text per point, ``""`` where ok."""
        return _TABLE[self.codes]

    @property
    def warning_texts(self) -> NDArray[np.str_]:
        return _TABLE[self.warnings]

    def __len__(self) -> int:
        return len(self.ok)


def _tools(tool2flange: ArrayLike, n: int):
    """Groups (tool (4, 4), indices) of equal tools."""
    t = check_transforms(tool2flange, "tool2flange")
    if t.ndim == 2:
        return [(t, slice(None))]
    if t.shape != (n, 4, 4):
        raise InputError(f"tool2flange must be (4, 4) or ({n}, 4, 4), got {t.shape}")
    flat = t.reshape(n, 16)
    if n and np.all(flat == flat[0]):
        return [(t[0], slice(None))]
    u, inv = np.unique(flat, axis=0, return_inverse=True)
    return [(u[k].reshape(4, 4), np.flatnonzero(inv.ravel() == k)) for k in range(len(u))]


def nominal_chain(robot: Robot, tool: NDArray[np.float64]) -> FastChain:
    """The nominal robot as a :class:`FastChain` ending at the TCP."""
    from postproc.calibration.geometric import ErrorModel

    m = ErrorModel(robot)
    return chain_for(m, m.zeros(), tool)


def compensate(calibration: Calibration, robot: Robot, flange2robot: ArrayLike, joints: ArrayLike, *,
               tool2flange: ArrayLike, extrapolate: str | None = None, orientation: str = "refuse",
               max_correction_mm: float = MAX_CORRECTION_MM, tol_mm: float = 1e-4, tol_rad: float = 1e-6,
               max_iter: int = 10) -> Compensation:
    """Compensate N points (module docstring).

    ``flange2robot`` (N, 4, 4) mm: nominal flange poses in the robot base frame; ``joints``
    (N, 6) rad: the nominal IK the configurator chose; ``tool2flange`` (4, 4) or (N, 4, 4).
    ``extrapolate``: ``None`` (refuse targets outside an error map's volume) or ``"nearest"``;
    ``orientation``: ``"refuse"`` or ``"warn"`` for poses beyond the map's angle;
    ``max_correction_mm``: larger corrections are refused.
    """
    if calibration.robot_id != robot.id:
        raise InputError(f"calibration of {calibration.robot_id!r} cannot be used with robot {robot.id!r}")
    if orientation not in ("refuse", "warn"):
        raise InputError(f"orientation must be 'refuse' or 'warn', got {orientation!r}")
    if extrapolate not in (None, "nearest"):
        raise InputError(f"extrapolate must be None or 'nearest', got {extrapolate!r}")
    F = check_transforms(flange2robot, "flange2robot")
    F = F.reshape(-1, 4, 4)
    n = F.shape[0]
    q0 = np.asarray(joints, dtype=np.float64).reshape(-1, robot.n_axes)
    if q0.shape[0] != n:
        raise InputError(f"joints must be ({n}, {robot.n_axes}), got {np.shape(joints)}")
    codes = np.zeros(n, dtype=np.uint8)
    warns = np.zeros(n, dtype=np.uint8)
    bad_q = np.isnan(q0).any(axis=1)
    codes[bad_q] |= NO_JOINTS
    qs = np.where(bad_q[:, None], 0.0, q0)
    F_cmd = np.empty((n, 4, 4))
    q_cmd = np.empty((n, robot.n_axes))
    corr = np.full(n, np.nan)
    resid = np.full(n, np.nan)
    angle = np.full(n, np.nan)
    conv = np.ones(n, dtype=bool)
    for tool, idx in _tools(tool2flange, n):
        Fi, qi = F[idx], qs[idx]
        target = Fi @ tool
        if calibration.model == "geometric":
            g = calibration.geometric
            fc = chain_for(g.model, g.values, tool)
            q, cv, rp, _ = fc.solve(target, qi, tol_mm=tol_mm, tol_rad=tol_rad, max_iter=max_iter)
            Fc = robot.fk(q)
        elif calibration.model == "errormap":
            em = calibration.errormap
            Rm = rotation_from_abc(np.deg2rad(em.abc_deg))
            ang = np.rad2deg(rotation_angle_between(Rm, target[:, :3, :3]))
            angle[idx] = ang
            far = ang > em.max_angle_deg
            if orientation == "refuse":
                codes[idx] |= np.where(far, ORIENTATION, 0).astype(np.uint8)
            else:
                warns[idx] |= np.where(far, ORIENTATION, 0).astype(np.uint8)
            if em.status is not None:
                S, _ = robot.status_turn(qi)
                codes[idx] |= np.where((np.atleast_1d(S) & 7) != em.status, CONFIGURATION, 0).astype(np.uint8)
            p = target[:, :3, 3]
            c, cv, ins, rp = em.inverse(p, tol_mm=tol_mm)
            if extrapolate is None:
                codes[idx] |= np.where(ins, 0, OUTSIDE).astype(np.uint8)
            tc = target.copy()
            tc[:, :3, 3] = c
            nc = nominal_chain(robot, tool)
            q, cq, _, _ = nc.solve(tc, qi, tol_mm=tol_mm * 0.1, tol_rad=tol_rad, max_iter=max_iter)
            cv = cv & cq
            Fc = Fi.copy()
            Fc[:, :3, 3] += c - p
        elif calibration.model == "polynomial":
            pm = calibration.polynomial
            desired = calibration.robot2world @ Fi @ pm.marker2flange
            inside = pm.pose_inside(desired)
            q = pm.inverse(desired, check=False, tol_mm=tol_mm * 0.1)
            inside &= pm.joints_inside(q)
            codes[idx] |= np.where(inside, 0, REGION).astype(np.uint8)
            yr = pm.pose_coords(desired) - pm.forward_coords(q)
            rp = np.linalg.norm(yr[:, :3], axis=1)
            cv = (rp < tol_mm) & (np.linalg.norm(yr[:, 3:], axis=1) < tol_rad)
            Fc = robot.fk(q)
        else:
            raise InputError(f"unknown calibration model {calibration.model!r}")
        tcp_cmd = Fc[:, :3, :3] @ tool[:3, 3] + Fc[:, :3, 3]
        corr[idx] = np.linalg.norm(tcp_cmd - target[:, :3, 3], axis=1)
        resid[idx] = rp
        conv[idx] = cv
        F_cmd[idx] = Fc
        q_cmd[idx] = q
    codes |= np.where(conv, 0, NOT_CONVERGED).astype(np.uint8)
    codes |= np.where(~(corr <= max_correction_mm), TOO_LARGE, 0).astype(np.uint8)
    codes |= np.where(robot.within_limits(q_cmd), 0, LIMITS).astype(np.uint8)
    codes[bad_q] = NO_JOINTS
    corr[bad_q] = np.nan
    resid[bad_q] = np.nan
    ok = codes == 0
    keep = ~ok
    if keep.any():
        F_cmd[keep] = F[keep]
        q_cmd[keep] = q0[keep]
    return Compensation(calibration.model, F_cmd, q_cmd, corr, ok, codes, warns, resid, angle)
