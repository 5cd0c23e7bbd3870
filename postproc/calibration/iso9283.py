"""ISO 9283 pose accuracy and repeatability on the five points of the test cube (seed 003 §4.3).

The test cube sits in the work space; its diagonal plane through the edge (y−, z−) and the
opposite edge (y+, z+) carries the five points: P1 at the centre, P2 … P5 on the plane's
diagonals at 10 % of the diagonal's length from the corners C1 (−,−,−), C2 (+,−,−),
C7 (+,+,+), C8 (−,+,+), i.e. P = P1 + 0.8·(C − P1).

AP_P = ‖x̄ − x_c‖, the distance from the commanded point to the barycentre of the attained
positions over the cycles (eq. 12 of seed 003); RP_P = l̄ + 3·S_l with l the distances of
the attained positions from their barycentre.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Corners of the diagonal plane (signs of x, y, z), in the order of P2 … P5.
PLANE_CORNERS = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, 1], [-1, 1, 1]], dtype=np.float64)


def cube_points(centre: ArrayLike, edge: float) -> NDArray[np.float64]:
    """P1 … P5 (5, 3) mm of a test cube of ``edge`` mm centred at ``centre`` (3,)."""
    c = np.asarray(centre, dtype=np.float64).reshape(3)
    corners = c + 0.5 * float(edge) * PLANE_CORNERS
    return np.vstack([c, c + 0.8 * (corners - c)])


def pose_accuracy(commanded: ArrayLike, attained: ArrayLike) -> dict[str, NDArray[np.float64]]:
    """AP per point. ``commanded`` (n, 3); ``attained`` (cycles, n, 3) or (n, 3) for one cycle.

    Returns ``AP`` (n,), ``APx``, ``APy``, ``APz`` (n,) signed, ``barycentre`` (n, 3), ``RP`` (n,).
    """
    xc = np.asarray(commanded, dtype=np.float64)
    xa = np.asarray(attained, dtype=np.float64)
    if xa.ndim == 2:
        xa = xa[None]
    bar = xa.mean(axis=0)
    d = bar - xc
    dev = np.linalg.norm(xa - bar, axis=2)  # (cycles, n)
    s = dev.std(axis=0, ddof=1) if xa.shape[0] > 1 else np.zeros(xa.shape[1])
    return {
        "AP": np.linalg.norm(d, axis=1),
        "APx": d[:, 0],
        "APy": d[:, 1],
        "APz": d[:, 2],
        "barycentre": bar,
        "RP": dev.mean(axis=0) + 3.0 * s,
    }


def summary(distances: ArrayLike) -> dict[str, float]:
    """mean, max and rms (mm) of distances."""
    d = np.asarray(distances, dtype=np.float64)
    return {"mean_mm": float(d.mean()), "max_mm": float(d.max()), "rms_mm": float(np.sqrt(np.mean(d * d)))}
