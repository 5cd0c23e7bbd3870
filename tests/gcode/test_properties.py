"""Property tests of the G-code parser (hypothesis): words survive any spelling LinuxCNC
accepts, expressions evaluate as LinuxCNC's precedence says, and no text crashes it."""

from __future__ import annotations

import math

from hypothesis import assume, given, settings
from hypothesis import strategies as st

from postproc.errors import InputError
from postproc.gcode.expr import evaluate
from postproc.gcode.ir import BadLine, Block, Num
from postproc.gcode.parser import parse_line
from postproc.gcode.source import CommentError, normalize

LETTERS = "abcdefghijklmpqrstuvwxyz"


class NoParams:
    def number(self, index):
        return 0.0

    def named(self, name):
        raise AssertionError(name)

    def exists(self, name):
        return False


def _spell_number(draw, value: float) -> str:
    text = repr(round(value, 6))
    if "e" in text:
        text = f"{value:.6f}"
    if text.startswith("0.") and draw(st.booleans()):
        text = text[1:]  # ".5"
    if text.startswith("-0.") and draw(st.booleans()):
        text = "-" + text[2:]
    if text.endswith(".0") and text[:-2].lstrip("+-").isdigit() and draw(st.booleans()):
        text = text[:-1]  # "5."
    if not text.startswith("-") and draw(st.booleans()):
        text = "+" + text
    return text


@st.composite
def blocks(draw):
    letters = draw(st.lists(st.sampled_from(LETTERS), min_size=1, max_size=8, unique=True))
    words = []
    pieces = []
    for letter in letters:
        value = draw(st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False))
        text = _spell_number(draw, value)
        words.append((letter, float(text)))
        spelled = draw(st.sampled_from([letter, letter.upper()]))
        # blanks anywhere outside comments, comments between words
        spaced = "".join(ch + draw(st.sampled_from(["", "", " ", "\t"])) for ch in spelled + text)
        pieces.append(spaced)
        if draw(st.integers(0, 5)) == 0:
            pieces.append(draw(st.sampled_from(["(a comment)", "(MSG, x)", "( )"])))
    sep = draw(st.sampled_from(["", " ", "  "]))
    return sep.join(pieces), words


@settings(max_examples=300, deadline=None)
@given(case=blocks())
def test_words_survive_any_spelling(case) -> None:
    text, words = case
    block = parse_line(text, 1)
    assert isinstance(block, Block), (text, block)
    got = [(w.letter, w.value.value) for w in block.words]
    assert all(isinstance(w.value, Num) for w in block.words)
    assert got == words, text


def _eval_tree(tree) -> float:
    op, *args = tree
    if op == "num":
        return args[0]
    a, b = _eval_tree(args[0]), _eval_tree(args[1])
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        return a * b
    if op == "/":
        return a / b
    if op == "gt":
        return 1.0 if a > b else 0.0
    if op == "and":
        return 1.0 if (a != 0 and b != 0) else 0.0
    raise AssertionError(op)


PRECEDENCE = {"and": 2, "gt": 3, "+": 4, "-": 4, "*": 5, "/": 5}


def _render(tree, parent: int = 0, right: bool = False) -> str:
    """Text with brackets only where LinuxCNC's precedence (left associative) needs them."""
    op, *args = tree
    if op == "num":
        return repr(args[0]) if args[0] >= 0 else f"[0-{-args[0]!r}]"
    p = PRECEDENCE[op]
    text = f"{_render(args[0], p)} {op} {_render(args[1], p, True)}"
    if p < parent or (right and p == parent):
        return f"[{text}]"
    return text


trees = st.recursive(
    st.floats(0.5, 50, allow_nan=False).map(lambda v: ("num", round(v, 3))),
    lambda sub: st.tuples(st.sampled_from(["+", "-", "*", "/", "gt", "and"]), sub, sub),
    max_leaves=12,
)


@settings(max_examples=300, deadline=None)
@given(tree=trees)
def test_expressions_follow_linuxcnc_precedence(tree) -> None:
    try:
        want = _eval_tree(tree)
    except ZeroDivisionError:
        assume(False)
    text = f"X[{_render(tree)}]"
    block = parse_line(text, 1)
    assert isinstance(block, Block), text
    got = evaluate(block.words[0].value, NoParams())
    assert math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-9), text


@settings(max_examples=500, deadline=None)
@given(text=st.text(alphabet=st.characters(codec="utf-8", exclude_characters="\n"), max_size=60))
def test_any_text_parses_or_fails_with_a_position(text: str) -> None:
    item = parse_line(text, 7, "f.ngc")
    assert item is None or isinstance(item, (Block, BadLine))
    if isinstance(item, BadLine):
        err = item.error
        assert isinstance(err, InputError)
        assert err.span.line == 7 and 1 <= err.span.column <= len(text) + 1
        assert err.render().startswith("f.ngc:7:")


@settings(max_examples=300, deadline=None)
@given(text=st.text(alphabet=st.sampled_from(list("gxyz1.5 \t()ABC;;")), max_size=40))
def test_normalize_maps_back_to_the_source(text: str) -> None:
    try:
        norm = normalize(text)
    except CommentError as exc:
        assert 1 <= exc.column <= len(text)
        return
    assert len(norm.columns) == len(norm.text)
    for ch, col in zip(norm.text, norm.columns):
        assert text[col - 1].lower() == ch.lower()
    outside = norm.text.split(";", 1)[0]
    inside = False
    for ch in outside:
        if inside:
            inside = ch != ")"
        elif ch == "(":
            inside = True
        else:
            assert ch not in " \t" and not ch.isupper()
