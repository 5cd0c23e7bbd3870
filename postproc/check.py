"""check: reach, joint limits and singularity proximity at every target and along every
continuous (LIN / CIRC / spline) motion, reported per source line.

Along a motion the TCP is sampled so that neighbouring samples are at most
``sample_mm`` and ``sample_deg`` apart, with the orientation interpolation the
controller uses: ``#VAR`` (and ``#JOINT``, checked the same way) turns the tool
about one axis (slerp), ``#CONSTANT`` keeps the start orientation. CIRC motions
follow the circle through start, auxiliary and end point. Each sample is solved
in the motion's configuration, continuous with the start joints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from postproc.configure import Configuration, Problem
from postproc.kinematics.frames import invert_transforms, pose_from_xyzabc, rotation_from_abc
from postproc.toolpath import (
    FLAG_ELBOW,
    FLAG_FLIP,
    FLAG_JOINT_LIMIT,
    FLAG_SHOULDER,
    FLAG_UNREACHABLE,
    FLAG_WRIST,
    ORI_TYPES,
    Toolpath,
)

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class CheckSettings:
    """Thresholds. Singular proximity: |A5| (or A5 ± 180°) below ``wrist_deg``; the wrist
    centre within ``shoulder_mm`` of the A1 axis; the elbow within ``elbow_deg`` of the
    stretched arm. Limits with a ``margin_deg`` margin. Samples every ``sample_mm`` / ``sample_deg``."""

    wrist_deg: float = 2.0
    shoulder_mm: float = 50.0
    elbow_deg: float = 2.0
    margin_deg: float = 1.0
    sample_mm: float = 5.0
    sample_deg: float = 1.0
    flip_deg: float = 30.0


@dataclass(frozen=True, eq=False)
class CheckResult:
    """Flag bits (N,) per target (samples along the motion into a point count for it),
    margins per target (N,): ``wrist_deg``, ``shoulder_mm``, ``elbow_deg``,
    ``limit_margin_deg`` (smallest distance of any axis to its limit), and the problems."""

    flags: np.ndarray
    wrist_deg: np.ndarray
    shoulder_mm: np.ndarray
    elbow_deg: np.ndarray
    limit_margin_deg: np.ndarray
    samples: int
    problems: tuple[Problem, ...]


def _measures(robot, q: np.ndarray, settings: CheckSettings) -> tuple[np.ndarray, ...]:
    """(flags, wrist_deg, shoulder_mm, elbow_deg, limit_margin_deg) for joints (M, n)."""
    ok = np.isfinite(q).all(axis=1)
    qz = np.where(ok[:, None], q, 0.0)
    m = robot.singularity(qz)
    wrist = np.degrees(np.arcsin(np.clip(m["wrist"], 0.0, 1.0)))
    elbow = np.degrees(np.arcsin(np.clip(m["elbow"], 0.0, 1.0)))
    shoulder = m["shoulder_mm"]
    lo, hi = robot.limits_rad[:, 0], robot.limits_rad[:, 1]
    margin = np.degrees(np.minimum(qz - lo, hi - qz).min(axis=1))
    flags = np.zeros(len(q), dtype=np.int64)
    flags[~ok] |= FLAG_UNREACHABLE
    flags[ok & (margin < settings.margin_deg)] |= FLAG_JOINT_LIMIT
    if robot.opw is not None:
        flags[ok & (wrist < settings.wrist_deg)] |= FLAG_WRIST
        flags[ok & (elbow < settings.elbow_deg)] |= FLAG_ELBOW
    flags[ok & (shoulder < settings.shoulder_mm)] |= FLAG_SHOULDER
    for arr in (wrist, elbow, shoulder, margin):
        arr[~ok] = np.nan
    return flags, wrist, shoulder, elbow, margin


def _samples(toolpath: Toolpath, settings: CheckSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interior samples of continuous motions: (segment end index (M,), TCP poses in BASE (M, 4, 4),
    fraction of the motion (M,))."""
    n = len(toolpath)
    cont = toolpath.continuous.copy()
    if n:
        cont[0] = False
    cart = ~toolpath.is_joint
    seg = np.flatnonzero(cont & cart & np.r_[False, cart[:-1]])
    if seg.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 4, 4)), np.zeros(0)
    # most CAM motions are shorter than one sample step: a cheap bound (chord length, and the
    # rotation angle from the trace) keeps only the motions that may need samples
    p_a, p_b = toolpath.target[seg - 1, :3], toolpath.target[seg, :3]
    need = np.linalg.norm(p_b - p_a, axis=1) > settings.sample_mm * (1 - 1e-9)
    need |= np.isfinite(toolpath.aux[seg, 0])
    if toolpath.arc is not None:
        need |= np.isfinite(toolpath.arc[seg, 6])
    turning = ~need & (toolpath.ori_type[seg] != ORI_TYPES.index("CONSTANT"))
    if turning.any():
        k = seg[turning]
        Ra, Rb = rotation_from_abc(np.radians(toolpath.target[k - 1, 3:])), rotation_from_abc(np.radians(toolpath.target[k, 3:]))
        cos = np.clip((np.einsum("nij,nij->n", Ra, Rb) - 1.0) / 2.0, -1.0, 1.0)
        need[turning] = np.degrees(np.arccos(cos)) > settings.sample_deg * (1 - 1e-6)
    seg = seg[need]
    if seg.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 4, 4)), np.zeros(0)
    T0 = pose_from_xyzabc(toolpath.target[seg - 1])
    T1 = pose_from_xyzabc(toolpath.target[seg])
    has_aux = np.isfinite(toolpath.aux[seg, 0])
    p0, p1 = T0[:, :3, 3], T1[:, :3, 3]
    length = np.linalg.norm(p1 - p0, axis=1)
    if has_aux.any():  # arcs are longer than their chords: use the arc through the aux point
        length[has_aux] = np.maximum(length[has_aux], _arc_length(p0[has_aux], toolpath.aux[seg[has_aux], :3], p1[has_aux]))
    if toolpath.arc is not None:
        ca = np.isfinite(toolpath.arc[seg, 6])
        if ca.any():
            radius = np.linalg.norm(p0[ca] - toolpath.arc[seg[ca], :3], axis=1)
            length[ca] = np.abs(toolpath.arc[seg[ca], 6]) * radius
    R0 = Rotation.from_matrix(T0[:, :3, :3])
    R1 = Rotation.from_matrix(T1[:, :3, :3])
    rel = (R0.inv() * R1).as_rotvec()
    angle = np.degrees(np.linalg.norm(rel, axis=1))
    constant = toolpath.ori_type[seg] == ORI_TYPES.index("CONSTANT")
    angle[constant] = 0.0
    count = np.ceil(np.maximum(length / settings.sample_mm, angle / settings.sample_deg)).astype(np.int64) - 1
    count = np.maximum(count, 0)
    if count.sum() == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 4, 4)), np.zeros(0)
    owner = np.repeat(np.arange(seg.size), count)
    k = np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count) + 1
    t = k / (count[owner] + 1.0)
    pos = p0[owner] + t[:, None] * (p1[owner] - p0[owner])
    arc = has_aux[owner]
    if arc.any():
        pos[arc] = _arc_points(p0[owner[arc]], toolpath.aux[seg[owner[arc]], :3], p1[owner[arc]], t[arc])
    if toolpath.arc is not None:
        # CIRC with CA: the arc as extract computed it (a full circle has no three-point form)
        with_arc = np.isfinite(toolpath.arc[seg[owner], 6])
        if with_arc.any():
            a = toolpath.arc[seg[owner[with_arc]]]
            centre, normal, sweep = a[:, :3], a[:, 3:6], a[:, 6]
            u0 = p0[owner[with_arc]] - centre
            v = np.cross(normal, u0)
            phi = sweep * t[with_arc]
            pos[with_arc] = centre + u0 * np.cos(phi)[:, None] + v * np.sin(phi)[:, None]
    rotvec = np.where(constant[owner][:, None], 0.0, rel[owner] * t[:, None])
    R = (R0[owner] * Rotation.from_rotvec(rotvec)).as_matrix()
    T = np.zeros((owner.size, 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = pos
    T[:, 3, 3] = 1.0
    return seg[owner], T, t


def _circle(p0, pa, p1):
    """Centre, radius, normal and the arc angle of circles through p0, pa, p1 (each (M, 3))."""
    a = p0 - pa
    b = p1 - pa
    axb = np.cross(a, b)
    denom = 2.0 * np.einsum("ij,ij->i", axb, axb)
    denom = np.where(denom < 1e-12, np.nan, denom)
    centre = pa + np.cross(np.einsum("ij,ij->i", a, a)[:, None] * b - np.einsum("ij,ij->i", b, b)[:, None] * a, axb) / denom[:, None]
    normal = axb / np.linalg.norm(axb, axis=1, keepdims=True)
    u0 = p0 - centre
    u1 = p1 - centre
    radius = np.linalg.norm(u0, axis=1)

    def ang(u):
        return np.arctan2(np.einsum("ij,ij->i", np.cross(u0, u), normal), np.einsum("ij,ij->i", u0, u))

    # the arc goes from p0 through pa to p1, in the direction that passes pa
    end = np.mod(ang(u1), TWO_PI)
    via = np.mod(ang(pa - centre), TWO_PI)
    sweep = np.where(via <= end, end, end - TWO_PI)
    return centre, radius, normal, u0, sweep


def _arc_length(p0, pa, p1):
    _, radius, _, _, sweep = _circle(p0, pa, p1)
    return np.nan_to_num(np.abs(sweep) * radius, nan=0.0)


def _arc_points(p0, pa, p1, t):
    centre, _, normal, u0, sweep = _circle(p0, pa, p1)
    phi = sweep * t
    v = np.cross(normal, u0)
    pts = centre + u0 * np.cos(phi)[:, None] + v * np.sin(phi)[:, None]
    degenerate = ~np.isfinite(pts).all(axis=1)
    pts[degenerate] = p0[degenerate] + t[degenerate, None] * (p1[degenerate] - p0[degenerate])
    return pts


def check(robot, toolpath: Toolpath, config: Configuration, settings: CheckSettings = CheckSettings()) -> CheckResult:
    flags, wrist, shoulder, elbow, margin = _measures(robot, config.joints, settings)
    # joint targets need no inverse kinematics: their singularity measures are information only
    flags[toolpath.is_joint] &= ~(FLAG_WRIST | FLAG_SHOULDER | FLAG_ELBOW)
    flags |= config.flags
    seg_of, T_base, frac = _samples(toolpath, settings)
    n_samples = len(seg_of)
    if n_samples:
        tool = np.stack([pose_from_xyzabc(f.as_array()) for f in toolpath.tools])
        base = np.stack([pose_from_xyzabc(f.as_array()) for f in toolpath.bases])
        flange = base[toolpath.base_id[seg_of]] @ T_base @ invert_transforms(tool[toolpath.tool_id[seg_of]])
        if toolpath.external_axes:
            from postproc.external import place

            # the external axes move with the TCP: E interpolated over the motion
            e0, e1 = toolpath.external[seg_of - 1], toolpath.external[seg_of]
            flange = place(toolpath.external_axes, flange, e0 + frac[:, None] * (e1 - e0))
        sol = robot.ik(flange)
        b = config.branch[seg_of]
        q = sol[np.arange(n_samples), b]
        ref = config.joints[seg_of - 1]
        q = q + TWO_PI * np.round((ref - q) / TWO_PI)  # continuous with the start of the motion
        sflags, sw, ss, se, sm = _measures(robot, q, settings)
        jump = np.abs(q - ref).max(axis=1) > math.radians(max(settings.flip_deg, 90.0))
        sflags[jump & np.isfinite(q).all(axis=1)] |= FLAG_FLIP
        np.bitwise_or.at(flags, seg_of, sflags)
        for dst, src in ((wrist, sw), (shoulder, ss), (elbow, se), (margin, sm)):
            np.fmin.at(dst, seg_of, src)
    problems = list(config.problems)
    reported = {(p.line, p.flag) for p in problems}
    messages = {
        FLAG_UNREACHABLE: (True, "unreachable: the TCP leaves the robot's reach"),
        FLAG_JOINT_LIMIT: (True, f"joint limit: an axis comes within {settings.margin_deg:g}° of its limit"),
        FLAG_FLIP: (True, "flip: the configuration would change along a continuous motion"),
        FLAG_WRIST: (False, f"wrist singularity: A5 within {settings.wrist_deg:g}° of 0 (or ±180°)"),
        FLAG_SHOULDER: (False, f"shoulder singularity: wrist centre within {settings.shoulder_mm:g} mm of the A1 axis"),
        FLAG_ELBOW: (False, f"elbow singularity: arm within {settings.elbow_deg:g}° of stretched"),
    }
    for flag, (is_error, text) in messages.items():
        idx = np.flatnonzero(flags & flag)
        if idx.size == 0:
            continue
        for line in np.unique(toolpath.line[idx]).tolist():
            if (line, flag) not in reported:
                problems.append(Problem(int(line), flag, text, is_error))
    problems.sort(key=lambda p: (p.line, p.flag))
    return CheckResult(flags, wrist, shoulder, elbow, margin, n_samples, tuple(problems))
