"""``postproc robots``, ``fk`` and ``ik``."""

from __future__ import annotations

import json

from postproc.cli import main


def test_robots_lists_the_library(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    assert "kuka_kr210_2" in out and "abb_irb460" in out and "palletizer" in out
    assert main(["robots", "--json", "kuka_kr6_r700_sixx"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["limits_deg"][0] == [-170.0, 170.0] and info["branches"] == 8


def test_fk_home_kr6(capsys):
    assert main(["fk", "kuka_kr6_r700_sixx", "0", "-90", "90", "0", "0", "0"]) == 0
    out = capsys.readouterr().out
    assert "X 470.0000, Y 0.0000, Z 750.0000" in out
    assert "S 'B010' (2) T 'B000010' (2)" in out
    assert main(["fk", "--json", "kuka_kr6_r700_sixx", "0", "-90", "90", "0", "0", "0", "--frames"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["S"] == 2 and d["frames_mm"]["A5"] == [390.0, 0.0, 750.0]


def test_ik_prints_every_solution_and_round_trips(capsys):
    assert main(["ik", "--json", "kuka_kr210_2", "1500", "200", "1200", "30", "60", "-20"]) == 0
    d = json.loads(capsys.readouterr().out)
    sols = [s for s in d["solutions"] if s["reachable"]]
    assert len(d["solutions"]) == 8 and len(sols) >= 4
    for s in sols:
        assert main(["fk", "--json", "kuka_kr210_2", *map(str, s["joints_deg"])]) == 0
        p = json.loads(capsys.readouterr().out)["pose"]
        assert abs(p["X"] - 1500) < 1e-6 and abs(p["Z"] - 1200) < 1e-6 and abs(p["B"] - 60) < 1e-6
        assert s["status_turn"].startswith("S 'B")


def test_ik_unreachable_is_a_finding(capsys):
    assert main(["ik", "kuka_kr6_r700_sixx", "9000", "0", "0", "0", "0", "0"]) == 1
    assert "0 of 8 branches reachable" in capsys.readouterr().out


def test_bad_input_exits_2(capsys):
    assert main(["fk", "kuka_kr6_r700_sixx", "0", "1"]) == 2
    assert "expected 6 numbers" in capsys.readouterr().err
    assert main(["ik", "no_such_robot", "1", "2", "3", "0", "0", "0"]) == 2
    assert "available:" in capsys.readouterr().err
    assert main(["ik", "kuka_kr6_r700_sixx", "1", "2", "x", "0", "0", "0"]) == 2
