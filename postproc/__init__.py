"""postproc: CAM post-processing and toolpath adaptation for industrial robots.

Millimetres and degrees at file boundaries, radians inside; KUKA A, B, C are
rotations about Z, Y, X (R = Rz(A)·Ry(B)·Rx(C)).
"""

from __future__ import annotations

__version__ = "0.1.0"

from postproc.errors import FindingsError, InputError, PostprocError  # noqa: E402

__all__ = ["FindingsError", "InputError", "PostprocError", "__version__"]

from postproc.pipeline import ConvertResult as Result  # noqa: E402
from postproc.pipeline import Settings, convert  # noqa: E402

__all__ += ["Result", "Settings", "convert"]

try:  # the kinematics stage re-exports its API here
    from postproc.kinematics import Robot, load_robot  # noqa: F401

    __all__ += ["Robot", "load_robot"]
except ImportError:  # pragma: no cover - only while the stage is being built
    pass
