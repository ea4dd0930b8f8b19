"""Head rotation: Euler angles in degrees about O, with UsdGeomXformOp's order meaning.

``order="XYZ"`` turns about X first, then Y, then Z (as ``xformOp:rotateXYZ``
and Maya's default ``xyz``). Points are rows: ``posed = points @ R.T``.
"""

from __future__ import annotations

import numpy as np

from .model import ROTATION_ORDERS, as_points


def _axis(axis: str, degrees: float) -> np.ndarray:
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    if axis == "X":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "Y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def matrix(angles_deg, order: str = "XYZ") -> np.ndarray:
    """The (3, 3) column-vector rotation matrix for (Rx, Ry, Rz) in degrees."""
    if order not in ROTATION_ORDERS:
        raise ValueError(f"rotation order must be one of {', '.join(ROTATION_ORDERS)}, got {order!r}")
    angles = np.asarray(angles_deg, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(angles)):
        raise ValueError(f"rotation angles must be finite, got {angles.tolist()}")
    by_axis = dict(zip("XYZ", angles))
    r = np.eye(3)
    for axis in order:  # first axis applied first: R = R_last @ ... @ R_first
        r = _axis(axis, by_axis[axis]) @ r
    return r


def pose(points, angles_deg, order: str = "XYZ") -> np.ndarray:
    """Turn ``points`` ((n, 3), face frame) about O by the head rotation."""
    return as_points(points) @ matrix(angles_deg, order).T


def unpose(points, angles_deg, order: str = "XYZ") -> np.ndarray:
    """Undo :func:`pose`: return the head to zero rotation, as the paper did before measuring."""
    return as_points(points) @ matrix(angles_deg, order)
