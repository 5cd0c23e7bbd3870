"""Golden cases of G-code -> KRL (``tests/gcode/golden/<case>/``), run through
``postproc.gcode.convert_gcode`` (the CLI's ``postproc convert PART.nc`` calls it).

A case is ``case.toml``: ``input`` (a path relative to the repository root), ``robot``,
``tool``, ``base``, optional ``machine`` and ``[options]`` (the G-code options), and
``expected/``: every file written, plus ``result.txt`` (status, exit code and the problems
with their G-code lines). ``pytest --update-golden`` rewrites ``expected/`` and fails.
"""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path

from postproc.gcode import convert_gcode
from tests.conftest import ROOT

GOLDEN = Path(__file__).parent / "golden"


def cases() -> list[Path]:
    return sorted(p for p in GOLDEN.iterdir() if (p / "case.toml").is_file()) if GOLDEN.is_dir() else []


def run(case: Path, workdir: Path) -> dict[str, bytes]:
    spec = tomllib.loads((case / "case.toml").read_text())
    src = ROOT / spec["input"]
    local = workdir / src.name
    shutil.copy2(src, local)
    machine = str(ROOT / spec["machine"]) if "machine" in spec else None
    options = dict(spec.get("options", {}))
    for key in ("tool_table", "mcodes", "offsets", "parameters"):
        if key in options and isinstance(options[key], str) and (ROOT / options[key]).is_file():
            options[key] = str(ROOT / options[key])
    out = workdir / "out"
    result = convert_gcode(local, spec["robot"], tool=spec["tool"], base=spec["base"], outdir=out,
                           machine=machine, **options)
    files = {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    lines = [f"status {result.status}", f"exit_code {result.exit_code}", f"motions {len(result.toolpath)}"]
    lines += [f"{src.name}:{p.line}: {'error' if p.error else 'warning'}: {p.message}" for p in result.problems]
    files["result.txt"] = ("\n".join(lines) + "\n").encode()
    return files


def expected(case: Path) -> dict[str, bytes]:
    exp = case / "expected"
    return {p.relative_to(exp).as_posix(): p.read_bytes() for p in sorted(exp.rglob("*")) if p.is_file()}


def write_expected(case: Path, files: dict[str, bytes]) -> None:
    exp = case / "expected"
    if exp.exists():
        shutil.rmtree(exp)
    exp.mkdir(parents=True)
    for rel, data in files.items():
        (exp / rel).parent.mkdir(parents=True, exist_ok=True)
        (exp / rel).write_bytes(data)
