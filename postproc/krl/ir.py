"""The Program: a parsed KRL file, lossless.

A Program keeps the decoded source text and a flat sequence of statements, each
with its source span. Emitting an unmodified Program returns the source bytes.

Motions and point data are structured; every other statement is ``Verbatim``
(its kind and span only). Regular motions of CAM output (an inline aggregate of
numeric X..C / A1..A6, S, T, E1..E6 fields, an optional approximation, nothing
else) are not Python objects: they are rows of the columnar ``MotionTable``,
referenced from the statement sequence by ``MotionRows`` ranges. Both the
grammar and the fast path produce exactly this form.

Units are the file's: millimetres and degrees.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

import numpy as np

MOTION_KINDS = (
    "PTP", "LIN", "CIRC", "PTP_REL", "LIN_REL", "CIRC_REL",
    "SPTP", "SLIN", "SCIRC", "SPTP_REL", "SLIN_REL", "SCIRC_REL", "SPL",
)  # fmt: skip
APPROX_KINDS = ("", "C_PTP", "C_DIS", "C_VEL", "C_ORI", "C_SPL")

# Value slots of a MotionTable row. A Cartesian target uses X..C in slots 0-5, an
# axis target (E6AXIS / AXIS) A1..A6 there; E1..E6 are slots 6-11 in both.
CART_FIELDS = ("X", "Y", "Z", "A", "B", "C")
AXIS_FIELDS = ("A1", "A2", "A3", "A4", "A5", "A6")
EXT_FIELDS = ("E1", "E2", "E3", "E4", "E5", "E6")
N_SLOTS = 12
MASK_S = 1 << 12
MASK_T = 1 << 13
MASK_AXIS = 1 << 14  # the slots 0-5 hold A1..A6

# Formats in which S and T were written, kept per row so a rewrite uses the same.
ST_DECIMAL = 0
ST_BINARY = 1
ST_MAX = 32767  # S and T are stored as int16; larger values stay structured Motions


@dataclass(frozen=True)
class Span:
    """Where a statement stands: 1-based line and column, 0-based char offsets [start, end)."""

    line: int
    column: int
    start: int
    end: int


@dataclass(frozen=True)
class Field:
    """One ``NAME value`` item of an aggregate; ``start``/``end`` locate the value text."""

    name: str  # upper case
    value: "Value"
    start: int
    end: int
    brackets: bool = False  # ``NAME[] "text"`` (CHAR array fields)


@dataclass(frozen=True)
class Aggregate:
    """``{TYPE: NAME value, ...}``: the optional type prefix and the fields in source order."""

    type_name: str | None
    fields: tuple[Field, ...]

    def get(self, name: str) -> "Value | None":
        key = name.upper()
        for item in self.fields:
            if item.name == key:
                return item.value
        return None

    def numbers(self) -> dict[str, float]:
        """The numeric fields (``S`` and ``T`` as integers in float form)."""
        out: dict[str, float] = {}
        for item in self.fields:
            if isinstance(item.value, (int, float)) and not isinstance(item.value, bool):
                out[item.name] = float(item.value)
            elif isinstance(item.value, BitString):
                out[item.name] = float(item.value.value)
        return out


@dataclass(frozen=True)
class BitString:
    """A ``'B010'`` or ``'H1F'`` literal; ``value`` is its integer."""

    text: str
    value: int


@dataclass(frozen=True)
class EnumValue:
    """``#NAME``."""

    name: str  # upper case, without '#'


@dataclass(frozen=True)
class Expr:
    """An expression that is not a literal, kept as source text (``XP1``, ``$POS_ACT``, ``P1:{X 10}``)."""

    text: str
    start: int
    end: int


Value = Union[float, int, bool, str, BitString, EnumValue, Aggregate, Expr]


@dataclass(frozen=True)
class Verbatim:
    """A statement postproc keeps as it is: ``kind`` names it (``def``, ``if``, ``call``, ...)."""

    kind: str
    span: Span
    name: str = ""  # the callee of a call, the module name of def/defdat, ...


@dataclass(frozen=True)
class Assignment:
    """``target = value``; ``target`` is the source text of the left side, upper case, no blanks."""

    target: str
    value: Value
    span: Span
    value_start: int
    value_end: int


@dataclass(frozen=True)
class Declaration:
    """``DECL [GLOBAL] [CONST] TYPE name[dims] = value, ...`` (one statement, several items)."""

    type_name: str  # upper case
    items: tuple["DeclItem", ...]
    span: Span
    is_global: bool = False
    is_const: bool = False


@dataclass(frozen=True)
class DeclItem:
    name: str  # as written
    dims: str  # "" or the bracket text, e.g. "[14]"
    value: Value | None
    value_start: int = -1
    value_end: int = -1


