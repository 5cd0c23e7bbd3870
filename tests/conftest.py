from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CORPUS = ROOT.parent / "shared" / "corpus"


def corpus_dir(kind: str) -> Path:
    """``../shared/corpus/<kind>``, or skip the test with a message when it is absent (a fresh clone)."""
    path = CORPUS / kind
    if not path.is_dir():
        pytest.skip(f"{path} is not here (the shared corpus sits beside the repository only in the workspace)")
    return path


def corpus_params(kind: str, keep=lambda path: True) -> list:
    """Parameters of a test over ``../shared/corpus/<kind>`` files (those ``keep`` accepts), or one
    skipped parameter that says why when the corpus is absent (a fresh clone)."""
    path = CORPUS / kind
    if not path.is_dir():
        why = f"{path} is not here (the shared corpus sits beside the repository only in the workspace)"
        return [pytest.param(None, id="no-corpus", marks=pytest.mark.skip(reason=why))]
    return [pytest.param(p, id=p.name[-50:]) for p in sorted(path.iterdir()) if keep(p)]


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--update-golden",
        action="store_true",
        default=False,
        help="rewrite the expected files of tests/golden and fail, asking for a review of the diff",
    )


@pytest.fixture
def update_golden(request: pytest.FixtureRequest) -> bool:
    return bool(request.config.getoption("--update-golden"))
