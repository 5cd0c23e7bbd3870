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
