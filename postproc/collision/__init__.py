"""Collision checking: the robot's links and tool against the cell and each other, along the path.

Public API (millimetres, radians; ``docs/collision.md``)::

    load_cell_geometry(path) -> CellGeometry
    check_collisions(robot, joints, lines, continuous, *, tool2flange, geometry,
                     margin_mm=5.0, step_mm=5.0, interpolation="auto") -> CollisionResult

Needs python-fcl (distance and contact queries) and, for meshes, trimesh. The cell file is
read by :func:`load_cell_geometry`; :func:`check_collisions` is pure.
"""

from __future__ import annotations

from postproc.collision.cellfile import (
    DEFAULT_TOOL_RADIUS_MM,
    Body,
    CellGeometry,
    CellGeometryError,
    load_cell_geometry,
)
from postproc.collision.check import CollisionResult, Hit, check_collisions
from postproc.collision.links import RobotLinks
from postproc.collision.shapes import Shape, load_mesh, primitive

__all__ = [
    "DEFAULT_TOOL_RADIUS_MM",
    "Body",
    "CellGeometry",
    "CellGeometryError",
    "CollisionResult",
    "Hit",
    "RobotLinks",
    "Shape",
    "check_collisions",
    "load_cell_geometry",
    "load_mesh",
    "primitive",
]
