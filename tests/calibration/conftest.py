"""Shared cases of the calibration tests: a simulated KR 125/2 with the seed 003 table 1 errors."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from postproc.calibration import identify
from postproc.calibration import simulate as sim
from postproc.kinematics import load_robot
from postproc.kinematics.frames import transform

ROBOT = "kuka_kr125_2"
#: 1 m cube in front of the KR 125/2 (robot base, mm) and the measured point on the tool (off the flange axis).
CUBE = (np.array([1500.0, 0.0, 1000.0]), 1000.0)
TOOL_POINT = np.array([40.0, 60.0, 250.0])  # flange frame, Z out of the flange
NOISE_MM = 0.02


@pytest.fixture(scope="session")
def kr125():
    return load_robot(ROBOT)


@pytest.fixture(scope="session")
def comet(kr125):
    """50 measured poses of the seed 003 robot (table 1 offsets + random link errors), 20 µm noise,
    30 held-out poses, and the identification."""
    spec = sim.preset("comet", seed=3)
    meas, truth = sim.simulate_measurements(kr125, spec, 50, noise_mm=NOISE_MM, cube=CUBE, seed=1)
    val, _ = sim.simulate_measurements(kr125, spec, 30, noise_mm=NOISE_MM, cube=CUBE, seed=2)
    ident = identify(kr125, meas.joints, meas.positions, tool_point=TOOL_POINT, validation=(val.joints, val.positions))
    return SimpleNamespace(spec=spec, truth=truth, meas=meas, val=val, ident=ident, robot=kr125)


def tool_transform(point=TOOL_POINT):
    return transform(None, np.asarray(point, dtype=np.float64))
