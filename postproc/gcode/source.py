"""Lines of a G-code file: decoding, and LinuxCNC's normalisation of a block.

LinuxCNC reads a block in two steps. ``close_and_downcase`` (interp_internal.cc) removes
blanks, tabs and carriage returns outside comments and lower-cases every letter outside
comments; the parser then reads words from that text. ``normalize`` is the first step
here, with a map back to the columns of the source line so errors point at the text the
user wrote. Lines end at ``\\n`` only (as ``fgets`` reads them).
"""

from __future__ import annotations

from dataclasses import dataclass

from postproc.errors import InputError, Span
from postproc.krl.source import decode  # lossless: UTF-8 or cp1252

__all__ = ["Normalized", "decode", "error_at", "normalize", "split_lines"]


@dataclass(frozen=True)
class Normalized:
    """A block after ``close_and_downcase``: ``text`` and, per character, its 1-based
    column in the source line (``columns[i]``); ``end_column`` is one past the line."""

    text: str
    columns: tuple[int, ...]
    end_column: int

    def column(self, index: int) -> int:
        if 0 <= index < len(self.columns):
            return self.columns[index]
        return self.end_column


class CommentError(Exception):
    def __init__(self, message: str, column: int):
        super().__init__(message)
        self.message = message
        self.column = column


def normalize(line: str) -> Normalized:
    """``close_and_downcase``: drop blanks outside comments, lower-case outside comments.

    Raises CommentError for a '(' inside a comment and for a comment left open."""
    out: list[str] = []
    cols: list[int] = []
    comment_start = -1
    i = 0
    n = len(line)
    while i < n:
        ch = line[i]
        if comment_start >= 0:
            out.append(ch)
            cols.append(i + 1)
            if ch == ")":
                comment_start = -1
            elif ch == "(":
                raise CommentError("nested comment: '(' inside a comment", i + 1)
        elif ch == ";":
            out.append(line[i:])
            cols.extend(range(i + 1, n + 1))
            break
        elif ch in " \t\r":
            pass
        elif ch == "(":
            comment_start = i
            out.append(ch)
            cols.append(i + 1)
        else:
            out.append(ch.lower() if "A" <= ch <= "Z" else ch)
            cols.append(i + 1)
        i += 1
    if comment_start >= 0:
        raise CommentError("comment not closed: ')' is missing", comment_start + 1)
    return Normalized("".join(out), tuple(cols), n + 1)


def split_lines(text: str) -> list[str]:
    """The lines of the file (``\\n`` separated; a final line break opens no new line)."""
    lines = text.split("\n")
    if len(lines) > 1 and lines[-1] == "":
        lines.pop()
    return lines


def error_at(path: str, line: int, column: int, source_line: str, message: str) -> InputError:
    """An InputError rendered as ``FILE:LINE:COL: error: message`` with the line and a caret."""
    return InputError(message, Span(path, line, max(1, column), source_line.rstrip("\r")))
