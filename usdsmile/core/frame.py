"""The face frame: O at the midpoint of the inner eye corners, +X the subject's
left, +Y up, +Z out of the face; fitted from key points in any placement.

The frame is a rigid 4x4 matrix in USD's row-vector convention that takes
face-frame points to mesh-local points: ``p_mesh = [p_face, 1] @ frame``.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from usdsmile.core.errors import DegenerateFaceError, InputError, KeyPointError
from usdsmile.core.model import MIRROR_PAIRS, REGIONS, as_points


#: key points beyond this many units of the mesh origin are refused (their squares overflow)
MAX_COORDINATE = 1e15


def fit(points: Mapping[str, np.ndarray]) -> np.ndarray:
    """Fit the face frame from key points given in mesh-local space.

    points : label -> (3,) float64; needs LD and RD (for O), left/right pairs
    (for +X) and the lips (for +Y). Returns the (4, 4) frame.
    """
    for label in ("LD", "RD"):
        if label not in points:
            raise KeyPointError(f"key point {label} is needed to place O (inner eye corners)")
    p = {}
    for k, v in points.items():
        try:
            p[k] = np.asarray(v, dtype=np.float64).reshape(3)
        except (TypeError, ValueError, OverflowError):
            raise KeyPointError(f"key point {str(k)[:20]} is not three coordinates") from None
        if not np.isfinite(p[k]).all():
            raise KeyPointError(f"key point {str(k)[:20]} is not finite")
        if np.abs(p[k]).max() > MAX_COORDINATE:
            raise KeyPointError(f"key point {str(k)[:20]} lies beyond {MAX_COORDINATE:g} units of the "
                                "origin: not a face's coordinates")
    origin = (p["LD"] + p["RD"]) / 2
    pairs = [(l, r) for l, r in MIRROR_PAIRS if l in p and r in p]
    x = np.sum([p[l] - p[r] for l, r in pairs], axis=0)
    lips = [p[l] for l in REGIONS["lips"] if l in p]
    if not lips:
        raise KeyPointError("lip key points (LI RI J K) are needed to find +Y")
    up = origin - np.mean(lips, axis=0)
    nx = np.linalg.norm(x)
    if not np.isfinite(nx) or nx == 0:
        raise DegenerateFaceError("degenerate face: left and right key points coincide, +X is undefined")
    x = x / nx
    y = up - (up @ x) * x
    ny = np.linalg.norm(y)
    scale = max(nx / max(len(pairs), 1), np.linalg.norm(up))
    if not np.isfinite(ny) or ny <= 1e-9 * max(scale, 1e-300):
        raise DegenerateFaceError("degenerate face: the lips are level with the eyes, +Y is undefined")
    y = y / ny
    z = np.cross(x, y)
    frame = np.eye(4)
    frame[0, :3], frame[1, :3], frame[2, :3], frame[3, :3] = x, y, z, origin
    return frame


def _matrix(frame) -> np.ndarray:
    try:
        return np.asarray(frame, dtype=np.float64).reshape(4, 4)
    except (TypeError, ValueError, OverflowError):
        raise InputError("a face frame is a 4x4 matrix of numbers") from None


def _rows_times(rows: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``rows @ m`` for (n, 3) rows and a (3, 3) m, as ``(m.T @ rows.T).T``: the same
    numbers, 4-20x faster on millions of rows (BLAS takes the wide product better)."""
    return (m.T @ rows.T).T


def to_face(points, frame) -> np.ndarray:
    """Mesh-local points (n, 3) into the face frame."""
    frame = _matrix(frame)
    return _rows_times(as_points(points) - frame[3, :3], frame[:3, :3].T)


def to_mesh(points, frame) -> np.ndarray:
    """Face-frame points (n, 3) into mesh-local space."""
    frame = _matrix(frame)
    return _rows_times(as_points(points), frame[:3, :3]) + frame[3, :3]


def vectors_to_mesh(vectors, frame) -> np.ndarray:
    """Face-frame displacements (n, 3) into mesh-local space (no translation)."""
    frame = _matrix(frame)
    return _rows_times(as_points(vectors, name="displacements"), frame[:3, :3])


def orthonormality_error(frame) -> float:
    r = _matrix(frame)[:3, :3]
    return float(np.abs(r @ r.T - np.eye(3)).max())
