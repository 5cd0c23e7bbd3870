"""Shared helpers of the kinematics tests (not a conftest: imported explicitly)."""

from __future__ import annotations

import numpy as np

from postproc.kinematics import list_robots, load_robot
from postproc.kinematics.frames import rotation_angle_between

ALL = list_robots()
ARMS = [r for r in ALL if load_robot(r).opw is not None]
PALLETIZERS = [r for r in ALL if load_robot(r).pallet is not None]


def random_joints(robot, n: int, seed: int = 0, margin_deg: float = 0.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lim = robot.limits_rad
    m = np.deg2rad(margin_deg)
    return rng.uniform(lim[:, 0] + m, lim[:, 1] - m, size=(n, robot.n_axes))


def pose_errors(T1: np.ndarray, T2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position error (mm) and rotation angle (rad) between pose stacks (..., 4, 4)."""
    dp = np.linalg.norm(T1[..., :3, 3] - T2[..., :3, 3], axis=-1)
    dr = rotation_angle_between(T1[..., :3, :3], T2[..., :3, :3])
    return dp, dr


def angle_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a − b| modulo 2π, in [0, π]."""
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)
