"""KRL text -> Program.

The lark LALR grammar ``grammars/krl.lark`` defines the language. Lines the fast
path takes (``postproc.krl.fastpath``) are collapsed into one placeholder line per
run before lark sees the text, so lark parses only the structure of a CAM program;
the result is the same Program the grammar gives alone (``use_fast_path=False``).
"""

from __future__ import annotations

import bisect
import re
from functools import lru_cache
from pathlib import Path

import numpy as np
from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from postproc.errors import KRLSyntaxError, Span as ErrorSpan
from postproc.krl import fastpath
from postproc.krl.ir import (
    APPROX_KINDS,
    MASK_AXIS,
    MASK_S,
    MASK_T,
    MOTION_KINDS,
    N_SLOTS,
    ST_BINARY,
    ST_MAX,
    Aggregate,
    Assignment,
    BitString,
    Declaration,
    DeclItem,
    EnumValue,
    Expr,
    Field,
    Motion,
    MotionRows,
    MotionTable,
    Program,
    Span,
    Statement,
    Value,
    Verbatim,
)
from postproc.krl.source import decode, line_text
from postproc.resources import lalr_parser

PLACEHOLDER = "\x01"
_CONTROL_RE = re.compile(r"[\x00-\x08\x0b\x0e-\x19\x1b-\x1f\x7f]")


@lru_cache(maxsize=1)
def krl_parser() -> Lark:
    """The lark LALR parser built from ``grammars/krl.lark`` (built once, cached)."""
    return lalr_parser("krl", propagate_positions=True)


def parse_file(path: str | Path, *, use_fast_path: bool = True) -> Program:
    """Read and parse a KRL file; raises ``KRLSyntaxError`` (or ``InputError``) with file:line:col."""
    from postproc.krl.source import read_bytes

    return parse_bytes(read_bytes(path), str(path), use_fast_path=use_fast_path)


def parse_bytes(data: bytes, path: str = "<input>", *, use_fast_path: bool = True) -> Program:
    from postproc.krl.textindex import remember

    text, encoding = decode(data)
    if use_fast_path:  # the fast path's scans read the file's bytes as the text's index
        remember(text, data)
    return parse_text(text, path, encoding=encoding, use_fast_path=use_fast_path)


def parse_text(text: str, path: str = "<input>", *, encoding: str = "utf-8", use_fast_path: bool = True,
               motions=None) -> Program:
    """Parse decoded KRL text into a Program. ``motions``: the fast path's motion rows of the
    text (``fastpath.FastLines``) where its writer gives them (G-code to KRL): not scanned for."""
    if PLACEHOLDER in text:
        # The grammar reserves U+0001 for the fast path; report the first bad character.
        pos = _CONTROL_RE.search(text).start()
        raise _error_at(text, path, pos, f"unexpected character {_char_name(text[pos])}")
    if not text.strip(" \t\r\n\f\x1a"):
        raise _error_at(text, path, 0, "empty file: expected DEF, DEFFCT or DEFDAT")
    if use_fast_path:
        fast = fastpath.scan(text, motions)
    else:
        fast = None
    reduced, offset_map = _reduce(text, fast)
    try:
        tree = krl_parser().parse(reduced)
    except UnexpectedInput as exc:
        raise _syntax_error(exc, text, reduced, offset_map, path) from None
    builder = _Builder(text, path, offset_map, fast)
    builder.walk(tree)
    program = builder.program(encoding)
    from postproc.krl.textindex import forget

    forget()
    return program


# ------------------------------------------------------------------ reduced text


class _OffsetMap:
    """Maps char offsets of the reduced text (runs of fast lines collapsed into one
    placeholder line each) back to the source text."""

    def __init__(self) -> None:
        self.reduced_points: list[int] = [0]
        self.deltas: list[int] = [0]

    def add(self, reduced_pos: int, delta: int) -> None:
        self.reduced_points.append(reduced_pos)
        self.deltas.append(delta)

    def to_source(self, reduced_pos: int) -> int:
        i = bisect.bisect_right(self.reduced_points, reduced_pos) - 1
        return reduced_pos + self.deltas[i]


