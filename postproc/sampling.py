"""Samples along continuous motions: the TCP poses the controller passes between targets.

Neighbouring samples are at most ``sample_mm`` and ``sample_deg`` apart, with the
orientation interpolation the controller uses: ``#VAR`` (and ``#JOINT``, sampled the same
way) turns the tool about one axis (slerp), ``#CONSTANT`` keeps the start orientation.
CIRC motions follow the circle through start, auxiliary and end point (or the arc that
extract computed for a CIRC with CA). Poses are in BASE, mm.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from postproc.kinematics.frames import invert_transforms, pose_from_xyzabc, rotation_from_abc
from postproc.toolpath import ORI_TYPES, Toolpath

TWO_PI = 2.0 * math.pi


def interior_samples(toolpath: Toolpath, sample_mm: float, sample_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    # rotation angle from the trace) keeps only the motions that may need samples; the bound
    # is taken over whole arrays of neighbour differences (no gathers of the targets)
    step = np.diff(toolpath.target, axis=0)  # (N-1, 6): motion k + 1 from motion k
    chord2 = np.einsum("ij,ij->i", step[:, :3], step[:, :3])
    need = chord2[seg - 1] > (sample_mm * (1 - 1e-9)) ** 2
    need |= np.isfinite(toolpath.aux[seg, 0])
    if toolpath.arc is not None:
        need |= np.isfinite(toolpath.arc[seg, 6])
    turning = ~need & (toolpath.ori_type[seg] != ORI_TYPES.index("CONSTANT"))
    if turning.any():
        # the turn between Rz(A)·Ry(B)·Rx(C) frames is at most |ΔA| + |ΔB| + |ΔC| (the distance
        # between rotations is invariant under products): most CAM steps turn less than a sample
        d = step[:, 3:]
        d = np.abs(d - 360.0 * np.rint(d / 360.0)).sum(axis=1)
        turning &= ~(d[seg - 1] <= sample_deg * (1 - 1e-6))
    if turning.any():
        k = seg[turning]
        Ra, Rb = rotation_from_abc(np.radians(toolpath.target[k - 1, 3:])), rotation_from_abc(np.radians(toolpath.target[k, 3:]))
        cos = np.clip((np.einsum("nij,nij->n", Ra, Rb) - 1.0) / 2.0, -1.0, 1.0)
        need[turning] = np.degrees(np.arccos(cos)) > sample_deg * (1 - 1e-6)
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
    count = np.ceil(np.maximum(length / sample_mm, angle / sample_deg)).astype(np.int64) - 1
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


def intervals(toolpath: Toolpath, sample_mm: float, sample_deg: float) -> np.ndarray:
    """Sample intervals (N,) of each motion (interior samples + 1); 1 for motions shorter than
    one step and for motions that do not continue a Cartesian path."""
    seg_of, _, _ = interior_samples(toolpath, sample_mm, sample_deg)
    return 1 + np.bincount(seg_of, minlength=len(toolpath))


def sample_flanges(toolpath: Toolpath, seg_of: np.ndarray, T_base: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """flange2robot (M, 4, 4) of TCP samples in BASE: ``BASE · T · TOOL⁻¹``, placed by the
    external axes (their E values interpolated over the motion like the TCP)."""
    tool = np.stack([pose_from_xyzabc(f.as_array()) for f in toolpath.tools])
    base = np.stack([pose_from_xyzabc(f.as_array()) for f in toolpath.bases])
    flange = base[toolpath.base_id[seg_of]] @ T_base @ invert_transforms(tool[toolpath.tool_id[seg_of]])
    if toolpath.external_axes:
        from postproc.external import place

        e0, e1 = toolpath.external[seg_of - 1], toolpath.external[seg_of]
        flange = place(toolpath.external_axes, flange, e0 + frac[:, None] * (e1 - e0))
    return flange


def follow_samples(robot, sol: np.ndarray, branch: np.ndarray, q_start: np.ndarray, q_end: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """Joints (M, n) of samples in the motion's configuration: of the motion's branch and its
    wrist partner (the two solutions a continuous path through A5 = 0 moves between), the one
    nearest to the joints interpolated between the motion's ends, at that interpolation's turn.

    ``sol`` (M, B, n) IK of the samples; ``branch`` (M,) the branch of the motion's end;
    ``q_start``/``q_end`` (M, n) the joints at its ends, rad; ``frac`` (M,) in (0, 1)."""
    m = len(frac)
    ref = q_start + frac[:, None] * (q_end - q_start)
    ref = np.where(np.isnan(ref), q_start, ref)  # an end without joints: follow the start
    rows = np.arange(m)
    q = sol[rows, branch]
    if sol.shape[1] == 8:
        other = sol[rows, branch ^ 4]

        def dist(x):
            d = x - ref
            d = np.abs(d - TWO_PI * np.rint(d / TWO_PI)).max(axis=1)
            return np.where(np.isnan(d), np.inf, d)

        q = np.where((dist(other) < dist(q))[:, None], other, q)
    return q + TWO_PI * np.round((ref - q) / TWO_PI)
