"""Kinematics stage: robot models, forward kinematics of every joint, analytic IK, Jacobians.

Public API (millimetres and radians; KUKA A, B, C in degrees)::

    load_robot(id_or_path) -> Robot        list_robots() -> list[str]
    pose_from_xyzabc(v) -> (..., 4, 4)     xyzabc_from_pose(T) -> (..., 6)

See ``docs/conventions.md`` for frames, branch order and the Status/Turn rules.
"""

from __future__ import annotations

from postproc.kinematics.frames import pose_from_xyzabc, xyzabc_from_pose
from postproc.kinematics.robot import Robot, list_robots, load_robot

__all__ = ["Robot", "list_robots", "load_robot", "pose_from_xyzabc", "xyzabc_from_pose"]