def _reduce(text: str, fast: fastpath.FastLines | None) -> tuple[str, _OffsetMap]:
    """Replace each run of consecutive fast lines by one placeholder line."""
    omap = _OffsetMap()
    if fast is None or len(fast.line_starts) == 0:
        return text, omap
    starts = np.asarray(fast.line_starts, dtype=np.int64)
    ends = np.asarray(fast.line_ends, dtype=np.int64)
    # runs: the next taken line starts right after this one's newline
    brk = np.flatnonzero(starts[1:] != ends[:-1] + 1)
    # the first line's start and the last line's end of each run (lists of runs, not of lines)
    run_starts = starts[np.concatenate(([0], brk + 1))].tolist()
    run_ends = ends[np.concatenate((brk, [starts.size - 1]))].tolist()
    pieces: list[str] = []
    src = 0  # source offset copied up to
    red = 0  # length of the reduced text so far
    for run_start, run_end in zip(run_starts, run_ends):
        chunk = text[src:run_start]
        pieces.append(chunk)
        red += len(chunk)
        pieces.append(PLACEHOLDER)
        # placeholder at reduced offset `red` stands for source [run_start, run_end)
        omap.add(red, run_start - red)
        omap.add(red + 1, run_end - (red + 1))
        red += 1
        src = run_end
    pieces.append(text[src:])
    return "".join(pieces), omap


# ------------------------------------------------------------------ errors


def _error_at(text: str, path: str, pos: int, message: str) -> KRLSyntaxError:
    pos = max(0, min(pos, len(text)))
    line = text.count("\n", 0, pos) + 1
    line_start = text.rfind("\n", 0, pos) + 1
    column = pos - line_start + 1
    return KRLSyntaxError(message, ErrorSpan(path, line, column, line_text(text, line)))


_EXPECT_NAMES = {
    "_NEWLINE": "end of line",
    "NAME": "a name",
    "NUMBER": "a number",
    "RBRACE": "'}'",
    "LBRACE": "'{'",
    "RPAR": "')'",
    "LPAR": "'('",
    "RSQB": "']'",
    "COMMA": "','",
    "EQUAL": "'='",
    "COLON": "':'",
    "$END": "end of file",
}


def _describe_expected(expected: set[str]) -> str:
    names = sorted({_EXPECT_NAMES.get(e, e) for e in expected if not e.startswith("__")})
    if not names:
        return ""
    if len(names) > 6:
        names = names[:6] + ["..."]
    return "; expected " + ", ".join(names)


def _syntax_error(exc: UnexpectedInput, text: str, reduced: str, omap: _OffsetMap, path: str) -> KRLSyntaxError:
    if isinstance(exc, UnexpectedToken) and exc.token.type == "$END":
        # A truncated file: point at its end, which is a real position.
        pos = len(text)
        if text.endswith("\n"):
            pos = len(text.rstrip("\r\n"))
        block = _open_block_hint(exc)
        detail = block or _describe_expected(exc.expected)
        return _error_at(text, path, pos, f"unexpected end of file{detail}")
    if isinstance(exc, UnexpectedEOF):
        return _error_at(text, path, len(text), "unexpected end of file")
    red_pos = getattr(exc, "pos_in_stream", None)
    if red_pos is None:
        red_pos = 0
    src_pos = omap.to_source(red_pos)
    if isinstance(exc, UnexpectedCharacters):
        ch = text[src_pos] if src_pos < len(text) else ""
        what = _char_name(ch)
        return _error_at(text, path, src_pos, f"unexpected character {what}")
    assert isinstance(exc, UnexpectedToken)
    tok = exc.token
    if tok.type == "FAST_RUN":
        shown = line_text(text, text.count("\n", 0, src_pos) + 1).strip()
        shown = shown.split()[0] if shown else "motion"
        return _error_at(text, path, src_pos, f"unexpected motion statement {shown!r} outside DEF ... END")
    if tok.type == "_NEWLINE":
        return _error_at(text, path, src_pos, f"unexpected end of line{_describe_expected(exc.expected)}")
    return _error_at(text, path, src_pos, f"unexpected {str(tok)!r}{_describe_expected(exc.expected)}")


def _open_block_hint(exc: UnexpectedToken) -> str:
    expected = exc.expected
    for kw, name in (
        ("END", "DEF ... END"),
        ("ENDFCT", "DEFFCT ... ENDFCT"),
        ("ENDDAT", "DEFDAT ... ENDDAT"),
        ("ENDIF", "IF ... ENDIF"),
        ("ENDFOR", "FOR ... ENDFOR"),
        ("ENDWHILE", "WHILE ... ENDWHILE"),
        ("ENDLOOP", "LOOP ... ENDLOOP"),
        ("ENDSWITCH", "SWITCH ... ENDSWITCH"),
        ("ENDSPLINE", "SPLINE ... ENDSPLINE"),
        ("UNTIL", "REPEAT ... UNTIL"),
        ("RBRACE", "an aggregate '{ ... }'"),
    ):
        if kw in expected:
            return f": {name} is not closed"
    return ""


