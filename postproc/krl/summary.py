"""Counts that describe a parsed Program: statements, motions by kind, declared points."""

from __future__ import annotations

from collections import Counter

import numpy as np

from postproc.krl.ir import MOTION_KINDS, Declaration, Motion, MotionRows, Program

POINT_TYPES = ("E6POS", "POS", "FRAME", "E6AXIS", "AXIS")


def summarize(program: Program) -> dict:
    """``{"file", "encoding", "lines", "statements", "motions": {kind: n}, "points": {type: n}}``.

    ``statements`` counts every statement, each regular motion row as one.
    """
    motions: Counter[str] = Counter()
    if len(program.motions):
        kinds, counts = np.unique(program.motions.kind, return_counts=True)
        for k, c in zip(kinds.tolist(), counts.tolist()):
            motions[MOTION_KINDS[k]] += c
    points: Counter[str] = Counter()
    n_statements = 0
    for st in program.statements:
        if isinstance(st, MotionRows):
            n_statements += st.stop - st.first
            continue
        n_statements += 1
        if isinstance(st, Motion):
            motions[st.kind] += 1
        elif isinstance(st, Declaration) and st.type_name in POINT_TYPES:
            points[st.type_name] += len(st.items)
    return {
        "file": program.path,
        "encoding": program.encoding,
        "lines": program.text.count("\n") + (0 if program.text.endswith("\n") or not program.text else 1),
        "statements": n_statements,
        "motions": dict(sorted(motions.items())),
        "points": dict(sorted(points.items())),
    }


def summary_line(summary: dict) -> str:
    motions = ", ".join(f"{k} {v}" for k, v in summary["motions"].items()) or "none"
    points = ", ".join(f"{k} {v}" for k, v in summary["points"].items()) or "none"
    return (
        f"{summary['file']}: {summary['statements']} statements, "
        f"motions: {motions}; declared points: {points}"
    )
