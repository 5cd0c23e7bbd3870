"""The bytes and newline positions of an ASCII text, computed once per text.

The bulk scanner, the assignment scans and the IR build all need them for the same text;
a one-entry cache keyed by the text object itself (not its id, which can be reused)
spares three passes over a large program.
"""

from __future__ import annotations

import numpy as np

_last: tuple[str, np.ndarray, np.ndarray] | None = None


def ascii_index(text: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(bytes (n,) uint8, positions of '\\n' (k,) int64) of an ASCII text, or None otherwise."""
    global _last
    if _last is not None and _last[0] is text:
        return _last[1], _last[2]
    if not text.isascii():
        return None
    return _cache(text, text.encode("ascii"))


def remember(text: str, data: bytes) -> None:
    """Cache ``data`` as the bytes of ``text`` (an ASCII file's bytes decode to their own text):
    the index then reads the file's bytes instead of encoding a copy."""
    if data.isascii() and len(data) == len(text):
        _cache(text, data)


def _cache(text: str, data: bytes) -> tuple[np.ndarray, np.ndarray]:
    global _last
    b = np.frombuffer(data, dtype=np.uint8)
    nl = np.flatnonzero(b == 10)
    _last = (text, b, nl)
    return b, nl


def forget() -> None:
    """Drop the cached text (its bytes can be large)."""
    global _last
    _last = None