def _char_name(ch: str) -> str:
    if not ch:
        return "at end of file"
    code = ord(ch)
    if code < 32 or code == 127 or 0xDC80 <= code <= 0xDCFF:
        if 0xDC80 <= code <= 0xDCFF:
            return f"byte 0x{code - 0xDC00:02X}"
        return f"U+{code:04X} (control character)"
    return repr(ch)


# ------------------------------------------------------------------ tree -> Program

_ROW_KIND_CODE = {name: MOTION_KINDS.index(name) for name in fastpath.ROW_KINDS}
_APPROX_CODE = {name: i for i, name in enumerate(APPROX_KINDS) if name}
_BIN_RE = re.compile(r"'B([01]+)'", re.IGNORECASE)
_HEX_RE = re.compile(r"'H([0-9A-F]+)'", re.IGNORECASE)

_BLOCK_KINDS = {
    "if_block": "if", "for_block": "for", "while_block": "while", "loop_block": "loop",
    "repeat_block": "repeat", "switch_block": "switch", "spline_block": "spline",
}  # fmt: skip
_BLOCK_END_KINDS = {
    "ENDIF": "endif", "ENDFOR": "endfor", "ENDWHILE": "endwhile", "ENDLOOP": "endloop",
    "ENDSWITCH": "endswitch", "ENDSPLINE": "endspline",
}  # fmt: skip


