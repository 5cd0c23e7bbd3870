"""The plugin interface: stdin/stdout, --json, the cell file, batches."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from postproc.cli import main

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "samples"
ROBOT = "kuka_kr210_2"


def cli(args, cwd: Path, stdin: bytes | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "postproc", *args], cwd=cwd, input=stdin, capture_output=True, env=env, timeout=120)


def test_stdin_to_stdout(tmp_path: Path) -> None:
    data = (SAMPLES / "wrist_pass.src").read_bytes()
    done = cli(["convert", "-", "--robot", ROBOT, "-o", "-"], tmp_path, stdin=data)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(b"&ACCESS RVP")
    assert b";* converted by postproc" in done.stdout
    assert b"warning: wrist singularity" in done.stderr
    assert list(tmp_path.iterdir()) == []  # nothing written to disk


def test_stdout_refused_for_programs_with_a_dat(tmp_path: Path, capsys) -> None:
    code = main(["convert", str(SAMPLES / "dat_points.src"), "--robot", ROBOT, "-o", "-"])
    assert code == 2
    assert "-o - writes a single .src" in capsys.readouterr().err
    assert main(["convert", str(SAMPLES / "wrist_pass.src"), "--robot", ROBOT, "-o", "-", "--max-lines", "100"]) == 2


def test_json_result(tmp_path: Path, capsys) -> None:
    code = main(["convert", str(SAMPLES / "unreachable.src"), "--robot", ROBOT, "-o", str(tmp_path / "o"), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and out["exit_code"] == 1 and out["status"] == "refused"
    assert out["outputs"] == []
    assert {p["line"] for p in out["problems"] if p["flag"] == "unreachable"} >= {11, 12}


def test_cell_file(tmp_path: Path, capsys) -> None:
    text = (SAMPLES / "wrist_pass.src").read_text()
    text = text.replace("$TOOL = {X 0, Y 0, Z 300, A 0, B -90, C 0}\n", "").replace("$BASE = $NULLFRAME\n", "")
    (tmp_path / "wrist_pass.src").write_text(text)
    (tmp_path / "postproc.toml").write_text(
        'format = 2\nrobot = "kuka_kr210_2"\ntool = [0, 0, 300, 0, -90, 0]\nbase = "0,0,0,0,0,0"\n[output]\ndir = "robot_out"\nreport = "r.json"\n[checks]\nwrist_deg = 0.5\n'
    )
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        code = main(["convert", "wrist_pass.src"])
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    assert code == 0, err
    assert (tmp_path / "robot_out" / "wrist_pass.src").exists()
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["settings"]["wrist_deg"] == 0.5
    assert report["tools"][0]["source"] == "--tool"
    # the command line wins over the cell file
    os.chdir(tmp_path)
    try:
        code = main(["convert", "wrist_pass.src", "--wrist", "5", "-o", "other", "--report", "r2.json"])
    finally:
        os.chdir(cwd)
    assert code == 0
    assert json.loads((tmp_path / "r2.json").read_text())["settings"]["wrist_deg"] == 5.0


@pytest.mark.parametrize(
    "content,message",
    [
        ('robot = "kuka_kr210_2"\ncolour = "red"\n', "colour: unknown key"),
        ('format = 2\nrobot = "kuka_kr210_2"\ntool = [1, 2]\n', "tool: expected 6 numbers"),
        ('robot = "kuka_kr210_2"\ntool = [300, 0, 0, 0, 0, 0]\n', "tool without format = 2"),
        ('format = 1\nrobot = "kuka_kr210_2"\n', "format: 1 is not supported (this version reads 2)"),
        ('robot = 5\n', "robot: expected str"),
        ('robot = "kuka_kr210_2"\n[checks]\nwrist_deg = "x"\n', "checks.wrist_deg: expected"),
        ("robot = \n", "not valid TOML"),
    ],
)
def test_bad_cell_files(tmp_path: Path, capsys, content: str, message: str) -> None:
    cell = tmp_path / "cell.toml"
    cell.write_text(content)
    code = main(["check", str(SAMPLES / "wrist_pass.src"), "--cell", str(cell)])
    assert code == 2
    assert message in capsys.readouterr().err


def test_batch_in_parallel(tmp_path: Path, capsys) -> None:
    programs = [str(SAMPLES / n) for n in ("wrist_pass.src", "turn_change.src", "unreachable.src")]
    code = main(["convert", *programs, "--robot", ROBOT, "-o", str(tmp_path / "o"), "-j", "2", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 1
    assert doc["summary"] == {"written": 2, "refused": 1, "error": 0}
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["turn_change.src", "wrist_pass.src"]


def test_no_robot_anywhere(tmp_path: Path, capsys) -> None:
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        code = main(["check", str(SAMPLES / "wrist_pass.src")])
    finally:
        os.chdir(cwd)
    assert code == 2 and "no robot" in capsys.readouterr().err


def test_cell_file_output_style_for_gcode(tmp_path: Path, capsys) -> None:
    (tmp_path / "cell.toml").write_text(
        'format = 2\nrobot = "kuka_kr210_2"\ntool = "0,0,200,0,-90,0"\nbase = "1800,0,600,0,0,0"\n[output]\npoints = "dat"\n'
    )
    code = main(["convert", str(SAMPLES / "gcode" / "demo_part.ngc"), "--cell", str(tmp_path / "cell.toml"), "-o", str(tmp_path / "o"), "--no-timing"])
    assert code == 0, capsys.readouterr().err
    assert (tmp_path / "o" / "demo_part.dat").exists()  # points declared in the .dat
    (tmp_path / "bad.toml").write_text('robot = "kuka_kr210_2"\n[output]\npoints = "sideways"\n')
    assert main(["check", str(SAMPLES / "wrist_pass.src"), "--cell", str(tmp_path / "bad.toml")]) == 2
    assert "output.points: expected one of inline, dat" in capsys.readouterr().err


def test_cell_file_that_cannot_be_read_is_an_input_error(tmp_path: Path) -> None:
    from postproc.cellfile import load_cell_file
    from postproc.errors import InputError

    folder = tmp_path / "postproc.toml"
    folder.mkdir()  # a folder where the file should be: read fails with an OSError
    with pytest.raises(InputError, match="cannot read"):
        load_cell_file(folder)
    latin = tmp_path / "cell.toml"
    latin.write_bytes('robot = "kuka_kr210_2" # d\xe9j\xe0\n'.encode("latin-1"))
    with pytest.raises(InputError, match="not UTF-8"):
        load_cell_file(latin)
