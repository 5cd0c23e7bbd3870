"""Golden-file cases: ``tests/golden/<stage>/<case>/``.

A case holds its input files (and/or ``case.inputs``: paths relative to the repository
root, one per line, copied in beside them), ``case.flags`` (the command line after
``postproc``, one line, parsed by the real CLI parser) and ``expected/``: ``stdout``,
``stderr``, ``exit_code`` and every file the command wrote (under ``expected/files``). ``pytest
--update-golden`` rewrites ``expected/`` and still fails, asking for a review of the diff.
"""

from __future__ import annotations

import contextlib
import io
import os
import shlex
import shutil
from dataclasses import dataclass
from pathlib import Path

from postproc.cli import main

GOLDEN = Path(__file__).parent / "golden"
ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Outcome:
    exit_code: int
    stdout: bytes
    stderr: bytes
    files: dict[str, bytes]


def cases(stage: str) -> list[Path]:
    root = GOLDEN / stage
    return sorted(p for p in root.iterdir() if (p / "case.flags").is_file()) if root.is_dir() else []


def run_case(case: Path, workdir: Path) -> Outcome:
    """Copy the case's inputs into ``workdir`` and run its command there."""
    if (case / "case.inputs").is_file():
        for rel in (case / "case.inputs").read_text().split():
            shutil.copy2(ROOT / rel, workdir / Path(rel).name)
    for item in case.iterdir():
        if item.name in ("expected", "case.flags", "case.inputs"):
            continue
        if item.is_dir():
            shutil.copytree(item, workdir / item.name)
        else:
            shutil.copy2(item, workdir / item.name)
    before = {p.relative_to(workdir).as_posix(): p.read_bytes() for p in workdir.rglob("*") if p.is_file()}
    args = shlex.split((case / "case.flags").read_text().strip())
    out = io.StringIO()
    err = io.StringIO()
    cwd = os.getcwd()
    os.chdir(workdir)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(args)
    finally:
        os.chdir(cwd)
    files = {}
    for p in sorted(workdir.rglob("*")):
        if p.is_file():
            rel = p.relative_to(workdir).as_posix()
            data = p.read_bytes()
            if rel not in before:
                files[rel] = data
            else:
                assert before[rel] == data, f"{case.name}: input {rel} was modified"
    return Outcome(code, out.getvalue().encode(), err.getvalue().encode(), files)


def expected_of(case: Path) -> Outcome:
    exp = case / "expected"
    code = int((exp / "exit_code").read_text())
    stdout = (exp / "stdout").read_bytes()
    stderr = (exp / "stderr").read_bytes() if (exp / "stderr").is_file() else b""
    files = {
        p.relative_to(exp / "files").as_posix(): p.read_bytes()
        for p in sorted((exp / "files").rglob("*"))
        if p.is_file()
    } if (exp / "files").is_dir() else {}
    return Outcome(code, stdout, stderr, files)


def write_expected(case: Path, outcome: Outcome) -> None:
    exp = case / "expected"
    if exp.exists():
        shutil.rmtree(exp)
    (exp / "files").mkdir(parents=True)
    (exp / "exit_code").write_text(f"{outcome.exit_code}\n")
    (exp / "stdout").write_bytes(outcome.stdout)
    (exp / "stderr").write_bytes(outcome.stderr)
    for rel, data in outcome.files.items():
        target = exp / "files" / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