class _Builder:
    """Walks the lark tree into the flat statement sequence (stateless apart from its output)."""

    def __init__(self, text: str, path: str, omap: _OffsetMap, fast: fastpath.FastLines | None):
        self.text = text
        self.path = path
        self.omap = omap
        self.fast = fast
        self.fast_rows_used = 0
        self.statements: list[Statement] = []
        self.row_parts: list[MotionTable] = []  # tables in row order
        self.pending: list[tuple] = []  # grammar-made rows not yet flushed into a table part
        self.n_rows = 0
        self._line_starts: list[int] | None = None

    # --- positions
    def _src(self, red_pos: int) -> int:
        return self.omap.to_source(red_pos)

    def _line_col(self, pos: int) -> tuple[int, int]:
        if self._line_starts is None:
            from postproc.krl.source import line_starts

            self._line_starts = line_starts(self.text)
        i = bisect.bisect_right(self._line_starts, pos) - 1
        return i + 1, pos - self._line_starts[i] + 1

    def _range(self, node) -> tuple[int, int]:
        if isinstance(node, Token):
            return self._src(node.start_pos), self._src(node.end_pos)
        meta = node.meta
        if meta.empty:
            return -1, -1
        return self._src(meta.start_pos), self._src(meta.end_pos)

    def _span(self, first, last=None) -> Span:
        start = self._range(first)[0]
        end = self._range(last if last is not None else first)[1]
        line, col = self._line_col(start)
        return Span(line, col, start, end)

    def _text(self, node) -> str:
        a, b = self._range(node)
        return self.text[a:b] if a >= 0 else ""

    # --- output
    def _add(self, st: Statement) -> None:
        self._flush_rows()
        self.statements.append(st)

    def _add_rows(self, first: int, stop: int) -> None:
        if self.statements and isinstance(self.statements[-1], MotionRows) and self.statements[-1].stop == first:
            self.statements[-1] = MotionRows(self.statements[-1].first, stop)
        else:
            self.statements.append(MotionRows(first, stop))

    def _flush_rows(self) -> None:
        if not self.pending:
            return
        cols = list(zip(*self.pending))
        values = np.array(cols[9], dtype=np.float64).reshape(len(self.pending), N_SLOTS)
        self.row_parts.append(
            MotionTable.from_columns(*cols[:9], values=values)
        )
        self.pending = []

    def program(self, encoding: str) -> Program:
        self._flush_rows()
        parts = self.row_parts
        fast_parts = [p for p in parts if isinstance(p, tuple)]
        if fast_parts:
            cols = self.fast.columns
            lines = self._fast_lines()
            n_fast = len(cols["start"])
            contiguous = len(fast_parts) == len(parts) and fast_parts[0][1] == 0 and fast_parts[-1][2] == n_fast and all(
                a[2] == b[1] for a, b in zip(fast_parts, fast_parts[1:])
            )
            if contiguous:  # every row from the fast path, in order: the columns as they are
                table = MotionTable.from_columns(
                    lines, cols["start"], cols["end"], cols["kind"], cols["approx"], cols["mask"],
                    cols["status"], cols["turn"], cols["st_format"], values=cols["values"],
                )
                return Program(self.path, self.text, encoding, tuple(self.statements), table)
            parts = [self._fast_table(p[1], p[2], lines) if isinstance(p, tuple) else p for p in parts]
        table = MotionTable.concat(parts)
        return Program(self.path, self.text, encoding, tuple(self.statements), table)

    # --- walking
    def walk(self, tree: Tree) -> None:
        for child in tree.children:
            if child.data == "header":
                self._add(Verbatim("header", self._span(child)))
            else:
                self._module(child)

    def _module(self, node: Tree) -> None:
        head, body, end = node.children
        name = next((str(t) for t in head.children if isinstance(t, Token) and t.type in ("NAME", "SYSVAR")), "")
        kind = {"def_module": "def", "deffct_module": "deffct", "defdat_module": "defdat"}[node.data]
        self._add(Verbatim(kind, self._span(head), name=name))
        self._body(body)
        self._add(Verbatim({"def": "end", "deffct": "endfct", "defdat": "enddat"}[kind], self._span(end.children[0])))

    def _body(self, body: Tree) -> None:
        """Statements of a body in order. Iterative (an explicit stack of generators), so that
        deeply nested blocks cannot exhaust Python's recursion limit."""
        stack = [iter(body.children)]
        while stack:
            try:
                item = next(stack[-1])
            except StopIteration:
                stack.pop()
                continue
            if isinstance(item, Tree):
                kind = str(item.data)
                if kind == "body":
                    stack.append(iter(item.children))
                elif kind in _BLOCK_KINDS:
                    stack.append(self._block(item, _BLOCK_KINDS[kind] if kind != "spline_block" else (
                        "ptp_spline" if str(item.children[0]).upper() == "PTP_SPLINE" else "spline")))
                else:
                    self._statement(item)
            else:
                self._add(item)

    def _statement(self, node: Tree) -> None:
        kind = str(node.data)
        handler = getattr(self, f"_st_{kind}", None)
        if handler is not None:
            handler(node)
        else:
            name = ""
            if kind == "call":
                name = str(node.children[0]).upper()
            self._add(Verbatim(kind, self._span(node), name=name))

    def _block(self, node: Tree, kind: str):
        """Yields the block's head line, its bodies (as trees) with their separators (ELSE,
        CASE, DEFAULT) and its end line, in order."""
        children = node.children
        parts = ("body", "case_part", "default_part", "else_part")
        head_end = next((i for i, c in enumerate(children) if isinstance(c, Tree) and c.data in parts), len(children))
        yield Verbatim(kind, self._span(children[0], children[head_end - 1]))
        for c in children[head_end:]:
            if isinstance(c, Tree) and c.data == "body":
                yield c
            elif isinstance(c, Tree) and c.data in ("else_part", "case_part", "default_part"):
                part_kind = {"else_part": "else", "case_part": "case", "default_part": "default"}[c.data]
                inner = c.children
                yield Verbatim(part_kind, self._span(inner[0], inner[-2]))
                yield inner[-1]
            elif isinstance(c, Token) and c.type in _BLOCK_END_KINDS:
                # ENDSPLINE may carry the block's approximation
                yield Verbatim(_BLOCK_END_KINDS[c.type], self._span(c, children[-1]))
                return
            elif isinstance(c, Token) and c.type == "UNTIL":
                yield Verbatim("until", self._span(c, children[-1]))
                return

    def _st_fast_run(self, node):
        assert self.fast is not None
        start_src = self._src(node.children[0].start_pos)
        starts, items = self.fast.line_starts, self.fast.items
        i = self.fast_rows_used
        assert starts[i] == start_src, "fast run out of step with the grammar"
        stop = self._run_stop(i)
        rows = self._row_of_item()[i:stop]
        # segments of consecutive table rows, and the statements between them
        is_stmt = rows < 0
        k = 0
        n = stop - i
        cut = np.flatnonzero(np.diff(is_stmt.astype(np.int8)) != 0) + 1
        bounds = np.concatenate(([0], cut, [n])).tolist()
        for a, b in zip(bounds[:-1], bounds[1:]):
            if is_stmt[a]:
                for k in range(a, b):
                    self._add(items[i + k])
            else:
                first_row = int(rows[a])
                count = b - a
                self._flush_rows()
                self.row_parts.append(("fast", first_row, first_row + count))
                self._add_rows(self.n_rows, self.n_rows + count)
                self.n_rows += count
        self.fast_rows_used = stop

    def _row_of_item(self) -> np.ndarray:
        if getattr(self, "_rows_cache", None) is None:
            items = self.fast.items
            if self.fast.rows is not None:
                self._rows_cache = self.fast.rows
            elif isinstance(items, range):  # motion rows only: line k is row k
                self._rows_cache = np.arange(items.start, items.stop, dtype=np.int64)
            else:
                self._rows_cache = np.fromiter((x if isinstance(x, int) else -1 for x in items), dtype=np.int64, count=len(items))
            s = np.asarray(self.fast.line_starts, dtype=np.int64)
            e = np.asarray(self.fast.line_ends, dtype=np.int64)
            # index of the last line of the run each line belongs to
            brk = np.flatnonzero(s[1:] != e[:-1] + 1)
            self._run_end = np.concatenate((brk, [len(items) - 1])) if len(items) else np.zeros(0, np.int64)
        return self._rows_cache

    def _run_stop(self, i: int) -> int:
        self._row_of_item()
        j = int(np.searchsorted(self._run_end, i))
        return int(self._run_end[j]) + 1

    def _fast_lines(self) -> np.ndarray:
        """1-based source line of every fast-path row."""
        from postproc.krl.textindex import ascii_index

        index = ascii_index(self.text)
        if index is not None:
            starts = np.concatenate(([0], index[1] + 1))
        else:
            from postproc.krl.source import line_starts

            starts = np.asarray(line_starts(self.text), dtype=np.int64)
        return (np.searchsorted(starts, self.fast.columns["start"], side="right")).astype(np.int32)

    def _fast_table(self, i: int, stop: int, lines: np.ndarray) -> MotionTable:
        cols = self.fast.columns
        sl = slice(i, stop)
        return MotionTable.from_columns(
            lines[sl], cols["start"][sl], cols["end"][sl], cols["kind"][sl], cols["approx"][sl], cols["mask"][sl],
            cols["status"][sl], cols["turn"][sl], cols["st_format"][sl], values=cols["values"][sl],
        )

    def _st_assign(self, node):
        lvalue, expr = node.children
        target = re.sub(r"\s+", "", self._text(lvalue)).upper()
        a, b = self._range(expr)
        self._add(Assignment(target, self.value(expr), self._span(node), a, b))

    def _st_decl(self, node):
        is_global = is_const = False
        type_name = ""
        items: list[DeclItem] = []
        for c in node.children:
            if isinstance(c, Tree) and c.data == "decl_mod":
                kw = str(c.children[0]).upper()
                is_global |= kw == "GLOBAL"
                is_const |= kw == "CONST"
            elif isinstance(c, Tree) and c.data == "type_name":
                type_name = str(c.children[0]).upper()
            elif isinstance(c, Tree) and c.data == "decl_item":
                name = str(c.children[0])
                dims = ""
                value = None
                va = vb = -1
                for part in c.children[1:]:
                    if isinstance(part, Tree) and part.data == "dims":
                        dims = re.sub(r"\s+", "", self._text(part))
                    else:
                        value = self.value(part)
                        va, vb = self._range(part)
                items.append(DeclItem(name, dims, value, va, vb))
        self._add(Declaration(type_name, tuple(items), self._span(node), is_global, is_const))

    def _st_motion(self, node):
        children = node.children
        kind = str(children[0]).upper()
        args = children[1].children
        targets: list = []
        circ_angle = None
        k = 0
        while k < len(args):
            a = args[k]
            if isinstance(a, Token) and a.type == "CA":
                circ_angle = self.value(args[k + 1])
                k += 2
                continue
            targets.append(a)
            k += 1
        approx: list[str] = []
        rel_frame = None
        with_params: list[tuple[str, Expr]] = []

        def suffixes(items):
            nonlocal rel_frame
            for s in items:
                if s.data == "approx":
                    approx.append(str(s.children[0]).upper())
                elif s.data == "rel_frame":
                    rel_frame = str(s.children[0])[1:].upper()

        tail = [c for c in children[2:]]
        for c in tail:
            if c.data == "with_tail":
                wc = c.children[0]
                for item in wc.children[1:]:
                    lv, ex = item.children
                    a, b = self._range(ex)
                    with_params.append((re.sub(r"\s+", "", self._text(lv)).upper(), Expr(self._text(ex), a, b)))
                suffixes(c.children[1:])
            else:
                suffixes([c])
        target_values = tuple(self.value(t) for t in targets)
        span = self._span(node)
        row = None
        if (
            kind in _ROW_KIND_CODE
            and len(target_values) == 1
            and circ_angle is None
            and len(approx) <= 1
            and rel_frame is None
            and not with_params
        ):
            row = _table_row(kind, target_values[0], approx[0] if approx else "", span)
        if row is not None:
            self.pending.append(row)
            self._add_rows(self.n_rows, self.n_rows + 1)
            self.n_rows += 1
            return
        self._add(Motion(kind, target_values, span, circ_angle, tuple(approx), rel_frame, tuple(with_params)))

    # --- values
    def value(self, node) -> Value:
        """The literal value of an expression node, or an ``Expr`` holding its text."""
        if isinstance(node, Tree):
            d = node.data
            if d == "number":
                return _number(str(node.children[0]))
            if d == "neg_expr":
                op, operand = node.children
                inner = self.value(operand)
                if isinstance(inner, (int, float)) and not isinstance(inner, bool) and isinstance(operand, Tree) and operand.data == "number":
                    return -inner if str(op) == "-" else +inner
            elif d == "string":
                return str(node.children[0])[1:-1]
            elif d == "quoted":
                raw = str(node.children[0])
                m = _BIN_RE.fullmatch(raw)
                if m:
                    return BitString(raw, int(m.group(1), 2))
                m = _HEX_RE.fullmatch(raw)
                if m:
                    return BitString(raw, int(m.group(1), 16))
            elif d == "enum_value":
                return EnumValue(str(node.children[0])[1:].upper())
            elif d == "name":
                up = str(node.children[0]).upper()
                if up == "TRUE":
                    return True
                if up == "FALSE":
                    return False
            elif d == "aggregate":
                return self._aggregate(node)
        a, b = self._range(node)
        return Expr(self.text[a:b], a, b)

    def _aggregate(self, node: Tree) -> Aggregate:
        type_name = None
        fields: list[Field] = []
        for c in node.children:
            if isinstance(c, Token):
                type_name = str(c).upper()
            else:
                for item in c.children:
                    parts = item.children
                    name = str(parts[0]).upper()
                    brackets = len(parts) == 3
                    expr = parts[-1]
                    a, b = self._range(expr)
                    fields.append(Field(name, self.value(expr), a, b, brackets))
        return Aggregate(type_name, tuple(fields))


