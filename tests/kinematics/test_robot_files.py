"""The robot library and the loader's validation."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import postproc
from postproc.errors import RobotFileError
from postproc.kinematics import list_robots, load_robot
from postproc.resources import robots_dir

EXPECTED = {
    "kuka_kr6_r700_sixx", "kuka_kr16_2", "kuka_kr120_r2500_pro", "kuka_kr125_2", "kuka_kr210_2",
    "kuka_kr210_r2700_2", "kuka_kr210_r2700_extra", "abb_irb140", "abb_irb2400_10", "abb_irb4600_60_205",
    "abb_irb460", "kuka_kr180_r3200_pa", "kuka_kr300_r2500_ultra",
}  # fmt: skip


def test_library_has_every_robot_of_the_issue():
    assert set(list_robots()) == EXPECTED


@pytest.mark.parametrize("rid", sorted(EXPECTED))
def test_robot_loads_with_sources_and_shapes(rid):
    r = load_robot(rid)
    n = r.n_axes
    assert r.id == rid and r.limits_rad.shape == (n, 2) and r.home_rad.shape == (n,)
    for a in (r.vmax_rad, r.amax_rad, r.jmax_rad):
        assert a.shape == (n,) and np.all(a > 0)
    assert all(r.source[k] for k in ("geometry", "limits", "speeds", "verified"))
    assert r.within_limits(r.home_rad)
    assert not r.limits_rad.flags.writeable


def test_reexported_from_package():
    assert postproc.load_robot is load_robot


def test_load_by_path_and_cache():
    p = robots_dir() / "abb_irb140.toml"
    assert load_robot(p).id == "abb_irb140"
    assert load_robot(str(p)) is load_robot("abb_irb140")


def test_unknown_id_lists_the_available_ones():
    with pytest.raises(RobotFileError, match="available: .*kuka_kr6_r700_sixx"):
        load_robot("kuka_kr6000")


def _write(tmp_path: Path, rid: str, text: str) -> Path:
    p = tmp_path / f"{rid}.toml"
    p.write_text(text)
    return p


def _variant(tmp_path, rid, old, new, count=1):
    text = (robots_dir() / f"{rid}.toml").read_text()
    assert old in text
    return _write(tmp_path, rid, text.replace(old, new, count))


def test_unknown_key_is_named(tmp_path):
    p = _variant(tmp_path, "kuka_kr6_r700_sixx", "c4 = 80", "c4 = 80\nc5 = 3")
    with pytest.raises(RobotFileError, match=r"kuka_kr6_r700_sixx\.toml: opw\.c5: unknown key"):
        load_robot(p)


def test_missing_limits_are_named(tmp_path):
    text = (robots_dir() / "abb_irb140.toml").read_text()
    text = re.sub(r"^limits_deg = .*\n", "", text, flags=re.MULTILINE)
    with pytest.raises(RobotFileError, match=r"axes\.limits_deg: missing"):
        load_robot(_write(tmp_path, "abb_irb140", text))


def test_wrong_geometry_is_refused(tmp_path):
    # the OPW set says c3 = 365 but the chain keeps the true forearm: must not load
    p = _variant(tmp_path, "kuka_kr6_r700_sixx", "c3 = 365", "c3 = 365.001")
    with pytest.raises(RobotFileError, match=r"opw / chain: the opw model and the chain disagree by 0\.001"):
        load_robot(p)


def test_wrong_sign_is_refused(tmp_path):
    p = _variant(tmp_path, "kuka_kr16_2", "signs = [-1, 1, 1, -1, 1, -1]", "signs = [1, 1, 1, -1, 1, -1]")
    with pytest.raises(RobotFileError, match="disagree"):
        load_robot(p)


def test_broken_parallelogram_is_refused(tmp_path):
    # a passive joint with a wrong coupling keeps the flange but opens the closed chain
    text = (robots_dir() / "abb_irb460.toml").read_text()
    block = 'name = "P1"\nparent = "A3"\nxyz_mm = [-300, 0, 0]\naxis = "y"\nangle = { A2 = 1, A3 = -1 }'
    assert block in text
    # the crank pin turns the rod: the flange is unchanged, only the closure sees it
    text = text.replace(block, block.replace("A3 = -1", "A3 = -0.5"))
    p = _write(tmp_path, "abb_irb460", text)
    with pytest.raises(RobotFileError, match=r"chain\.closure\[0\]: joints P2 and P4"):
        load_robot(p)


def test_wrong_palletizer_geometry_is_refused(tmp_path):
    p = _variant(tmp_path, "abb_irb460", "L3 = 1025", "L3 = 1024")
    with pytest.raises(RobotFileError, match="palletizer / chain"):
        load_robot(p)


@pytest.mark.parametrize(
    "old, new, pattern",
    [
        ('id = "abb_irb140"', 'id = "irb140"', r"id: 'irb140' must equal the file name"),
        ("home_deg = [0, 0, 0, 0, 0, 0]", "home_deg = [0, 0, 0, 0, 0]", r"axes\.home_deg: must be a list of 6"),
        ("[-180, 180], [-90, 110]", "[180, -180], [-90, 110]", r"axes\.limits_deg: A1: min 180 must be below max -180"),
        ('axis = "z"', 'axis = "w"', r"chain\.joint\[0\]\.axis: must be 'x', 'y' or 'z'"),
        ("angle = { A2 = 1 }", "angle = { A7 = 1 }", r"chain\.joint\[1\]\.angle\.A7: unknown axis"),
        ('kinematics = "opw"', 'kinematics = "scara"', r"kinematics: must be 'opw' or 'palletizer'"),
        ("vmax_deg_s = [250", "vmax_deg_s = [-250", r"axes\.vmax_deg_s: every value must be positive"),
    ],
)
def test_bad_values_name_the_key(tmp_path, old, new, pattern):
    p = _variant(tmp_path, "abb_irb140", old, new)
    with pytest.raises(RobotFileError, match=pattern):
        load_robot(p)


def test_invalid_toml(tmp_path):
    with pytest.raises(RobotFileError, match="not valid TOML"):
        load_robot(_write(tmp_path, "x", "id = \n"))
