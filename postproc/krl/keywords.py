"""The reserved words of the KRL grammar, read from ``grammars/krl.lark`` itself
(its keyword terminals carry priority 2), so the fast path never disagrees with it."""

from __future__ import annotations

import re

from postproc.resources import grammar_path


def _keywords() -> frozenset[str]:
    text = grammar_path("krl").read_text(encoding="utf-8")
    words: set[str] = set()
    for m in re.finditer(r"^[A-Z_]+\.2: /\(?([A-Z_|]+)\)?\(\?!", text, re.MULTILINE):
        words.update(m.group(1).split("|"))
    return frozenset(words)


KEYWORDS = _keywords()