def _number(text: str) -> int | float:
    if re.fullmatch(r"\d+", text):
        return int(text)
    return float(text)


def _table_row(kind: str, target: Value, approx: str, span: Span) -> tuple | None:
    """A MotionTable row for a regular motion, or None when it is not regular.

    Mirrors ``fastpath._layout_for``: known field names once each, numeric values,
    Cartesian and axis fields not mixed, S/T integers in 0..ST_MAX.
    """
    if not isinstance(target, Aggregate) or target.type_name is not None or not target.fields:
        return None
    values = [float("nan")] * N_SLOTS
    mask = 0
    axis_kind = None
    status = turn = -1
    st_format = 0
    seen = set()
    for f in target.fields:
        if f.name in seen or f.brackets:
            return None
        seen.add(f.name)
        v = f.value
        if f.name in ("S", "T"):
            if isinstance(v, BitString) and v.text[1] in "Bb":
                number, fmt = v.value, ST_BINARY
            elif isinstance(v, int) and not isinstance(v, bool):
                number, fmt = v, 0
            else:
                return None
            if not 0 <= number <= ST_MAX or axis_kind is True:
                return None
            axis_kind = False if axis_kind is None else axis_kind
            if f.name == "S":
                status, st_format, mask = number, st_format | fmt, mask | MASK_S
            else:
                turn, st_format, mask = number, st_format | (fmt << 1), mask | MASK_T
            continue
        entry = fastpath.SLOT_OF.get(f.name)
        if entry is None or not isinstance(v, (int, float)) or isinstance(v, bool):
            return None
        slot, is_axis = entry
        if is_axis is not None:
            if axis_kind is not None and axis_kind != is_axis:
                return None
            axis_kind = is_axis
        values[slot] = float(v)
        mask |= 1 << slot
    if axis_kind:
        mask |= MASK_AXIS
    return (
        span.line, span.start, span.end, _ROW_KIND_CODE[kind], _APPROX_CODE.get(approx, 0),
        mask, status, turn, st_format, values,
    )
