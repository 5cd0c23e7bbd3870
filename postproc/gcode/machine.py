"""Machine definitions: what the rotary axes A, B, C of a 4- or 5-axis program turn.

A CNC program for a machine with rotary axes says where the machine's axes go; a robot
needs the tool tip and the tool direction in the workpiece frame. The machine definition
(TOML, docs/gcode.md, samples/gcode/*.toml) gives the kinematics that connect the two:

    name = "XYZAC trunnion table"
    tcp = false                  # X Y Z are machine coordinates (no TCP / RTCP in the control)
    tool_axis = [0, 0, 1]        # the tool direction at zero angles, from the tip to the spindle
    orientation = "minimal"      # or "machine"

    [[table]]                    # axes that turn the workpiece, from the machine bed outwards
    word = "A"                   # the G-code word
    axis = [1, 0, 0]             # rotation axis (machine frame; positive angles turn right-handed)
    pivot = [0, 0, 0]            # a point on the axis, machine coordinates (mm)

    [[table]]
    word = "C"
    axis = [0, 0, 1]
    pivot = [0, 0, 0]

    [[head]]                     # axes that turn the tool, from the machine ram outwards
    word = "B"
    axis = [0, 1, 0]
    pivot = [0, 0, 150]          # from the tool tip at zero angles to a point on the axis (mm)

With the table angles T(θ) (workpiece -> machine) and head angles H(θ) (tool -> ram):

- ``tcp = false``: the tool tip in the machine frame is ``XYZ + H(θ)·0`` (the head swings
  the tip about its pivots), in the workpiece frame ``T(θ)⁻¹·tip``;
- ``tcp = true``: X Y Z already are the tool tip in the workpiece frame (CAM output for a
  control with tool centre point management, LinuxCNC M428, Fanuc G43.4);
- the tool direction in the workpiece frame is ``R_T(θ)⁻¹·R_H(θ)·tool_axis``.

The robot target turns the default orientation (the one a 3-axis program gets) with the
tool: ``orientation = "minimal"`` by the smallest rotation that takes the zero-angle tool
direction to the new one (a spindle is symmetric about its axis, so the wrist does not
spin with a C table), ``"machine"`` by the machine's full rotation.

``tool_vector = true``: the program writes the tool direction as I J K on G0 / G1 (in the
workpiece frame, from the tip to the spindle) instead of rotary angles.

External axes: a G-code word that is not a rotary axis of the machine may drive an
external axis of the robot cell (a linear track, a turntable; ``[[external_axes]]`` of
the cell file, postproc/external.py)::

    [[external]]
    word = "U"                   # U, V, W (linear: G20/G21 apply) or A, B, C (degrees)
    e = 1                        # E1..E6 of the KRL targets
    scale = 1.0                  # E = scale * word + offset (mm for a track, deg for a turntable)
    offset = 0.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from postproc.errors import InputError
from postproc.tomlreader import load_toml


@dataclass(frozen=True)
class RotaryAxis:
    word: str  # 'a', 'b' or 'c'
    axis: tuple[float, float, float]  # unit vector
    pivot: tuple[float, float, float]  # mm


@dataclass(frozen=True)
class ExternalWord:
    """A G-code word that drives the external axis E``e``: E = scale * value + offset."""

    word: str  # 'u', 'v', 'w' (mm) or 'a', 'b', 'c' (deg)
    e: int  # 1..6
    scale: float = 1.0
    offset: float = 0.0
    key: str = ""  # where it is defined: "external[0]"


LINEAR_WORDS = "uvw"


@dataclass(frozen=True)
class Machine:
    name: str
    tcp: bool = False
    tool_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    table: tuple[RotaryAxis, ...] = ()
    head: tuple[RotaryAxis, ...] = ()
    orientation: str = "minimal"
    tool_vector: bool = False
    source: str = ""
    external: tuple[ExternalWord, ...] = ()

    @property
    def words(self) -> str:
        """The rotary words of the machine's table and head chains."""
        return "".join(ax.word for ax in self.table + self.head)

    @property
    def linear_words(self) -> str:
        """The U V W words the machine maps to external axes (the interpreter accepts them)."""
        return "".join(x.word for x in self.external if x.word in LINEAR_WORDS)


THREE_AXIS = Machine("3-axis (no rotary axes)", source="built in")


def _fail(source: str, message: str) -> InputError:
    return InputError(f"{source}: {message}")


