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

from postproc.calibration.compensate import REASONS, Compensation, compensate
from postproc.calibration.errormap import ErrorMap, fit_errormap
from postproc.calibration.files import Calibration, load_calibration, save_calibration
from postproc.calibration.geometric import (
    COMET_NAMES,
    ErrorModel,
    GeometricModel,
    Identification,
    identify,
)
from postproc.calibration.iso9283 import cube_points, pose_accuracy
from postproc.calibration.measurements import (
    Measurements,
    pose_from_spheres,
    read_errormap_csv,
    read_measurements,
)
from postproc.calibration.plan import Plan, plan_poses
from postproc.calibration.polynomial import PolynomialModel, fit_polynomial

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
