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
    aux = np.full((n, 3), np.nan)
    has_aux = np.isfinite(toolpath.aux).all(axis=1) & toolpath.continuous
    if has_aux.any():
        bases = np.array([pose_from_xyzabc(f.as_array()) for f in toolpath.bases])
        B = bases[toolpath.base_id[has_aux]]
        A = pose_from_xyzabc(toolpath.aux[has_aux])
        aux[has_aux] = (B @ A)[:, :3, 3]
    return {
        "tcp_positions": tcp,
        "vel_cp": toolpath.vel_cp,
        "continuous": toolpath.continuous,
        "lines": toolpath.line,
        "tool_offsets": tool_t,
        "cartesian": cartesian,
        "aux_positions": aux,
    }
