"""G-code text -> GProgram.

Each line that the fast path (``postproc.gcode.fastpath``) does not take is normalised
as LinuxCNC does (``postproc.gcode.source.normalize``) and parsed alone by the lark LALR
grammar ``grammars/gcode.lark``. A line that does not parse becomes a ``BadLine``: the
interpreter raises its error (file:line:col, the line and a caret) when it reaches it,
so text after M2 or inside a skipped branch is judged as LinuxCNC would. Lines written
in a language that is not RS-274 (Siemens Sinumerik, Heidenhain) get a message saying
so (``postproc.gcode.dialects``).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from lark import Lark, Token, Transformer, Tree, v_args
from lark.exceptions import (
    UnexpectedCharacters,
    UnexpectedEOF,
    UnexpectedInput,
    UnexpectedToken,
)

from postproc.errors import InputError
from postproc.gcode import dialects, fastpath
from postproc.gcode.ir import (
    Atan,
    BadLine,
    BinOp,
    Block,
    Comment,
    Exists,
    FanucStatement,
    Func,
    GProgram,
    NamedParam,
    Neg,
    Num,
    OStatement,
    Param,
    Rows,
    Setting,
    Word,
    WordTable,
)
from postproc.gcode.source import (
    CommentError,
    Normalized,
    decode,
    error_at,
    normalize,
    split_lines,
)
from postproc.resources import lalr_parser


@lru_cache(maxsize=1)
def gcode_parser() -> Lark:
    """The lark LALR parser of ``grammars/gcode.lark`` (built once)."""
    return lalr_parser("gcode", propagate_positions=False)


def parse_file(path: str | Path, *, use_fast_path: bool = True) -> GProgram:
    """Read and parse a G-code file (raises InputError when it cannot be read)."""
    from postproc.krl.source import read_bytes

    return parse_bytes(read_bytes(path), str(path), use_fast_path=use_fast_path)


def parse_bytes(data: bytes, path: str = "<input>", *, use_fast_path: bool = True) -> GProgram:
    text, encoding = decode(data)
    return parse_text(text, path, encoding=encoding, use_fast_path=use_fast_path)


def parse_text(text: str, path: str = "<input>", *, encoding: str = "utf-8", use_fast_path: bool = True) -> GProgram:
    """Parse decoded G-code text. Never raises for bad lines: they become BadLine items."""
    n_lines = line_count(text)
    if use_fast_path:
        table, slow = fastpath.scan(text, n_lines)
    else:
        table, slow = WordTable.empty(), list(range(n_lines))
    items: list = []
    row_lines = table.line
    row = 0
    n_rows = len(table)
    lines = _slow_line_texts(text, slow, n_lines)
    for index in slow:
        line_no = index + 1
        if row < n_rows and row_lines[row] < line_no:
            stop = _rows_before(row_lines, row, line_no)
            items.append(Rows(row, stop))
            row = stop
        item = parse_line(lines[index], line_no, path)
        if item is not None:
            items.append(item)
    if row < n_rows:
        items.append(Rows(row, n_rows))
    return GProgram(path, text, encoding, tuple(items), table, n_lines)


def line_count(text: str) -> int:
    """The number of lines (``\\n`` separated; a final line break opens no new line), as
    ``len(split_lines(text))``."""
    breaks = text.count("\n")
    return breaks if breaks and text.endswith("\n") else breaks + 1


def _slow_line_texts(text: str, slow, n_lines: int):
    """{index: text} of the lines ``slow`` (0-based), or all lines as a list where most are
    slow: a large program's few grammar lines are cut out of the text by the positions of
    its line breaks, rather than splitting it into a million strings."""
    if len(text) < fastpath.fastscan.MIN_CHARS or len(slow) * 4 > n_lines or not text.isascii():
        return split_lines(text)
    import numpy as np

    breaks = np.flatnonzero(np.frombuffer(text.encode("ascii"), dtype=np.uint8) == 10)
    starts = np.concatenate(([0], breaks + 1))
    ends = np.concatenate((breaks, [len(text)]))
    return {i: text[int(starts[i]) : int(ends[i])] for i in slow}


def _rows_before(row_lines, start: int, line_no: int) -> int:
    import numpy as np

    return int(np.searchsorted(row_lines, line_no, side="left"))


def parse_line(source: str, line_no: int = 1, path: str = "<input>") -> Block | BadLine | None:
    """One line -> Block (None for a blank line), or a BadLine holding the error."""
    try:
        norm = normalize(source)
    except CommentError as exc:
        return BadLine(line_no, error_at(path, line_no, exc.column, source, exc.message))
    if not norm.text:
        return None
    try:
        tree = gcode_parser().parse(norm.text)
    except UnexpectedInput as exc:
        return BadLine(line_no, _syntax_error(exc, norm, source, line_no, path))
    try:
        block = _Builder(norm, line_no, source).build(tree)
    except _BuildError as exc:
        return BadLine(line_no, error_at(path, line_no, exc.column, source, exc.message))
    if not (block.words or block.settings or block.comments or block.ostatement or block.fanuc or block.percent
            or block.line_number is not None or block.block_delete or block.checksum is not None):
        return None
    return block


# ------------------------------------------------------------------ tree -> Block


class _BuildError(Exception):
    def __init__(self, message: str, column: int):
        super().__init__(message)
        self.message = message
        self.column = column


def _number(tok: Token) -> float:
    return float(str(tok))


@v_args(inline=True)
class _Expr(Transformer):
    """Value subtrees -> Node (stateless)."""

    def number(self, tok):
        return Num(_number(tok))

    def neg(self, _minus, value):
        if isinstance(value, Num):
            return Num(-value.value)
        return Neg(value)

    def signed(self, _plus, value):  # '+' atom (rule alias-less form)
        return value

    def binop(self, left, op, right):
        return BinOp(str(op).lower(), left, right)

    def param_ref(self, index):
        if isinstance(index, NamedParam):
            return index
        return Param(index)

    def param_number(self, tok):
        return Num(_number(tok))

    def param_name(self, tok):
        return NamedParam(str(tok))

    def param_expr(self, value):
        return value

    def param_indirect(self, ref):
        return ref

    def function(self, name, arg):
        return Func(str(name), arg)

    def atan(self, _kw, y, _slash, x):
        return Atan(y, x)

    def exists(self, _kw, name):
        return Exists(str(name))


_EXPR = _Expr()


def _value(tree) -> object:
    if isinstance(tree, Tree):
        if tree.data == "signed":  # '+' atom keeps the inline rule name
            return _value(tree.children[-1])
        return _EXPR.transform(tree)
    if isinstance(tree, Token) and tree.type == "NUMBER":
        return Num(_number(tree))
    return _EXPR.transform(tree)


class _Builder:
    def __init__(self, norm: Normalized, line_no: int, source: str):
        self.norm = norm
        self.line = line_no
        self.source = source

    def col(self, tok: Token) -> int:
        return self.norm.column((tok.column or 1) - 1)

    def build(self, tree: Tree) -> Block:
        words: list[Word] = []
        settings: list[Setting] = []
        comments: list[Comment] = []
        fields: dict = {}
        for child in tree.children:
            if isinstance(child, Token):
                if child.type == "PERCENT":
                    fields["percent"] = True
                    text = str(child)[1:].strip()
                    if text:
                        comments.append(Comment(text, self.col(child) + 1))
                continue
            kind = child.data
            if kind == "block_delete":
                fields["block_delete"] = True
            elif kind == "line_number":
                fields["line_number"] = _number(child.children[0])
            elif kind == "word":
                letter, value = child.children
                words.append(Word(str(letter), _value(value), self.col(letter)))
            elif kind == "comment":
                tok = child.children[0]
                text = str(tok)
                if tok.type == "PAREN_COMMENT":
                    comments.append(Comment(text[1:-1], self.col(tok)))
                else:
                    comments.append(Comment(text[1:], self.col(tok), True))
            elif kind == "param_setting":
                settings.append(self._setting(child))
            elif kind == "checksum":
                tok = child.children[1]
                value = int(float(str(tok)))
                fields["checksum"] = value
                fields["checksum_ok"] = _reprap_checksum(self.source) == value
            elif kind == "o_statement":
                fields["ostatement"] = self._ostatement(child)
            elif kind.startswith("fanuc_"):
                fields["fanuc"] = self._fanuc(child)
            else:  # pragma: no cover - the grammar has no other block parts
                raise _BuildError(f"unexpected {kind}", 1)
        return Block(self.line, tuple(words), tuple(settings), tuple(comments), **fields)

    def _setting(self, tree: Tree) -> Setting:
        index, value = tree.children
        target = _value(Tree("param_ref", [index]))
        return Setting(target, _value(value), self.norm.column(0))

    def _ostatement(self, tree: Tree) -> OStatement:
        name_tree = tree.children[0]
        tok = name_tree.children[0]
        name = str(tok) if name_tree.data == "o_number" else f"<{tok}>"
        if name_tree.data == "o_number":
            name = _canonical_onumber(str(tok))
        column = self.norm.column(0)
        if len(tree.children) == 1:
            return OStatement(name, "", (), column)
        cmd = tree.children[1]
        command = cmd.data[2:]
        args = tuple(_value(c) for c in cmd.children[1:])
        return OStatement(name, command, args, column)

    def _fanuc(self, tree: Tree) -> FanucStatement:
        kind = tree.data[len("fanuc_"):]
        ch = [c for c in tree.children if not (isinstance(c, Token) and c.type in ("IF", "GOTO", "THEN", "WHILE", "DO", "END"))]
        column = self.norm.column(0)
        if kind == "if_goto":
            return FanucStatement(kind, _value(ch[0]), _value(ch[1]), None, column)
        if kind == "if_then":
            return FanucStatement(kind, _value(ch[0]), None, self._setting(ch[1]), column)
        if kind == "goto":
            return FanucStatement(kind, None, _value(ch[0]), None, column)
        if kind == "while":
            return FanucStatement(kind, _value(ch[0]), Num(_number(ch[1])), None, column)
        return FanucStatement(kind, None, Num(_number(ch[0])), None, column)


def _canonical_onumber(text: str) -> str:
    """``o0100`` and ``o100`` name the same o-word (LinuxCNC compares the numbers)."""
    try:
        value = float(text)
    except ValueError:
        return text
    return str(int(value)) if value == int(value) else repr(value)


def _reprap_checksum(line: str) -> int:
    """XOR of the bytes before the '*' (RepRap / Marlin line checksums)."""
    head = line.split("*", 1)[0]
    value = 0
    for b in head.encode("latin-1", errors="replace"):
        value ^= b
    return value


# ------------------------------------------------------------------ errors


def _syntax_error(exc: UnexpectedInput, norm: Normalized, source: str, line_no: int, path: str) -> InputError:
    special = dialects.explain_line(source)
    if isinstance(exc, (UnexpectedEOF,)) or (isinstance(exc, UnexpectedToken) and exc.token.type == "$END"):
        pos = len(norm.text)
        column = norm.column(pos)
        if special:
            return error_at(path, line_no, _first_column(source), source, special)
        return error_at(path, line_no, column, source, f"the block ends too early{_expected(exc)}")
    pos = getattr(exc, "pos_in_stream", None) or 0
    column = norm.column(pos)
    if special:
        return error_at(path, line_no, _first_column(source), source, special)
    ch = norm.text[pos] if pos < len(norm.text) else ""
    original = source[column - 1] if 0 < column <= len(source) else ch
    if ch == "n" and pos > 0:
        return error_at(path, line_no, column, source, "a line number N must be the first word of the block")
    if ch == "o" and pos > 0:
        return error_at(path, line_no, column, source, "an o-word must be the first word of the block")
    if isinstance(exc, UnexpectedCharacters) and ch and not (ch.isalnum() or ch in "#[]()+-*/.<>=;%@^"):
        return error_at(path, line_no, column, source, f"unexpected character {original!r}")
    word_letter = norm.text[pos - 1] if pos > 0 else ""
    if ch.isalpha() and word_letter.isalpha() and _expects_value(exc):
        return error_at(path, line_no, column - 1 if column > 1 else column, source,
                        f"the word {word_letter.upper()} needs a number, found {original!r}")
    return error_at(path, line_no, column, source, f"unexpected {original!r}{_expected(exc)}")


def _expects_value(exc: UnexpectedInput) -> bool:
    expected = getattr(exc, "expected", None) or getattr(exc, "allowed", None) or set()
    return "NUMBER" in expected and "LETTER" not in expected


_EXPECT_NAMES = {
    "NUMBER": "a number",
    "LETTER": "a word",
    "RSQB": "']'",
    "LSQB": "'['",
    "EQUAL": "'='",
    "MORETHAN": "'>'",
    "LESSTHAN": "'<'",
    "__ANON_0": "'#'",
}


def _expected(exc: UnexpectedInput) -> str:
    expected = getattr(exc, "expected", None) or getattr(exc, "allowed", None) or set()
    names = sorted({_EXPECT_NAMES.get(e, "") for e in expected} - {""})
    if not names:
        return ""
    return "; expected " + ", ".join(names)


def _first_column(source: str) -> int:
    return len(source) - len(source.lstrip(" \t")) + 1


__all__ = ["gcode_parser", "parse_bytes", "parse_file", "parse_line", "parse_text"]
