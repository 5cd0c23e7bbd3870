"""report: the JSON report of a conversion, documented in docs/report.md.

Numbers are written with 6 decimals (mm and degrees); NaN becomes null.
"""

from __future__ import annotations

import json
import math

import numpy as np

from postproc.krl.ir import APPROX_KINDS, MOTION_KINDS
from postproc.toolpath import flag_names

REPORT_FORMAT = 1


def _r(x: float | None) -> float | None:
    if x is None:
        return None
    x = float(x)
    if not math.isfinite(x):
        return None
    return round(x, 6) + 0.0  # no -0.0 in the report


def _frame(frame) -> dict:
    return {"xyzabc": [_r(v) for v in frame.xyzabc], "source": frame.source}


def _min_margins(tp, chk) -> dict:
    """Smallest margins over the Cartesian motions (joint targets need no IK: not checked for
    singularities) and over all motions for the limits."""
    cart = ~tp.is_joint

    def least(values, mask):
        v = values[mask]
        v = v[np.isfinite(v)]
        return _r(v.min()) if v.size else None

    return {
        "wrist_deg": least(chk.wrist_deg, cart),
        "shoulder_mm": least(chk.shoulder_mm, cart),
        "elbow_deg": least(chk.elbow_deg, cart),
        "limit_deg": least(chk.limit_margin_deg, np.ones(len(tp), dtype=bool)),
    }


def build_report(result) -> dict:
    """The report of a ``postproc.pipeline.ConvertResult``."""
    tp = result.toolpath
    cfg = result.configuration
    chk = result.check
    robot = result.robot
    joints_deg = np.round(np.degrees(cfg.joints), 6)
    flags = chk.flags
    timing = result.timing
    # columns as Python lists once (no numpy scalar, no whole-array property, per motion)
    n = len(tp)
    is_joint = tp.is_joint.tolist()
    line, kind, approx = tp.line.tolist(), tp.kind.tolist(), tp.approx.tolist()
    target, joints = tp.target.tolist(), joints_deg.tolist()
    status, turn, branch = cfg.status.tolist(), cfg.turn.tolist(), cfg.branch.tolist()
    vel_cp, flag_bits = tp.vel_cp.tolist(), flags.tolist()
    wrist, shoulder, elbow, limit = (chk.wrist_deg.tolist(), chk.shoulder_mm.tolist(), chk.elbow_deg.tolist(),
                                     chk.limit_margin_deg.tolist())
    tool_id, base_id = tp.tool_id.tolist(), tp.base_id.tolist()
    correction = result.correction_mm.tolist() if result.correction_mm is not None else None
    clearance = result.clearance_mm.tolist() if result.clearance_mm is not None else None
    if timing is not None:
        time_s, achievable, limited = (np.asarray(timing.time_s).tolist(), np.asarray(timing.achievable_vel_cp).tolist(),
                                       np.asarray(timing.limited, dtype=bool).tolist())
    motions = []
    for i in range(n):
        m = {
            "line": line[i],
            "kind": MOTION_KINDS[kind[i]],
            "approx": APPROX_KINDS[approx[i]] or None,
            "target": None if is_joint[i] else [_r(v) for v in target[i]],
            "joints_deg": [None if not math.isfinite(v) else v + 0.0 for v in joints[i]],
            "status": status[i],
            "turn": turn[i],
            "branch": branch[i],
            "vel_cp": _r(vel_cp[i]),
            "flags": flag_names(flag_bits[i]),
            "margins": {
                "wrist_deg": _r(wrist[i]),
                "shoulder_mm": _r(shoulder[i]),
                "elbow_deg": _r(elbow[i]),
                "limit_deg": _r(limit[i]),
            },
            "tool": tool_id[i],
            "base": base_id[i],
        }
        if correction is not None:
            m["correction_mm"] = _r(correction[i])
        if clearance is not None:
            m["min_clearance_mm"] = _r(clearance[i])
        if timing is not None:
            m["time_s"] = _r(time_s[i])
            m["achievable_vel_cp"] = _r(achievable[i])
            m["limited"] = limited[i]
        motions.append(m)
    counts: dict[str, int] = {}
    for i in range(16):
        bit = 1 << i
        names = flag_names(bit)
        if names:
            counts[names[0]] = int(np.count_nonzero(flags & bit))
    problems = [
        {"line": p.line, "severity": "error" if p.error else "warning", "flag": (flag_names(p.flag) or ["other"])[0], "message": p.message}
        for p in result.problems
    ]
    return {
        "format": REPORT_FORMAT,
        "postproc": result.version,
        "program": result.program_path,
        "outputs": list(result.outputs),
        "robot": {"id": robot.id, "name": robot.name},
        "tools": [_frame(f) for f in tp.tools],
        "bases": [_frame(f) for f in tp.bases],
        "settings": result.settings_dict(),
        "calibration": result.calibration,
        "summary": {
            "status": result.status,
            "motions": len(tp),
            "samples_checked": int(chk.samples),
            "errors": sum(1 for p in result.problems if p.error),
            "warnings": sum(1 for p in result.problems if not p.error),
            "flags": counts,
            "min_margins": _min_margins(tp, chk),
        },
        "timing": None if timing is None else {
            "status": timing.status.value,
            "message": timing.message,
            "cycle_time_s": _r(timing.cycle_time_s),
            "limited_lines": sorted({int(tp.line[i]) for i in np.flatnonzero(timing.limited)}),
            "verified": bool(timing.verification.passed),
        },
        "problems": problems,
        "motions": motions,
    }


def report_json(result) -> str:
    """The report as text: indented, with one line per motion (large programs stay readable)."""
    doc = build_report(result)
    motions = doc.pop("motions")
    head = json.dumps(doc, indent=1)
    # one encoder call for all rows (its C path), then a line per motion: "},{" occurs only
    # between motions (the rows hold no list of objects and no free text)
    rows = ("  " + json.dumps(motions, separators=(",", ":"))[1:-1].replace("},{", "},\n  {")) if motions else ""
    return head[:-2] + ',\n "motions": [\n' + rows + ("\n" if rows else "") + " ]\n}\n"
