"""The timing stage's inputs from the pipeline's data (Toolpath and Configuration)."""

from __future__ import annotations

import numpy as np

from postproc.kinematics import pose_from_xyzabc
from postproc.krl.ir import MOTION_KINDS


def timing_inputs(robot, toolpath, configuration) -> dict:
    """Keyword arguments of :func:`postproc.timing.time_parameterize` from the pipeline's data."""
    n = len(toolpath)
    tools = np.array([pose_from_xyzabc(f.as_array())[:3, 3] for f in toolpath.tools]).reshape(-1, 3)
    tool_t = tools[toolpath.tool_id] if n else np.zeros((0, 3))
    F = toolpath.flange2robot
    tcp = F[:, :3, 3] + np.einsum("nij,nj->ni", F[:, :3, :3], tool_t)
    kinds = np.asarray(MOTION_KINDS, dtype=object)[toolpath.kind.astype(np.int64)] if n else np.zeros(0, object)
    cartesian = toolpath.continuous & (kinds != "SPL")
    aux = None  # no CIRC: time_parameterize's default (lines), without an (N, 3) array of NaN
    has_aux = np.isfinite(toolpath.aux).all(axis=1) & toolpath.continuous
    if has_aux.any():
        aux = np.full((n, 3), np.nan)
        bases = np.array([pose_from_xyzabc(f.as_array()) for f in toolpath.bases])
        B = bases[toolpath.base_id[has_aux]]
        A = pose_from_xyzabc(toolpath.aux[has_aux])
        aux[has_aux] = (B @ A)[:, :3, 3]
    if n and tools.shape[0] == 1:  # one tool: its offset, not N copies of it (time_parameterize broadcasts)
        tool_t = tools[0].copy()
    out = {
        "tcp_positions": tcp,
        "vel_cp": toolpath.vel_cp,
        "continuous": toolpath.continuous,
        "lines": toolpath.line,
        "tool_offsets": tool_t,
        "cartesian": cartesian,
        "aux_positions": aux,
    }
    out.update(external_inputs(toolpath))
    return out


def _percent(value, axes) -> np.ndarray:
    """$VEL_EXTAX / $ACC_EXTAX as fractions per axis: None → 100 %; a number, E1..E6 (6,) or
    per point (N, 6) (then the least over the program)."""
    if value is None:
        return np.ones(len(axes))
    v = np.asarray(value, dtype=np.float64)
    if v.ndim == 0:
        return np.full(len(axes), float(v) / 100.0)
    if v.ndim == 2:
        v = np.nanmin(v, axis=0)
    f = np.array([v[ax.e - 1] if ax.e - 1 < v.size else 100.0 for ax in axes]) / 100.0
    return np.where(np.isfinite(f) & (f > 0), f, 1.0)


def external_inputs(toolpath) -> dict:
    """The external axes of ``toolpath`` (``external`` (N, 6), ``external_axes``) as keyword
    arguments of :func:`postproc.timing.time_parameterize`: their E columns, speed and
    acceleration limits scaled by ``$VEL_EXTAX`` / ``$ACC_EXTAX`` where the toolpath carries
    them (optional attributes ``vel_extax``, ``acc_extax``, percent), else 100 %."""
    axes = tuple(getattr(toolpath, "external_axes", ()) or ())
    ext = getattr(toolpath, "external", None)
    if not axes or ext is None or len(toolpath) == 0:
        return {}
    ext = np.asarray(ext, dtype=np.float64)
    vel = _percent(getattr(toolpath, "vel_extax", None), axes)
    acc = _percent(getattr(toolpath, "acc_extax", None), axes)
    return {
        "external": ext[:, [ax.e - 1 for ax in axes]],
        "external_vmax": np.array([ax.speed for ax in axes]) * vel,
        "external_amax": np.array([ax.accel for ax in axes]) * acc,
        "external_rotary": np.array([ax.kind == "turntable" for ax in axes]),
        "external_names": tuple(f"E{ax.e}" for ax in axes),
    }
