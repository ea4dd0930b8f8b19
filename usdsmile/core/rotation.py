"""Rotations: the head rotation as Euler angles in degrees about O (UsdGeomXformOp's order
meaning), quaternions and rotation vectors, and turns weighted over a bake's timeline.

``order="XYZ"`` turns about X first, then Y, then Z (as ``xformOp:rotateXYZ``
and Maya's default ``xyz``). Points are rows: ``posed = points @ R.T``.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.errors import InputError
from usdsmile.core.model import ROTATION_ORDERS, as_points


def _axis(axis: str, degrees: float) -> np.ndarray:
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    if axis == "X":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "Y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def matrix(angles_deg, order: str = "XYZ") -> np.ndarray:
    """The (3, 3) column-vector rotation matrix for (Rx, Ry, Rz) in degrees."""
    if not isinstance(order, str) or order not in ROTATION_ORDERS:
        raise InputError(f"rotation order must be one of {', '.join(ROTATION_ORDERS)}, got {str(order)[:20]!r}")
    try:
        angles = np.asarray(angles_deg, dtype=np.float64).reshape(3)
    except (TypeError, ValueError, OverflowError):
        raise InputError("a rotation needs three angles in degrees (RX, RY, RZ)") from None
    if not np.all(np.isfinite(angles)):
        raise InputError(f"rotation angles must be finite, got {angles.tolist()}")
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


# ---------------------------------------------------------------- quaternions, rotation vectors, turns over time


def quat_from_matrix(r) -> np.ndarray:
    """(f, 3, 3) column-vector rotations -> (f, 4) unit quaternions (w, x, y, z), w >= 0
    (Shepperd's method: the largest of w, x, y, z is found first, for accuracy)."""
    m = np.asarray(r, dtype=np.float64).reshape(-1, 3, 3)
    if not np.isfinite(m).all() or (len(m) and np.abs(m).max() > 1.0 + 1e-6):
        raise InputError("a rotation matrix must be finite with entries in [-1, 1]")
    with np.errstate(divide="ignore", invalid="ignore"):
        q = _shepperd(m)
    if not np.isfinite(q).all():
        raise InputError("not a rotation matrix (no unit quaternion matches it)")
    return np.where(q[:, :1] < 0, -q, q)


def _shepperd(m: np.ndarray) -> np.ndarray:
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    cases = np.stack([m00 + m11 + m22, m00, m11, m22], axis=1).argmax(axis=1)
    q = np.empty((len(m), 4))
    for case in range(4):
        i = np.nonzero(cases == case)[0]
        if not len(i):
            continue
        a = m[i]
        if case == 0:
            w = np.sqrt(np.maximum(1 + a[:, 0, 0] + a[:, 1, 1] + a[:, 2, 2], 0)) / 2
            q[i] = np.c_[w, (a[:, 2, 1] - a[:, 1, 2]) / (4 * w), (a[:, 0, 2] - a[:, 2, 0]) / (4 * w),
                         (a[:, 1, 0] - a[:, 0, 1]) / (4 * w)]
        elif case == 1:
            x = np.sqrt(np.maximum(1 + a[:, 0, 0] - a[:, 1, 1] - a[:, 2, 2], 0)) / 2
            q[i] = np.c_[(a[:, 2, 1] - a[:, 1, 2]) / (4 * x), x, (a[:, 0, 1] + a[:, 1, 0]) / (4 * x),
                         (a[:, 0, 2] + a[:, 2, 0]) / (4 * x)]
        elif case == 2:
            y = np.sqrt(np.maximum(1 - a[:, 0, 0] + a[:, 1, 1] - a[:, 2, 2], 0)) / 2
            q[i] = np.c_[(a[:, 0, 2] - a[:, 2, 0]) / (4 * y), (a[:, 0, 1] + a[:, 1, 0]) / (4 * y), y,
                         (a[:, 1, 2] + a[:, 2, 1]) / (4 * y)]
        else:
            z = np.sqrt(np.maximum(1 - a[:, 0, 0] - a[:, 1, 1] + a[:, 2, 2], 0)) / 2
            q[i] = np.c_[(a[:, 1, 0] - a[:, 0, 1]) / (4 * z), (a[:, 0, 2] + a[:, 2, 0]) / (4 * z),
                         (a[:, 1, 2] + a[:, 2, 1]) / (4 * z), z]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def rotvec(r: np.ndarray) -> np.ndarray:
    """A column rotation (3, 3) -> its rotation vector (axis * angle, radians)."""
    q = quat_from_matrix(r)[0]
    w, v = q[0], q[1:]
    s = np.linalg.norm(v)
    return 2.0 * v if s < 1e-12 else v / s * 2.0 * np.arctan2(s, w)


def from_rotvec(v) -> np.ndarray:
    """(f, 3) rotation vectors -> (f, 3, 3) column rotations (Rodrigues)."""
    v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
    if not np.isfinite(v).all() or (len(v) and np.abs(v).max() > 1e6):
        raise InputError("a rotation vector must be finite (radians, at most 1e6)")
    theta = np.linalg.norm(v, axis=1)
    small = theta < 1e-12
    k = v / np.where(small, 1.0, theta)[:, None]
    kx = np.zeros((len(v), 3, 3))
    kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    kx -= np.swapaxes(kx, 1, 2)
    s, c = np.sin(theta)[:, None, None], (1 - np.cos(theta))[:, None, None]
    r = np.eye(3) + s * kx + c * kx @ kx
    r[small] = np.eye(3)
    return r


def per_segment_rotations(tl, rotvecs: dict) -> np.ndarray:
    """(f, 3, 3): at each frame, the covering segment's rotation vector scaled by its weight
    (slerp from identity); identity where no segment (or no entry in ``rotvecs``)."""
    v = np.zeros((len(tl.frames), 3))
    for i, seg in enumerate(tl.segments):
        if seg.smile not in rotvecs:
            continue
        rows = tl.active == i
        v[rows] = tl.weights[rows, tl.smiles.index(seg.smile)][:, None] * rotvecs[seg.smile]
    return from_rotvec(v)


def gaze_rotations(tl, centre, neutral_pupil, smiling_pupils: dict) -> np.ndarray:
    """(f, 3, 3) face-frame turns of an eyeball about ``centre``: the shortest rotation taking
    the neutral pupil's direction to each smile's, scaled by the smile's weight."""
    centre = np.asarray(centre, dtype=np.float64)
    n = np.asarray(neutral_pupil, dtype=np.float64) - centre
    vecs = {}
    for name, pupil in smiling_pupils.items():
        s = np.asarray(pupil, dtype=np.float64) - centre
        axis = np.cross(n, s)
        norm = np.linalg.norm(axis)
        angle = np.arctan2(norm, float(n @ s))
        vecs[name] = axis / norm * angle if norm > 1e-12 * max(np.linalg.norm(n) * np.linalg.norm(s), 1e-300) else np.zeros(3)
    return per_segment_rotations(tl, vecs)


def euler_angles(rotations: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """(f, 3, 3) column rotations -> (f, 3) degrees (Rx, Ry, Rz) in ``order`` (USD rotateXYZ sense)."""
    from scipy.spatial.transform import (
        Rotation,  # keypoints only: the USD bakes load no scipy
    )

    angles = Rotation.from_matrix(rotations).as_euler(order.lower(), degrees=True)  # extrinsic
    out = np.zeros_like(angles)
    for i, axis in enumerate(order):
        out[:, "XYZ".index(axis)] = angles[:, i]
    return out


def rotation_angle(r) -> float:
    """The angle (radians) of the rotation ``r`` (3, 3)."""
    return float(np.arccos(np.clip((np.trace(np.asarray(r)) - 1.0) / 2.0, -1.0, 1.0)))
