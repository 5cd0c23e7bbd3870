"""The parsed G-code program.

A ``GProgram`` holds the source text and its blocks in line order. Regular blocks of
CAM output (``G1 X.. Y.. Z.. F..``: motion G0 to G3 and the words X Y Z A B C I J K R E
F with plain numbers, nothing else) are not Python objects: they are rows of the
columnar ``WordTable``, referenced from ``items`` by ``Rows`` ranges. Every other line
is a ``Block`` with its words as expression trees (values are evaluated when the block
runs, since parameters change). The grammar and the fast path produce the same blocks:
``block_words`` / ``WordTable.row_words`` give both in one comparable form.

Values are in the program's units (mm or inch, degrees), as written.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# ---------------------------------------------------------------- expressions


@dataclass(frozen=True, slots=True)
class Num:
    value: float


@dataclass(frozen=True, slots=True)
class Param:
    """``#n``, ``#[expr]``, ``##n``: a numbered parameter; ``index`` an expression."""

    index: Node


@dataclass(frozen=True, slots=True)
class NamedParam:
    """``#<name>`` (lower case, blanks removed, as LinuxCNC stores it)."""

    name: str


@dataclass(frozen=True, slots=True)
class Neg:
    operand: Node


@dataclass(frozen=True, slots=True)
class BinOp:
    op: str  # '**' '*' '/' 'mod' '+' '-' 'eq' 'ne' 'gt' 'ge' 'lt' 'le' 'and' 'or' 'xor'
    left: Node
    right: Node


@dataclass(frozen=True, slots=True)
class Func:
    name: str  # abs acos asin cos exp fix fup ln round sin sqrt tan
    arg: Node


@dataclass(frozen=True, slots=True)
class Atan:
    y: Node
    x: Node


@dataclass(frozen=True, slots=True)
class Exists:
    name: str


Node = Num | Param | NamedParam | Neg | BinOp | Func | Atan | Exists

# ---------------------------------------------------------------- blocks


@dataclass(frozen=True, slots=True)
class Word:
    """``letter value``: ``letter`` lower case a..z (not n, o), '@' or '^'; ``column`` 1-based."""

    letter: str
    value: Node
    column: int


@dataclass(frozen=True, slots=True)
class Setting:
    """``#target = value`` (applied after the block's words are read, as LinuxCNC does)."""

    target: Node  # Param or NamedParam
    value: Node
    column: int


@dataclass(frozen=True, slots=True)
class Comment:
    text: str  # without the parentheses / the ';'
    column: int
    semicolon: bool = False


@dataclass(frozen=True, slots=True)
class OStatement:
    """An o-word line: ``o100 while [...]``, ``o<name> call [1] [2]``; ``command`` is
    '' for a bare program number (Fanuc ``O1234``)."""

    name: str  # '100' or '<name>'
    command: str  # sub endsub return call do while endwhile if elseif else endif break continue repeat endrepeat
    args: tuple[Node, ...]
    column: int


@dataclass(frozen=True, slots=True)
class FanucStatement:
    """Fanuc macro-B control flow: ``IF [..] GOTO n``, ``IF [..] THEN #1=..``, ``GOTO n``,
    ``WHILE [..] DO n``, ``END n``."""

    kind: str  # if_goto if_then goto while end
    condition: Node | None
    target: Node | None
    setting: Setting | None
    column: int


@dataclass(frozen=True, slots=True)
class Block:
    """One line that the fast path did not take."""

    line: int
    words: tuple[Word, ...] = ()
    settings: tuple[Setting, ...] = ()
    comments: tuple[Comment, ...] = ()
    block_delete: bool = False
    line_number: float | None = None
    ostatement: OStatement | None = None
    fanuc: FanucStatement | None = None
    percent: bool = False
    checksum: int | None = None
    checksum_ok: bool = True


@dataclass(frozen=True, slots=True)
class Rows:
    """Rows ``[first, stop)`` of the program's WordTable, consecutive lines of the source
    apart from blank lines between them."""

    first: int
    stop: int


@dataclass(frozen=True, slots=True)
class BadLine:
    """A line that does not parse; the interpreter raises ``error`` when it reaches it
    (LinuxCNC reads a file as it runs it: text after M2 is never read)."""

    line: int
    error: Exception


Item = Block | Rows | BadLine

# Letters of the WordTable value columns, in order.
TABLE_LETTERS = ("x", "y", "z", "a", "b", "c", "i", "j", "k", "r", "e", "f", "u", "v", "w")
COL = {letter: k for k, letter in enumerate(TABLE_LETTERS)}
# The order in which a plain line writes them (the fast path takes no other).
LINE_ORDER = ("x", "y", "z", "a", "b", "c", "u", "v", "w", "i", "j", "k", "r", "e", "f")


@dataclass(frozen=True, eq=False)
class WordTable:
    """Plain numeric blocks, columnar: ``line`` (N,) int64 1-based; ``g`` (N,) int8 the
    motion G-code 0..3 or -1; ``n`` (N,) float64 the line number N or NaN; ``values``
    (N, 15) float64 the TABLE_LETTERS words as written, NaN where absent."""

    line: np.ndarray
    g: np.ndarray
    n: np.ndarray
    values: np.ndarray

    def __len__(self) -> int:
        return int(self.line.shape[0])

    @staticmethod
    def empty() -> WordTable:
        return WordTable(np.zeros(0, np.int64), np.zeros(0, np.int8), np.zeros(0), np.zeros((0, len(TABLE_LETTERS))))

    def row_words(self, row: int) -> tuple:
        """The row as ``block_words`` gives a block: ((letter, value), ...) in letter order."""
        out = []
        if self.g[row] >= 0:
            out.append(("g", float(self.g[row])))
        for k, letter in enumerate(TABLE_LETTERS):
            v = self.values[row, k]
            if not np.isnan(v):
                out.append((letter, float(v)))
        return tuple(sorted(out)), (None if np.isnan(self.n[row]) else float(self.n[row]))


def block_words(block: Block) -> tuple:
    """A constant block in the WordTable's comparable form (None when a value is not a number)."""
    out = []
    for w in block.words:
        if not isinstance(w.value, Num):
            return None
        out.append((w.letter, w.value.value))
    return tuple(sorted(out)), block.line_number


@dataclass(frozen=True, eq=False)
class GProgram:
    """A parsed G-code file: ``items`` in line order (Blocks, Rows of ``table``, BadLines)."""

    path: str
    text: str
    encoding: str
    items: tuple[Item, ...]
    table: WordTable = field(default_factory=WordTable.empty)
    n_lines: int = 0

    def line_text(self, line: int) -> str:
        from postproc.krl.source import line_text

        return line_text(self.text, line)

    @property
    def errors(self) -> list[BadLine]:
        return [it for it in self.items if isinstance(it, BadLine)]

    def block_count(self) -> int:
        return len(self.table) + sum(isinstance(it, Block) for it in self.items)
