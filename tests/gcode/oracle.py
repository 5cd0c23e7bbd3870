"""LinuxCNC's standalone interpreter ``rs274`` (Debian package linuxcnc-uspace) as a test
oracle: run a program, read the canonical calls it prints.

rs274 prints STRAIGHT_TRAVERSE / STRAIGHT_FEED (X Y Z A B C) and ARC_FEED (first end,
second end, first centre, second centre, rotation, axis end, A B C) in program
coordinates and units, with 4 decimals. Its tool table is in inches.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

RS274 = shutil.which("rs274")
_CALL = re.compile(r"^\s*\d+\s+N\S*\s+([A-Z_0-9]+)\((.*)\)\s*$")
ARC_AXES = {"CANON_PLANE_XY": (0, 1, 2), "CANON_PLANE_XZ": (2, 0, 1), "CANON_PLANE_YZ": (1, 2, 0)}


@dataclass
class Canon:
    """What rs274 printed: motions (kind, end (6,), centre (first, second) or None, rotation,
    plane index, feed in program units / min, inch), dwells, tool length offsets, the error."""

    motions: list = field(default_factory=list)
    dwells: list = field(default_factory=list)
    tool_offsets: list = field(default_factory=list)
    error: str | None = None
    accepted: bool = True


def run_rs274(path: str | Path, tool_table: str | Path | None = None, timeout: float = 60.0) -> Canon:
    args = [RS274, "-g"] + (["-t", str(tool_table)] if tool_table else []) + [str(path)]
    proc = subprocess.run(args, check=False, capture_output=True, text=True, timeout=timeout, errors="replace")
    canon = Canon()
    plane = (0, 1, 2)
    feed = 0.0
    feed_mode = 0
    inch = False
    lines = proc.stdout.splitlines()
    for k, line in enumerate(lines):
        m = _CALL.match(line)
        if not m:
            continue
        name, args_text = m.group(1), m.group(2)
        if name == "USE_LENGTH_UNITS":
            inch = "INCHES" in args_text
        elif name == "SELECT_PLANE":
            plane = ARC_AXES.get(args_text.strip(), plane)
        elif name == "SET_FEED_RATE":
            feed = float(args_text)
        elif name == "SET_FEED_MODE":
            feed_mode = int(args_text.split(",")[-1])
        elif name in ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED"):
            v = [float(x) for x in args_text.split(",")]
            canon.motions.append((0 if name == "STRAIGHT_TRAVERSE" else 1, v[:6], None, 0, plane, feed if feed_mode == 0 else None, inch))
        elif name == "ARC_FEED":
            v = [float(x) for x in args_text.split(",")]
            end = [0.0] * 6
            a, b, n = plane
            end[a], end[b], end[n] = v[0], v[1], v[5]
            end[3:] = v[6:9]
            canon.motions.append((2, end, (v[2], v[3]), int(v[4]), plane, feed if feed_mode == 0 else None, inch))
        elif name == "DWELL":
            canon.dwells.append(float(args_text))
        elif name == "USE_TOOL_LENGTH_OFFSET":
            canon.tool_offsets.append(float(args_text.split(",")[0].split()[2]))
    # stderr: "executing", then on an error its message and the offending line
    other = [ln.strip() for ln in proc.stderr.splitlines() if ln.strip() and ln.strip() != "executing"]
    # the message, then the offending line; a file without M2 / % at its end is complete
    if proc.returncode != 0 and other and "ended with no percent sign or program end" not in other[0]:
        canon.error = other[0]
        canon.accepted = False
    return canon