@dataclass(frozen=True)
class Motion:
    """A motion the table does not hold: references (``PTP XP1``), CIRC with its auxiliary
    point and CA, WITH clauses, several approximations, relative frames (``#TOOL``)."""

    kind: str  # one of MOTION_KINDS
    targets: tuple[Value, ...]  # CIRC: (auxiliary, end); others: (target,)
    span: Span
    circ_angle: Value | None = None
    approx: tuple[str, ...] = ()
    rel_frame: str | None = None  # "TOOL" or "BASE" for *_REL motions with #TOOL / #BASE
    with_params: tuple[tuple[str, Expr], ...] = ()

    @property
    def target(self) -> Value:
        return self.targets[-1]

    @property
    def aux(self) -> Value | None:
        return self.targets[0] if len(self.targets) > 1 else None


@dataclass(frozen=True)
class MotionRows:
    """Rows ``[first, stop)`` of the Program's MotionTable, consecutive in the source."""

    first: int
    stop: int


Statement = Union[Verbatim, Assignment, Declaration, Motion, MotionRows]


@dataclass(frozen=True, eq=False)
class MotionTable:
    """Regular motions, columnar. All arrays have one entry per motion, in source order.

    - ``line`` (N,) int32: 1-based source line; ``start``/``end`` (N,) int64: char span of the
      statement (keyword to the end of the approximation, comment excluded).
    - ``kind`` (N,) int8: index into MOTION_KINDS; ``approx`` (N,) int8: index into APPROX_KINDS.
    - ``mask`` (N,) uint16: bit i set when slot i was written; MASK_S, MASK_T, MASK_AXIS.
    - ``values`` (N, 12) float64: slot values in mm and degrees, NaN where absent.
    - ``status``, ``turn`` (N,) int16: S and T, -1 where absent; ``st_format`` (N,) int8 bit 0 for S,
      bit 1 for T set when written binary (``'B010'``).
    """

    line: np.ndarray
    start: np.ndarray
    end: np.ndarray
    kind: np.ndarray
    approx: np.ndarray
    mask: np.ndarray
    values: np.ndarray
    status: np.ndarray
    turn: np.ndarray
    st_format: np.ndarray

    def __len__(self) -> int:
        return int(self.line.shape[0])

    @property
    def nbytes(self) -> int:
        return sum(getattr(self, name).nbytes for name in _TABLE_COLUMNS)

    @staticmethod
    def empty() -> "MotionTable":
        return MotionTable.from_columns(*(np.zeros(0) for _ in range(len(_TABLE_COLUMNS) - 1)), values=None)

    @staticmethod
    def from_columns(line, start, end, kind, approx, mask, status, turn, st_format, values=None) -> "MotionTable":
        n = len(line)
        if values is None:
            values = np.full((n, N_SLOTS), np.nan)
        return MotionTable(
            line=np.asarray(line, dtype=np.int32),
            start=np.asarray(start, dtype=np.int64),
            end=np.asarray(end, dtype=np.int64),
            kind=np.asarray(kind, dtype=np.int8),
            approx=np.asarray(approx, dtype=np.int8),
            mask=np.asarray(mask, dtype=np.uint16),
            values=np.asarray(values, dtype=np.float64).reshape(n, N_SLOTS),
            status=np.asarray(status, dtype=np.int16),
            turn=np.asarray(turn, dtype=np.int16),
            st_format=np.asarray(st_format, dtype=np.int8),
        )

    @staticmethod
    def concat(tables: "list[MotionTable]") -> "MotionTable":
        if not tables:
            return MotionTable.empty()
        return MotionTable(**{name: np.concatenate([getattr(t, name) for t in tables]) for name in _TABLE_COLUMNS})

    def take(self, rows: np.ndarray) -> "MotionTable":
        return MotionTable(**{name: getattr(self, name)[rows] for name in _TABLE_COLUMNS})

    def equals(self, other: "MotionTable") -> bool:
        """Exact equality of every column (NaN equal to NaN)."""
        for name in _TABLE_COLUMNS:
            a, b = getattr(self, name), getattr(other, name)
            if a.shape != b.shape or a.dtype != b.dtype:
                return False
            if not np.array_equal(a, b, equal_nan=a.dtype.kind == "f"):
                return False
        return True


_TABLE_COLUMNS = ("line", "start", "end", "kind", "approx", "mask", "status", "turn", "st_format", "values")


@dataclass(frozen=True, eq=False)
class Program:
    """A parsed KRL file.

    ``text`` is the decoded source (``encoding`` says how to get the bytes back, see
    ``postproc.krl.source``); ``statements`` the flat statement sequence in source order
    (block keywords such as IF / ENDIF are Verbatim statements of their own);
    ``motions`` the table of regular motions.
    """

    path: str
    text: str
    encoding: str
    statements: tuple[Statement, ...]
    motions: MotionTable = field(default_factory=MotionTable.empty)

    def iter_motions(self):
        """Every motion in source order: ``Motion`` objects and ``(table, row)`` pairs."""
        for st in self.statements:
            if isinstance(st, MotionRows):
                for row in range(st.first, st.stop):
                    yield (self.motions, row)
            elif isinstance(st, Motion):
                yield st

    def motion_count(self) -> int:
        return len(self.motions) + sum(isinstance(s, Motion) for s in self.statements)

    def same_ir(self, other: "Program") -> bool:
        """The two Programs are the same IR: statements equal, tables equal column by column."""
        return self.text == other.text and self.statements == other.statements and self.motions.equals(other.motions)
