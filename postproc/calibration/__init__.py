"""Calibration and compensation: identified kinematic parameters, error maps, polynomial models, ISO 9283.

Public API (millimetres and radians inside; files in mm and degrees; ``docs/calibration.md``)::

    read_measurements(path) -> Measurements          pose_from_spheres(s1, s2, s3) -> (N, 4, 4)
    identify(robot, joints, positions, ...) -> Identification         (geometric model)
    fit_errormap(commanded, errors, abc_deg, ...) -> ErrorMap
    fit_polynomial(robot, joints, poses, ...) -> PolynomialModel
    load_calibration(path, robot) -> Calibration     save_calibration(calibration, path)
    compensate(calibration, robot, flange2robot, joints, *, tool2flange) -> Compensation
    plan_poses(robot, n, ...) -> Plan                cube_points(centre, edge), pose_accuracy(...)
"""

from __future__ import annotations

import importlib

# what convert needs, imported now (``compensate`` the function must shadow its submodule)
from postproc.calibration.compensate import REASONS, Compensation, compensate
from postproc.calibration.files import Calibration, load_calibration, save_calibration

# The other names and the submodule that holds each: imported when first used (PEP 562), so
# that ``convert --calibration`` does not pay for what only identification needs (pandas).
_WHERE = {
    "REASONS": "compensate", "Compensation": "compensate", "compensate": "compensate",
    "ErrorMap": "errormap", "fit_errormap": "errormap",
    "Calibration": "files", "load_calibration": "files", "save_calibration": "files",
    "COMET_NAMES": "geometric", "ErrorModel": "geometric", "GeometricModel": "geometric",
    "Identification": "geometric", "identify": "geometric",
    "cube_points": "iso9283", "pose_accuracy": "iso9283",
    "Measurements": "measurements", "pose_from_spheres": "measurements",
    "read_errormap_csv": "measurements", "read_measurements": "measurements",
    "Plan": "plan", "plan_poses": "plan",
    "PolynomialModel": "polynomial", "fit_polynomial": "polynomial",
}


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))


__all__ = [
    "COMET_NAMES",
    "REASONS",
    "Calibration",
    "Compensation",
    "ErrorMap",
    "ErrorModel",
    "GeometricModel",
    "Identification",
    "Measurements",
    "Plan",
    "PolynomialModel",
    "compensate",
    "cube_points",
    "fit_errormap",
    "fit_polynomial",
    "identify",
    "load_calibration",
    "plan_poses",
    "pose_accuracy",
    "pose_from_spheres",
    "read_errormap_csv",
    "read_measurements",
    "save_calibration",
]
