"""The interpreted G-code toolpath: numpy arrays over its N motion end points, plus the
non-motion events between them.

Coordinates are **machine coordinates of the controlled point (the tool tip)** in
millimetres and degrees: the program's coordinates plus the active work offset (G54 ..
G59.3) and G92 offset, so a program that switches work offsets stays one consistent
path. With no offsets given they equal the program's own coordinates. LinuxCNC's
canonical calls (``rs274``) print program coordinates in program units; ``program_xyz``
converts back.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MOTION_NAMES = ("G0", "G1", "G2", "G3")
RAPID, LINEAR, CW, CCW = 0, 1, 2, 3


@dataclass(frozen=True)
class Event:
    """Something that happens between motions: before motion ``index`` (0 .. N).

    ``kind``: comment, message, spindle (value: rpm, data: 'cw'/'ccw'/'off'), speed (rpm),
    coolant (data: 'mist'/'flood'/'off'), tool_select, tool_change (value: tool), tool_offset
    (data: (x, y, z) mm), dwell (value: s), stop (data: 'M0'/'M1'/'M60'), end (M2/M30/%),
    output (data: (code, P, Q, E, L)), mcode (data: (code, {letter: value})), path (data:
    ('G61'|'G61.1'|'G64', P mm or None)), rapid_override etc. ``text``: what the program wrote."""

    index: int
    line: int
    kind: str
    value: float | None = None
    data: object = None
    text: str = ""


@dataclass(frozen=True, eq=False)
class GcodeToolpath:
    """- ``line`` (N,) int64: source line; ``motion`` (N,) int8: 0 G0, 1 G1, 2 G2, 3 G3.
    - ``end`` (N, 6): X, Y, Z mm, A, B, C deg, machine coordinates of the tool tip.
    - ``centre`` (N, 3) mm: arc centre (in the arc's plane; the normal coordinate is the
      start's), NaN for lines; ``turns`` (N,) int32: LinuxCNC's ARC_FEED rotation (+n
      counter-clockwise, -n clockwise about the plane normal, n - 1 extra full turns), 0 for
      lines; ``plane`` (N,) int8: 0 XY, 1 XZ, 2 YZ.
    - ``feed`` (N,) mm/min, NaN for G0 (G93 inverse time and G95 per revolution are
      converted per block); ``tool_length`` (N, 3) mm: the tool length offset in force.
    - ``tool_axis`` (N, 3) or None: tool-axis vectors written by the program (machines with
      ``tool_vector``), NaN where none.
    - ``start`` (6,): where the machine is before the first motion.
    - ``uvw`` (N, 3) mm or None: the U V W axes (machine coordinates), when the machine
      definition maps one of them to an external axis; ``uvw_start`` (3,) before the first motion.
    - ``events``: non-motion blocks in order; ``origins``: (index, origin (6,) mm, inch)
      from motion ``index`` on (the work + G92 offset and units in force, for comparing
      with program coordinates).
    """

    path: str
    line: np.ndarray
    motion: np.ndarray
    end: np.ndarray
    centre: np.ndarray
    turns: np.ndarray
    plane: np.ndarray
    feed: np.ndarray
    tool_length: np.ndarray
    tool_axis: np.ndarray | None
    start: np.ndarray
    events: tuple[Event, ...] = ()
    origins: tuple[tuple[int, np.ndarray, bool], ...] = ()
    dialect: str = "linuxcnc"
    warnings: tuple[tuple[int, str], ...] = field(default_factory=tuple)
    uvw: np.ndarray | None = None
    uvw_start: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.line.shape[0])

    @property
    def starts(self) -> np.ndarray:
        """(N, 6) the start of each motion (the previous end; ``start`` for the first)."""
        if len(self) == 0:
            return np.zeros((0, 6))
        return np.vstack([self.start[None, :], self.end[:-1]])

    @property
    def starts_uvw(self) -> np.ndarray | None:
        """(N, 3) U V W at the start of each motion, or None."""
        if self.uvw is None:
            return None
        start = self.uvw_start if self.uvw_start is not None else np.zeros(3)
        return np.vstack([start[None, :], self.uvw[:-1]]) if len(self) else np.zeros((0, 3))

    def program_xyz(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 6) end points in program coordinates and units (as rs274 prints them), and
        (N,) bool: inch."""
        out = self.end.copy()
        inch = np.zeros(len(self), bool)
        marks = list(self.origins)
        for k, (index, origin, is_inch) in enumerate(marks):
            stop = marks[k + 1][0] if k + 1 < len(marks) else len(self)
            sl = slice(index, stop)
            out[sl] -= origin
            if is_inch:
                out[sl, :3] /= 25.4
            inch[sl] = is_inch
        return out, inch
