"""The built LALR tables are kept in the user's own cache folder, never in a shared one."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from postproc.resources import parser_cache

ROOT = Path(__file__).resolve().parents[2]


def test_cache_file_in_a_private_folder(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("POSTPROC_NO_PARSER_CACHE", raising=False)
    path = parser_cache("krl")
    assert path == str(tmp_path / "postproc" / "krl.lark-tables")
    assert (tmp_path / "postproc").stat().st_mode & 0o077 == 0


def test_no_cache_in_a_folder_others_can_write(tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "postproc").mkdir()
    os.chmod(tmp_path / "postproc", 0o777)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert parser_cache("krl") is False
    monkeypatch.setenv("POSTPROC_NO_PARSER_CACHE", "1")
    assert parser_cache("gcode") is False


def test_a_parser_loaded_from_the_cache_parses_the_same(tmp_path: Path) -> None:
    code = ("from postproc.krl import parse_file; import sys; "
            "p = parse_file(sys.argv[1]); print(len(p.statements), len(p.motions))")
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path))
    env.pop("POSTPROC_NO_PARSER_CACHE", None)
    sample = str(ROOT / "tests" / "krl" / "data" / "motions.src")
    first = subprocess.run([sys.executable, "-c", code, sample], capture_output=True, text=True, env=env, cwd=ROOT, check=True)
    assert (tmp_path / "postproc" / "krl.lark-tables").is_file()
    second = subprocess.run([sys.executable, "-c", code, sample], capture_output=True, text=True, env=env, cwd=ROOT, check=True)
    assert first.stdout == second.stdout and first.stdout.strip()
