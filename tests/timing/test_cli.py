"""``postproc time PROGRAM --robot ID``: on the cone spiral sample."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from postproc.cli import main

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "samples" / "cone_spiral.src"

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("postproc.pipeline") is None or not SAMPLE.exists(), reason="needs postproc.pipeline and the sample"
)


def test_time_json_and_trajectory(tmp_path, capsys):
    traj = tmp_path / "traj.csv"
    code = main(["time", str(SAMPLE), "--robot", "kuka_kr210_2", "--json", "--trajectory", str(traj)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0, out
    assert out["status"] in ("ok", "limited") and out["verification"]["passed"]
    # 2.4 m of spiral at $VEL.CP 0.05 m/s, plus the PTP moves: 40-60 s
    assert 40.0 < out["cycle_time_s"] < 60.0
    assert out["verification"]["tcp_speed_ratio"] <= 1.0
    for item in out.get("limited", []):
        assert item["achievable_vel_cp"] < item["programmed_vel_cp"]
    rows = traj.read_text().splitlines()
    assert rows[0].startswith("t,a1,a2,a3,a4,a5,a6,a1_vel") and rows[0].endswith("x,y,z,tcp_speed,line")
    assert len(rows) - 1 == out["trajectory"]["rows"]
    last = np.array(rows[-1].split(","), dtype=float)
    assert last[0] == pytest.approx(out["cycle_time_s"], abs=0.004)
    assert not list(tmp_path.glob(".*.tmp"))
    # an existing trajectory is not written over without --force
    assert main(["time", str(SAMPLE), "--robot", "kuka_kr210_2", "--trajectory", str(traj)]) == 2
    capsys.readouterr()


def test_time_text_report(capsys):
    assert main(["time", str(SAMPLE), "--robot", "kuka_kr210_2", "--vel-scale", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "cycle time" in out and "verified at 1000 Hz" in out and "peak jerk" in out


def test_time_rejects_bad_scale(capsys):
    assert main(["time", str(SAMPLE), "--robot", "kuka_kr210_2", "--vel-scale", "0"]) == 2
    assert "--vel-scale" in capsys.readouterr().err
