"""Every file of the shared corpus parses, round-trips byte for byte, and the fast path
gives exactly the IR of the grammar alone."""

from __future__ import annotations

from pathlib import Path

import pytest

from postproc.krl import emit_bytes, parse_bytes
from tests.conftest import CORPUS

DATA = Path(__file__).parent / "data"
CORPUS_FILES = sorted((CORPUS / "krl").glob("*")) if (CORPUS / "krl").is_dir() else []
OWN_FILES = sorted(DATA.glob("*"))


@pytest.mark.parametrize("path", CORPUS_FILES + OWN_FILES, ids=lambda p: p.name[-60:])
def test_parse_roundtrip_and_fast_path_equivalence(path: Path) -> None:
    data = path.read_bytes()
    fast = parse_bytes(data, str(path))
    assert emit_bytes(fast) == data
    slow = parse_bytes(data, str(path), use_fast_path=False)
    assert emit_bytes(slow) == data
    assert fast.same_ir(slow)


def test_corpus_is_present_or_skipped() -> None:
    if not CORPUS_FILES:
        pytest.skip("../shared/corpus/krl is not here")
    assert len(CORPUS_FILES) >= 40


def test_nx_cam_program_rows() -> None:
    """The NX CAM program: 7,617 LIN and the PTPs with E1..E6 on a rail, all in the table."""
    path = CORPUS / "krl" / "HugoDanielson__Gcode2krl__sticky.dat"
    if not path.exists():
        pytest.skip("corpus missing")
    program = parse_bytes(path.read_bytes(), str(path))
    t = program.motions
    import numpy as np

    from postproc.krl.ir import MOTION_KINDS

    assert int(np.sum(t.kind == MOTION_KINDS.index("LIN"))) == 7617
    # every row has E1..E6 (slots 6-11) and E2 = 850 as written
    assert np.all(t.mask & 0xFC0 == 0xFC0)
    assert np.all(t.values[:, 7] == 850.0)
    # the row's line number points at a line that starts with its keyword
    lines = program.text.split("\n")
    for r in (0, 1, 100, len(t) - 1):
        assert lines[t.line[r] - 1].lstrip().upper().startswith(MOTION_KINDS[t.kind[r]])
        assert program.text[t.start[r] : t.end[r]].endswith("}") or program.text[t.start[r] : t.end[r]].upper().endswith(("C_DIS", "C_PTP", "C_VEL", "C_ORI"))
