"""The visual report: a self-contained page with the figures and the flagged lines; rendered
in headless Chromium when it is installed (Debian's chromium package), else skipped."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from postproc.cli import main

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"


@pytest.fixture(scope="module")
def page(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("html")
    shutil.copy2(SAMPLES / "wrist_pass.src", tmp / "wrist_pass.src")
    code = main(["convert", str(tmp / "wrist_pass.src"), "--robot", "kuka_kr210_2", "-o", str(tmp / "out"),
                 "--report", str(tmp / "r.json"), "--report-html", str(tmp / "html")])
    assert code == 0
    return tmp


def test_page_is_self_contained(page: Path) -> None:
    text = (page / "html" / "report.html").read_text()
    assert text.count("<img") >= 4
    assert "src='data:image/png;base64," in text
    assert "http://" not in text and "https://" not in text  # nothing loaded from elsewhere
    assert "wrist singularity" in text
    # the flagged lines carry their source text
    assert "<code>LIN {X" in text


def test_report_command_rebuilds_the_page(page: Path, capsys) -> None:
    assert main(["report", str(page / "r.json"), "-o", str(page / "again")]) == 0
    assert (page / "again" / "report.html").stat().st_size > 10_000
    (page / "bad.json").write_text(json.dumps({"format": 7}))
    assert main(["report", str(page / "bad.json"), "-o", str(page / "x")]) == 2
    assert "not a postproc report" in capsys.readouterr().err


def test_screenshot_is_not_blank(page: Path, tmp_path: Path) -> None:
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    shot = tmp_path / "shot.png"
    subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}", "--window-size=1200,2000",
         (page / "html" / "report.html").as_uri()],
        check=True, capture_output=True, timeout=120,
    )
    import matplotlib.image as mpimg
    import numpy as np

    img = mpimg.imread(shot)
    assert img.shape[0] > 500
    # not blank: many distinct colours, and not one flat colour
    assert np.std(img[..., :3]) > 0.02
    assert len(np.unique((img[..., :3] * 255).astype(int).reshape(-1, 3)[::97], axis=0)) > 20


def test_torque_report_page(tmp_path: Path) -> None:
    for name in ("cone_spiral.src", "cone_spiral.dat", "cone_spiral_forces.csv"):
        shutil.copy2(SAMPLES / name, tmp_path / name)
    code = main(["torques", str(tmp_path / "cone_spiral.src"), "--robot", "kuka_kr210_2", "--forces", str(tmp_path / "cone_spiral_forces.csv"),
                 "--align", "fraction", "--placements", "-625,0,0;0,0,0", "--report", str(tmp_path / "t.json"), "-o", str(tmp_path / "t.csv")])
    assert code == 0
    assert main(["report", str(tmp_path / "t.json"), "-o", str(tmp_path / "html")]) == 0
    text = (tmp_path / "html" / "report.html").read_text()
    assert text.count("<img") == 2 and "Torque range per joint per placement" in text
    assert "agrees with seed 001" in text or "does not agree with seed 001" in text
