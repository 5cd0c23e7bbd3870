"""Choice of measurement poses (seed 003 §3.3): the most informative subset of random candidates.

Candidates are random poses with the measured point in the cube (see
:func:`postproc.calibration.simulate.sample_joints`: inside the joint limits, one IK branch,
the tool point off the flange axis). Each gives a 3 × p block of the identification
Jacobian at the nominal parameters, columns in comparable units (rotations as
displacements at the arm's reach) and restricted to the identifiable parameters (QR of the
stacked candidate Jacobian). The plan maximizes the D-criterion log det(JᵀJ) — for a fixed
number of poses the same ranking as the observability index O1 = (Π σᵢ)^(1/p) / √N of Borm
& Menq — greedily (each step adds the candidate with the largest log det(I + A·M⁻¹·Aᵀ)),
then by exchange passes (Fedorov): a chosen pose is swapped for a candidate that raises
the determinant, until no swap helps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from postproc.calibration.geometric import (
    ErrorModel,
    _scaled,
    observability,
    rank_select,
    resolve_subset,
)
from postproc.calibration.simulate import DEFAULT_TOOL_POINT, sample_joints
from postproc.errors import InputError
from postproc.kinematics import Robot
from postproc.kinematics.frames import transform

CRITERIA = ("O1", "D")


@dataclass
class Plan:
    """Chosen poses ``joints`` (n, 6) rad and their measures; ``random`` the same measures for
    the first n candidates (a random choice), for comparison."""

    robot: Robot
    joints: NDArray[np.float64]
    criterion: str
    measures: dict
    random: dict
    parameters: tuple[str, ...]
    candidates: int
    tool_point: NDArray[np.float64]
    cube: tuple[NDArray[np.float64], float]


def _logdet_gain(A: NDArray[np.float64], Minv: NDArray[np.float64]) -> NDArray[np.float64]:
    """log det(I₃ + A·M⁻¹·Aᵀ) for blocks A (C, 3, p)."""
    c, _, p = A.shape
    B = (A.reshape(3 * c, p) @ Minv).reshape(c, 3, p)
    G = np.matmul(B, A.transpose(0, 2, 1))
    g00, g11, g22 = G[:, 0, 0] + 1.0, G[:, 1, 1] + 1.0, G[:, 2, 2] + 1.0
    g01, g02, g12 = G[:, 0, 1], G[:, 0, 2], G[:, 1, 2]  # symmetric
    det = g00 * (g11 * g22 - g12 * g12) - g01 * (g01 * g22 - g12 * g02) + g02 * (g01 * g12 - g11 * g02)
    return np.log(np.maximum(det, 1e-300))


def plan_poses(robot: Robot, n_poses: int, *, cube: tuple[ArrayLike, float] | None = None, candidates: int = 5000,
               tool_point: ArrayLike = DEFAULT_TOOL_POINT, params="full", criterion: str = "O1", seed: int = 0,
               tilt_deg: float = 30.0, spin_deg: float = 90.0, passes: int = 3) -> Plan:
    """Choose ``n_poses`` of ``candidates`` random poses maximizing O1 (module docstring)."""
    if criterion not in CRITERIA:
        raise InputError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    if n_poses < 1 or candidates < n_poses:
        raise InputError(f"need 1 <= poses <= candidates, got {n_poses} poses of {candidates}")
    tp = np.asarray(tool_point, dtype=np.float64).reshape(3)
    if robot.opw is None:
        raise InputError(f"{robot.id}: pose planning needs a 6-axis arm")
    out = robot.opw.F.T @ np.array([0.0, 0.0, 1.0])  # the flange axis in the controller's flange frame
    if np.linalg.norm(tp - (tp @ out) * out) < 1.0:
        raise InputError("the measured point must lie off the flange axis (at least 1 mm) so that A6 is observable")
    model = ErrorModel(robot)
    q = sample_joints(robot, candidates, cube=cube, tool2flange=transform(None, tp), tilt_deg=tilt_deg,
                      spin_deg=spin_deg, seed=seed)
    _, J = model.positions(model.zeros(), q, np.eye(4), tp, jacobian=True)  # (C, 3, P)
    subset = resolve_subset(model, params)
    kept, _, _ = rank_select(J.reshape(-1, J.shape[2]), subset)
    A = _scaled(model, J)[:, :, kept]
    p = len(kept)
    delta = 1e-9 * float(np.mean(np.einsum("cip,cip->p", A, A)))
    M = delta * np.eye(p)
    chosen: list[int] = []
    free = np.ones(len(q), dtype=bool)
    for _ in range(n_poses):
        g = _logdet_gain(A, np.linalg.inv(M))
        g[~free] = -np.inf
        c = int(np.argmax(g))
        chosen.append(c)
        free[c] = False
        M = M + A[c].T @ A[c]
    for _ in range(passes):
        swapped = False
        for pos in range(len(chosen)):
            i = chosen[pos]
            Mi = M - A[i].T @ A[i]
            Minv = np.linalg.inv(Mi)
            g = _logdet_gain(A, Minv)
            own = g[i]
            g[~free] = -np.inf
            c = int(np.argmax(g))
            if g[c] > own + 1e-9:
                chosen[pos] = c
                free[c] = False
                free[i] = True
                M = Mi + A[c].T @ A[c]
                swapped = True
        if not swapped:
            break
    sel = np.array(chosen)
    meas = observability(model, A[sel].reshape(-1, p), len(sel))
    rnd = observability(model, A[:n_poses].reshape(-1, p), n_poses)
    return Plan(robot, q[sel], criterion, meas, rnd, tuple(model.names[k] for k in kept), candidates, tp,
                (np.asarray(cube[0], dtype=np.float64), float(cube[1])) if cube is not None else None)


def _num(v: float) -> str:
    s = f"{v:.4f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def krl_program(plan: Plan, name: str, *, wait_sec: float = 2.0, wait_input: int | None = None,
                vel_percent: int = 20) -> str:
    """A KRL program of PTP motions to the planned poses with a WAIT after each for the measurement."""
    if not name.isidentifier() or len(name) > 24:
        raise InputError(f"{name!r} is not a usable KRL program name (letters, digits, _; at most 24)")
    wait = f"WAIT FOR $IN[{wait_input}]" if wait_input is not None else f"WAIT SEC {_num(wait_sec)}"
    m = plan.measures
    lines = [
        f"DEF {name}()",
        f"; calibration poses planned by postproc calibrate-plan for {plan.robot.name} ({plan.robot.id})",
        (f"; {len(plan.joints)} poses of {plan.candidates} candidates, criterion {plan.criterion}: "
         f"O1 {m['O1']:.4g} (random choice {plan.random['O1']:.4g}), condition {m['condition']:.4g}"),
        f"; measured point in the flange frame (mm): {', '.join(_num(v) for v in plan.tool_point)}",
        "; after each motion the program waits; measure the point then",
    ]
    for k in range(1, 7):
        lines.append(f"$VEL_AXIS[{k}] = {vel_percent}")
    for i, qd in enumerate(np.rad2deg(plan.joints), start=1):
        axes = ", ".join(f"A{j + 1} {_num(v)}" for j, v in enumerate(qd))
        lines.append(f"PTP {{{axes}}} ; pose {i}")
        lines.append(wait)
    lines.append("END")
    return "\n".join(lines) + "\n"


def joints_frame(plan: Plan) -> pd.DataFrame:
    """CSV table of the planned joints: id, a1 … a6 (deg)."""
    qd = np.round(np.rad2deg(plan.joints), 4)
    d = {"id": np.arange(1, len(qd) + 1)}
    for j in range(6):
        d[f"a{j + 1}"] = qd[:, j]
    return pd.DataFrame(d)
