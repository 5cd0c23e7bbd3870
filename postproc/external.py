"""External axes: a linear track under the robot and turntables under the workpiece.

Declared in the cell file (``postproc.toml`` or ``--cell``)::

    [[external_axes]]
    kind = "track"              # the robot rides on it: ROBROOT moves along `direction`
    e = 1                       # which E value of the targets drives it (E1..E6)
    direction = [1, 0, 0]       # unit vector in WORLD
    zero = [0, 0, 0, 0, 0, 0]   # ROBROOT in WORLD at E = 0: X, Y, Z mm, A, B, C deg
    limits = [0, 4000]          # mm
    speed = 1500                # mm/s
    accel = 2000                # mm/s²
    error_table = [[0, 0, 0, 0], [4000, 0.05, -0.02, 0.0]]   # optional: E mm -> dx, dy, dz mm of ROBROOT

    [[external_axes]]
    kind = "turntable"          # the workpiece turns on it: BASE turns with E (KUKA's coupled BASE)
    e = 2
    point = [2400, 0, 600]      # a point on the rotation axis, WORLD mm
    axis = [0, 0, 1]            # axis direction in WORLD (right-handed, positive E turns about it)
    limits = [-360, 360]        # deg
    speed = 90                  # deg/s
    accel = 180                 # deg/s²
    flange = [2400, 0, 600, 0, 0, 0]   # optional: the table's flange frame in WORLD at E = 0
                                       # (default: at `point`, WORLD's axes); KUKA's coupled
                                       # ``$BASE = EK(root, mech_type, frame)`` gives the BASE
                                       # as `frame` on this flange (the last turntable listed)

Frames: with external axes the program's BASE is in WORLD at E = 0 of every turntable;
``flange2robot = ROBROOT(E)⁻¹ · TABLES(E) · BASE · target · TOOL⁻¹``. Joint targets
(``PTP {A1 ...}``) are in robot coordinates and do not move with the axes. Every
Cartesian target must give the E values the cell uses, else an error names its line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from postproc.errors import InputError
from postproc.kinematics.frames import invert_transforms, pose_from_xyzabc

_TRACK_KEYS = {"kind", "e", "direction", "zero", "limits", "speed", "accel", "error_table", "name"}
_TABLE_KEYS = {"kind", "e", "point", "axis", "limits", "speed", "accel", "name", "flange"}


@dataclass(frozen=True)
class ExternalAxis:
    """One external axis: ``kind`` 'track' (mm) or 'turntable' (deg), its E index (1..6)."""

    kind: str
    e: int
    name: str
    limits: tuple[float, float]
    speed: float
    accel: float
    direction: tuple[float, float, float] = (1.0, 0.0, 0.0)
    zero: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    error_table: tuple[tuple[float, float, float, float], ...] = ()
    flange: tuple[float, ...] | None = None  # turntable: its flange frame in WORLD at E = 0 (X..C mm, deg)


def _vec(where: str, key: str, value, n: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise InputError(f"{where}: {key}: expected {n} numbers, got {value!r}")
    return tuple(float(v) for v in value)


def _num(where: str, key: str, value, positive: bool = True) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or (positive and value <= 0):
        raise InputError(f"{where}: {key}: expected a {'positive ' if positive else ''}number, got {value!r}")
    return float(value)


def parse_external_axes(entries, source: str) -> tuple[ExternalAxis, ...]:
    """The ``[[external_axes]]`` tables of a cell file, validated."""
    if not isinstance(entries, list):
        raise InputError(f"{source}: external_axes: expected a list of tables ([[external_axes]])")
    axes: list[ExternalAxis] = []
    used: set[int] = set()
    for k, entry in enumerate(entries):
        where = f"{source}: external_axes[{k}]"
        if not isinstance(entry, dict):
            raise InputError(f"{where}: expected a table")
        kind = entry.get("kind")
        if kind not in ("track", "turntable"):
            raise InputError(f"{where}: kind: expected 'track' or 'turntable', got {kind!r}")
        allowed = _TRACK_KEYS if kind == "track" else _TABLE_KEYS
        for key in entry:
            if key not in allowed:
                raise InputError(f"{where}: {key}: unknown key for a {kind} (known: {', '.join(sorted(allowed))})")
        for key in ("e", "limits", "speed", "accel") + (("direction",) if kind == "track" else ("point", "axis")):
            if key not in entry:
                raise InputError(f"{where}: {key}: missing")
        e = entry["e"]
        if not isinstance(e, int) or isinstance(e, bool) or not 1 <= e <= 6:
            raise InputError(f"{where}: e: expected an integer 1..6 (E1..E6), got {e!r}")
        if e in used:
            raise InputError(f"{where}: e: E{e} is used by two external axes")
        used.add(e)
        limits = _vec(where, "limits", entry["limits"], 2)
        if limits[0] >= limits[1]:
            raise InputError(f"{where}: limits: the lower limit must be below the upper one")
        common = dict(kind=kind, e=e, name=str(entry.get("name", f"E{e}")), limits=limits,
                      speed=_num(where, "speed", entry["speed"]), accel=_num(where, "accel", entry["accel"]))
        if kind == "track":
            d = np.array(_vec(where, "direction", entry["direction"], 3))
            if np.linalg.norm(d) < 1e-9:
                raise InputError(f"{where}: direction: must not be zero")
            table = ()
            if "error_table" in entry:
                rows = entry["error_table"]
                if not isinstance(rows, list) or len(rows) < 2:
                    raise InputError(f"{where}: error_table: expected at least two rows [E, dx, dy, dz]")
                table = tuple(_vec(where, f"error_table[{i}]", r, 4) for i, r in enumerate(rows))
                if any(b[0] <= a[0] for a, b in zip(table, table[1:])):
                    raise InputError(f"{where}: error_table: E values must increase")
            axes.append(ExternalAxis(**common, direction=tuple(d / np.linalg.norm(d)),
                                     zero=_vec(where, "zero", entry.get("zero", [0, 0, 0, 0, 0, 0]), 6), error_table=table))
        else:
            a = np.array(_vec(where, "axis", entry["axis"], 3))
            if np.linalg.norm(a) < 1e-9:
                raise InputError(f"{where}: axis: must not be zero")
            flange = _vec(where, "flange", entry["flange"], 6) if "flange" in entry else None
            axes.append(ExternalAxis(**common, point=_vec(where, "point", entry["point"], 3), axis=tuple(a / np.linalg.norm(a)),
                                     flange=flange))
    if sum(a.kind == "track" for a in axes) > 1:
        raise InputError(f"{source}: external_axes: one track at most carries the robot")
    return tuple(axes)


def _rotation_about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) about a unit axis by angles (N,) rad (Rodrigues)."""
    x, y, z = axis
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3)[None] + s * K[None] + (1 - c) * (K @ K)[None]