def _vec(source: str, where: str, value, unit: bool) -> tuple[float, float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise _fail(source, f"{where} must be a list of three numbers")
    try:
        v = [float(x) for x in value]
    except (TypeError, ValueError):
        raise _fail(source, f"{where} must be a list of three numbers") from None
    if not all(math.isfinite(x) and abs(x) < 1e7 for x in v):
        raise _fail(source, f"{where} must hold finite numbers")
    if unit:
        n = math.sqrt(sum(x * x for x in v))
        if n < 1e-9:
            raise _fail(source, f"{where} must not be the zero vector")
        v = [x / n for x in v]
    return (v[0], v[1], v[2])


def machine_from_dict(data: dict, source: str = "machine definition") -> Machine:
    """A Machine from the parsed TOML; raises InputError naming the key that is wrong."""
    known = {"name", "tcp", "tool_axis", "table", "head", "orientation", "tool_vector", "external"}
    for key in data:
        if key not in known:
            raise _fail(source, f"unknown key {key!r} (known: {', '.join(sorted(known))})")
    name = str(data.get("name", Path(source).stem))
    tcp = data.get("tcp", False)
    if not isinstance(tcp, bool):
        raise _fail(source, "tcp must be true or false")
    tool_vector = data.get("tool_vector", False)
    if not isinstance(tool_vector, bool):
        raise _fail(source, "tool_vector must be true or false")
    orientation = data.get("orientation", "minimal")
    if orientation not in ("minimal", "machine"):
        raise _fail(source, "orientation must be \"minimal\" or \"machine\"")
    tool_axis = _vec(source, "tool_axis", data.get("tool_axis", [0, 0, 1]), True)
    seen: set[str] = set()
    chains = []
    for part in ("table", "head"):
        entries = data.get(part, [])
        if not isinstance(entries, list):
            raise _fail(source, f"{part} must be an array of tables ([[{part}]])")
        axes = []
        for k, entry in enumerate(entries):
            where = f"{part}[{k}]"
            if not isinstance(entry, dict):
                raise _fail(source, f"{where} must be a table")
            for key in entry:
                if key not in ("word", "axis", "pivot"):
                    raise _fail(source, f"{where}: unknown key {key!r} (known: word, axis, pivot)")
            word = str(entry.get("word", "")).lower()
            if word not in ("a", "b", "c"):
                raise _fail(source, f"{where}.word must be A, B or C")
            if word in seen:
                raise _fail(source, f"{where}: the word {word.upper()} is given twice")
            seen.add(word)
            axes.append(RotaryAxis(word, _vec(source, f"{where}.axis", entry.get("axis"), True),
                                   _vec(source, f"{where}.pivot", entry.get("pivot", [0, 0, 0]), False)))
        chains.append(tuple(axes))
    if tool_vector and (chains[0] or chains[1]):
        raise _fail(source, "tool_vector = true gives the tool direction directly: list no rotary axes")
    external = _external(source, data.get("external", []), seen)
    return Machine(name, tcp, tool_axis, chains[0], chains[1], orientation, tool_vector, source, external)


def _number(source: str, where: str, value) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or abs(value) >= 1e7:
        raise _fail(source, f"{where} must be a finite number, got {value!r}")
    return float(value)


def _external(source: str, entries, rotary: set[str]) -> tuple[ExternalWord, ...]:
    """The ``[[external]]`` tables: G-code words that drive external axes E1..E6."""
    if not isinstance(entries, list):
        raise _fail(source, "external must be an array of tables ([[external]])")
    out: list[ExternalWord] = []
    words: dict[str, str] = {}
    es: dict[int, str] = {}
    for k, entry in enumerate(entries):
        where = f"external[{k}]"
        if not isinstance(entry, dict):
            raise _fail(source, f"{where} must be a table")
        for key in entry:
            if key not in ("word", "e", "scale", "offset"):
                raise _fail(source, f"{where}: unknown key {key!r} (known: word, e, scale, offset)")
        if "word" not in entry:
            raise _fail(source, f"{where}.word is missing (U, V, W, or an A, B, C the machine does not turn)")
        word = entry["word"]
        if not isinstance(word, str) or word.lower() not in ("u", "v", "w", "a", "b", "c"):
            raise _fail(source, f"{where}.word must be U, V, W, A, B or C, got {word!r}")
        word = word.lower()
        if word in rotary:
            raise _fail(source, f"{where}.word: {word.upper()} is a rotary axis of this machine ([[table]] / [[head]]); "
                                "it cannot also drive an external axis")
        if word in words:
            raise _fail(source, f"{where}.word: {word.upper()} is given twice (also in {words[word]})")
        words[word] = where
        if "e" not in entry:
            raise _fail(source, f"{where}.e is missing (1..6: the external axis E1..E6 of the cell)")
        e = entry["e"]
        if not isinstance(e, int) or isinstance(e, bool) or not 1 <= e <= 6:
            raise _fail(source, f"{where}.e must be an integer 1..6 (E1..E6), got {e!r}")
        if e in es:
            raise _fail(source, f"{where}.e: E{e} is driven by two words (also in {es[e]})")
        es[e] = where
        scale = _number(source, f"{where}.scale", entry.get("scale", 1.0))
        if scale == 0.0:
            raise _fail(source, f"{where}.scale must not be 0")
        offset = _number(source, f"{where}.offset", entry.get("offset", 0.0))
        out.append(ExternalWord(word, e, scale, offset, where))
    return tuple(out)


def load_machine(spec) -> Machine:
    """A Machine from a TOML file path, a dict, or a Machine (returned as is)."""
    if spec is None:
        return THREE_AXIS
    if isinstance(spec, Machine):
        return spec
    if isinstance(spec, dict):
        return machine_from_dict(spec)
    path = Path(spec)
    data = load_toml(path, what="the machine definition")
    return machine_from_dict(data, str(spec))


# ---------------------------------------------------------------- kinematics


def _rotations(axis: tuple[float, float, float], angles_deg: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations about the unit ``axis`` by ``angles_deg`` (Rodrigues)."""
    k = np.asarray(axis)
    th = np.radians(angles_deg)
    c, s = np.cos(th), np.sin(th)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return (np.eye(3)[None] + s[:, None, None] * K[None] + (1 - c)[:, None, None] * (K @ K)[None])


def _chain(axes: tuple[RotaryAxis, ...], angles: dict[str, np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
    """(R (N, 3, 3), t (N, 3)) of the composed chain x -> R_1(x - p_1) + p_1 ... outer first."""
    R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    t = np.zeros((n, 3))
    for ax in axes:
        Ri = _rotations(ax.axis, angles[ax.word])
        p = np.asarray(ax.pivot)
        ti = p - Ri @ p
        # (R, t) ∘ (Ri, ti): x -> R (Ri x + ti) + t
        t = np.einsum("nij,nj->ni", R, np.broadcast_to(ti, (n, 3))) + t if ti.ndim == 1 else np.einsum("nij,nj->ni", R, ti) + t
        R = R @ Ri
    return R, t


def tool_in_workpiece(machine: Machine, ends: np.ndarray, tool_axis: np.ndarray | None = None):
    """Positions (N, 3) of the tool tip and tool directions (N, 3) in the workpiece frame,
    and the rotations (N, 3, 3) that take the zero-angle tool frame to the workpiece frame.

    ``ends`` (N, 6): X, Y, Z mm and A, B, C deg as the program gives them (machine
    coordinates); ``tool_axis`` (N, 3): directions written by the program (tool_vector)."""
    n = ends.shape[0]
    xyz = ends[:, :3]
    t0 = np.asarray(machine.tool_axis)
    if machine.tool_vector:
        if tool_axis is None:
            raise InputError("the machine reads tool-axis vectors (I J K) but the program has none")
        d = np.asarray(tool_axis, dtype=float)
        missing = np.isnan(d).any(axis=1)
        d = np.where(missing[:, None], t0, d)
        norm = np.linalg.norm(d, axis=1)
        if (norm < 1e-9).any():
            raise InputError("a tool-axis vector I J K is zero")
        d = d / norm[:, None]
        R = _align(np.broadcast_to(t0, (n, 3)), d)
        return xyz.copy(), d, R
    angles = {w: ends[:, 3 + "abc".index(w)] for w in "abc"}
    Rt, tt = _chain(machine.table, angles, n)
    Rh, th = _chain(machine.head, angles, n)
    if machine.tcp:
        pos = xyz.copy()
    else:
        tip = xyz + th  # the head swings the tip about its pivots (H(θ)·0 = th)
        RtT = np.swapaxes(Rt, 1, 2)
        pos = np.einsum("nij,nj->ni", RtT, tip - tt)
    Rw = np.swapaxes(Rt, 1, 2) @ Rh  # zero-angle tool frame -> workpiece
    d = Rw @ t0
    if machine.orientation == "minimal":
        Rw = _align(np.broadcast_to(t0, (n, 3)), d)
    return pos, d, Rw


def external_values(machine: Machine, ends: np.ndarray, uvw: np.ndarray | None) -> np.ndarray | None:
    """(N, 6) E1..E6 of the mapped external axes (NaN for the others), None when the machine
    maps none. ``ends`` (N, 6) X..C (A, B, C in degrees), ``uvw`` (N, 3) mm: E = scale * word + offset."""
    if not machine.external:
        return None
    out = np.full((ends.shape[0], 6), np.nan)
    for x in machine.external:
        if x.word in LINEAR_WORDS:
            values = uvw[:, LINEAR_WORDS.index(x.word)] if uvw is not None else np.zeros(ends.shape[0])
        else:
            values = ends[:, 3 + "abc".index(x.word)]
        out[:, x.e - 1] = x.scale * values + x.offset
    return out


def _align(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N, 3, 3) the smallest rotations taking unit vectors u to v."""
    axis = np.cross(u, v)
    s = np.linalg.norm(axis, axis=1)
    c = np.einsum("ni,ni->n", u, v)
    opposite = (s < 1e-12) & (c < 0)
    if opposite.any():
        raise InputError("the tool direction turns by 180 degrees from its zero-angle direction: "
                         "the smallest rotation is not defined (use orientation = \"machine\")")
    k = np.where(s[:, None] > 1e-15, axis / np.where(s > 1e-15, s, 1.0)[:, None], 0.0)
    K = np.zeros((len(u), 3, 3))
    K[:, 0, 1], K[:, 0, 2] = -k[:, 2], k[:, 1]
    K[:, 1, 0], K[:, 1, 2] = k[:, 2], -k[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -k[:, 1], k[:, 0]
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + s[:, None, None] * K + (1 - c)[:, None, None] * (K @ K)


__all__ = ["LINEAR_WORDS", "THREE_AXIS", "ExternalWord", "Machine", "RotaryAxis", "external_values", "load_machine", "machine_from_dict", "tool_in_workpiece"]
