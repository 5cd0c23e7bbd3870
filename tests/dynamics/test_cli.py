"""``postproc torques``: outputs, their format, exit codes, nothing left behind on error."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from postproc.cli import main
from tests.dynamics.helpers import FORCES, PLACEMENTS, ROOT, SAMPLE, cone_series

BASE_ARGS = ["--robot", "kuka_kr210_2", "--forces", str(FORCES), "--align", "fraction", "--lines", "24-2524"]


def _files(d):
    return sorted(p.name for p in d.iterdir())


def test_torques_table_report_and_json(tmp_path, capsys):
    out, table, report = tmp_path / "torques.csv", tmp_path / "placements.csv", tmp_path / "report.json"
    code = main(["torques", str(SAMPLE), *BASE_ARGS, "--placements", PLACEMENTS, "--optimize", "x=-400:0,rz=-10:10",
                 "--maxiter", "1", "--table", str(table), "--report", str(report), "-o", str(out), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0
    assert _files(tmp_path) == ["placements.csv", "report.json", "torques.csv"]
    assert json.loads(report.read_text()) == doc
    rows = out.read_text().splitlines()
    assert rows[0] == "t,line,a1,a2,a3,a4,a5,a6,fx,fy,fz,mx,my,mz,tau1,tau2,tau3,tau4,tau5,tau6"
    s = cone_series()
    assert len(rows) - 1 == len(s) == doc["alignment"]["rows"] == 2073
    cells = rows[1].split(",")
    assert all(len(c.split(".")[1]) == 6 for i, c in enumerate(cells) if i != 1)  # 6 decimals, line an integer
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 0], s.t, atol=5e-7)
    np.testing.assert_array_equal(data[:, 1], s.line)
    np.testing.assert_allclose(data[:, 2:8], np.degrees(s.q), atol=5e-7)
    np.testing.assert_allclose(data[:, 8:14], s.wrench, atol=5e-7)
    np.testing.assert_allclose(data[:, 14:], s.tau, atol=5e-7)
    # summary: per-axis min/max/range (seed 001 tables 1, 2), the study, the trend, the optimum
    assert doc["torques"]["range"]["A2"] == pytest.approx(np.ptp(s.tau[:, 1]), abs=1e-6)
    labels = [p["label"] for p in doc["placements"]]
    assert labels == ["X-625", "X-312.5", "given", "X+200", "X+625", "optimized"]
    assert [p["status"] for p in doc["placements"][:5]] == ["ok", "ok", "ok", "ok", "refused"]
    verdicts = {a["axis"]: a["verdict"] for a in doc["seed_001"]["axes"]}
    assert verdicts["A1"] == verdicts["A2"] == "falls"
    o = doc["optimize"]
    assert o["improved"] and o["best"]["value"] < o["given"]["value"]
    assert -400.0 <= o["best"]["dx"] <= 0.0 and -10.0 <= o["best"]["rz_deg"] <= 10.0 and o["best"]["dy"] == 0.0
    trows = table.read_text().splitlines()
    assert trows[0].startswith("placement,dx,dy,dz,rz,base_x,base_y,base_z,distance,status,errors,warnings,")
    assert len(trows) == 1 + 6 and trows[5].startswith("X+625,625.000000,") and ",refused," in trows[5]


def test_markdown_report_says_whether_we_agree_with_seed_001(tmp_path, capsys):
    report = tmp_path / "report.md"
    code = main(["torques", str(SAMPLE), *BASE_ARGS, "--placements", "-625,0,0;0,0,0", "--report", str(report),
                 "-o", str(tmp_path / "t.csv")])
    text = capsys.readouterr().out
    assert code == 0
    md = report.read_text()
    assert md.startswith("# Process torques: ") and "| A1 |" in md
    for doc in (text, md):
        assert "seed 001 found the A1-A3 torque ranges fall as the workpiece comes closer" in doc
        assert "A1: falls as the workpiece comes closer: agrees" in doc
        assert "A2: falls as the workpiece comes closer: agrees" in doc


def test_bad_log_is_exit_2_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,fx,fy\n0,1,2\n0.02,1,2\n")
    code = main(["torques", str(SAMPLE), "--robot", "kuka_kr210_2", "--forces", str(bad), "-o", str(tmp_path / "t.csv")])
    assert code == 2
    assert "missing column fz" in capsys.readouterr().err
    assert _files(tmp_path) == ["bad.csv"]


def test_error_after_the_timing_leaves_no_file(tmp_path, capsys):
    code = main(["torques", str(SAMPLE), *BASE_ARGS[:4], "--lines", "9000-9100", "-o", str(tmp_path / "t.csv"),
                 "--table", str(tmp_path / "p.csv"), "--placements", "0,0,0"])
    assert code == 2
    assert "no motion of the program is on these lines" in capsys.readouterr().err
    assert _files(tmp_path) == []


def test_existing_outputs_inputs_and_option_errors(tmp_path, capsys):
    out = tmp_path / "t.csv"
    out.write_text("keep")
    args = ["torques", str(SAMPLE), "--robot", "kuka_kr210_2", "--forces", str(FORCES)]
    assert main([*args, "-o", str(out)]) == 2
    assert "use --force" in capsys.readouterr().err and out.read_text() == "keep"
    assert main([*args, "-o", str(FORCES)]) == 2
    assert "overwrite an input" in capsys.readouterr().err
    copy = tmp_path / "prog"
    copy.mkdir()
    for suffix in (".src", ".dat"):
        shutil.copy(SAMPLE.with_suffix(suffix), copy / f"cone_spiral{suffix}")
    for target in ("cone_spiral.dat", "cone_spiral.src"):  # not even with --force
        assert main(["torques", str(copy / "cone_spiral.src"), *args[2:], "-o", str(copy / target), "--force"]) == 2
        assert "overwrite an input" in capsys.readouterr().err
    shutil.rmtree(copy)
    assert main([*args, "-o", str(tmp_path / "a.csv"), "--table", str(tmp_path / "a.csv"), "--placements", "0,0,0"]) == 2
    assert main([*args, "-o", str(tmp_path / "a.csv"), "--table", str(tmp_path / "b.csv")]) == 2
    assert "--table needs" in capsys.readouterr().err
    for bad in (["--placements", "1,2"], ["--optimize", "q=1:2"], ["--maxiter", "0"], ["--weights", "1,1"],
                ["--lines", "x"], ["--time-offset", "nan"], ["--margin", "-1"]):
        assert main([*args, "-o", str(tmp_path / "a.csv"), *bad]) == 2, bad
    for bad in (["--align", "speed"], ["--forces-frame", "world"]):  # argparse's choices: usage errors
        with pytest.raises(SystemExit) as exc:
            main([*args, "-o", str(tmp_path / "a.csv"), *bad])
        assert exc.value.code == 2
    assert _files(tmp_path) == ["t.csv"]


def test_a_program_that_cannot_be_configured_is_exit_1(tmp_path, capsys):
    src = ROOT / "samples" / "unreachable.src"
    shutil.copy(src, tmp_path / src.name)
    code = main(["torques", str(tmp_path / src.name), "--robot", "kuka_kr210_2", "--forces", str(FORCES),
                 "--tool", "0,0,300,0,-90,0", "-o", str(tmp_path / "t.csv")])
    err = capsys.readouterr().err
    assert code == 1 and "no torques" in err
    assert _files(tmp_path) == [src.name]