def robroot(axes: tuple[ExternalAxis, ...], e_values: np.ndarray) -> np.ndarray:
    """ROBROOT in WORLD (N, 4, 4) for E values (N, 6); identity without a track."""
    n = e_values.shape[0]
    out = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    for ax in axes:
        if ax.kind != "track":
            continue
        v = e_values[:, ax.e - 1]
        out = np.broadcast_to(pose_from_xyzabc(np.array(ax.zero)), (n, 4, 4)).copy()
        out[:, :3, 3] += v[:, None] * np.array(ax.direction)[None, :]
        if ax.error_table:
            t = np.array(ax.error_table)
            for j in range(3):
                out[:, j, 3] += np.interp(v, t[:, 0], t[:, 1 + j])
    return out


def tables(axes: tuple[ExternalAxis, ...], e_values: np.ndarray) -> np.ndarray:
    """The motion of the turntables (N, 4, 4) in WORLD: what a BASE on them is moved by."""
    n = e_values.shape[0]
    out = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    for ax in axes:
        if ax.kind != "turntable":
            continue
        R = _rotation_about(np.array(ax.axis), np.radians(e_values[:, ax.e - 1]))
        p = np.array(ax.point)
        T = np.zeros((n, 4, 4))
        T[:, :3, :3] = R
        T[:, :3, 3] = p - R @ p
        T[:, 3, 3] = 1.0
        out = T @ out
    return out


def place(axes: tuple[ExternalAxis, ...], flange_in_world: np.ndarray, e_values: np.ndarray) -> np.ndarray:
    """flange2robot (N, 4, 4) of flange poses given in WORLD at E = 0 of the tables."""
    return invert_transforms(robroot(axes, e_values)) @ tables(axes, e_values) @ flange_in_world


def unplace(axes: tuple[ExternalAxis, ...], flange2robot: np.ndarray, e_values: np.ndarray) -> np.ndarray:
    """The inverse of :func:`place`: flange poses (N, 4, 4) in WORLD at E = 0 of the tables
    from poses in the robot's base at E values (N, 6)."""
    return invert_transforms(tables(axes, e_values)) @ robroot(axes, e_values) @ flange2robot


def check_values(axes: tuple[ExternalAxis, ...], e_values: np.ndarray, lines: np.ndarray, cartesian: np.ndarray) -> list[tuple[int, str]]:
    """(line, message) for targets that lack an E value the cell uses, or exceed its limits."""
    out: list[tuple[int, str]] = []
    for ax in axes:
        v = e_values[:, ax.e - 1]
        missing = cartesian & np.isnan(v)
        if missing.any():
            out.append((int(lines[np.argmax(missing)]), f"the target gives no E{ax.e} ({ax.kind} {ax.name}): every target needs it in this cell"))
        outside = cartesian & ~np.isnan(v) & ((v < ax.limits[0]) | (v > ax.limits[1]))
        if outside.any():
            i = int(np.argmax(outside))
            unit = "mm" if ax.kind == "track" else "deg"
            out.append((int(lines[i]), f"E{ax.e} = {v[i]:g} {unit} is outside the {ax.kind}'s limits [{ax.limits[0]:g}, {ax.limits[1]:g}]"))
    return out


def coupled_base(axes: tuple[ExternalAxis, ...], frame_xyzabc: np.ndarray) -> np.ndarray:
    """BASE in WORLD at E = 0 (X..C, mm and deg) of ``$BASE = EK(root, mech_type, frame)``:
    ``frame`` on the flange of the turntable that carries the workpiece (the last one listed).
    Raises ValueError when the cell has no turntable."""
    from postproc.kinematics.frames import xyzabc_from_pose

    tables_ = [a for a in axes if a.kind == "turntable"]
    if not tables_:
        raise ValueError("no turntable")
    table = tables_[-1]
    flange = np.array(table.flange) if table.flange is not None else np.r_[table.point, 0.0, 0.0, 0.0]
    return xyzabc_from_pose(pose_from_xyzabc(flange) @ pose_from_xyzabc(np.asarray(frame_xyzabc, dtype=np.float64)))
