"""Decoding is lossless for every byte sequence."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from postproc.krl.source import CP1252, UTF8, decode, encode


@given(st.binary(max_size=400))
@settings(max_examples=400)
def test_any_bytes_round_trip(data: bytes) -> None:
    text, encoding = decode(data)
    assert encode(text, encoding) == data


def test_utf8_and_cp1252_detection() -> None:
    assert decode("Kommentar äöü".encode())[1] == UTF8
    text, enc = decode(b"Kommentar \xe4\xf6\xfc \x81\x8d\x8f\x90\x9d")
    assert enc == CP1252
    assert text.startswith("Kommentar äöü")
    assert encode(text, enc) == b"Kommentar \xe4\xf6\xfc \x81\x8d\x8f\x90\x9d"
