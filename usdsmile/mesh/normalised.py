"""The face's normalised frame: where the deformation basis is computed.

The cotangent Laplacian is invariant under rotation and uniform scale, not under uneven
scaling: a face stretched per axis would get a different basis, so its mesh would not get
the stretched smile its key points get (issue 10 measured 16-21 % of the peak offset on the
hero scaled by (1.3, 0.8, 1.1)).  So the basis is computed on the face-frame mesh with each
axis divided by a facial unit of that axis -- the extent of the bound key points along it
(``params``' EXTX, EXTY, EXTZ, here measured on the mesh the key points are bound to) -- and
multiplied by a fixed canonical extent (the hero's, MediaPipe's canonical face in cm), so a
face of canonical proportions keeps its shape.  Two faces that differ by a per-axis scale
about O have the same normalised mesh, hence the same basis (weights are unit-free), and the
face-frame displacement ``W @ d`` of the scaled handle displacements is exactly the scaled
one.  Pure numpy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CANONICAL_EXTENT", "axis_scale"]

#: x, y, z extents of the hero's bound key points (cm): the normalised frame's proportions
CANONICAL_EXTENT = np.array([11.380, 9.759, 2.535])


def axis_scale(face_points: np.ndarray, handles) -> np.ndarray:
    """(3,) factors that take face-frame points to the normalised frame.

    face_points : (n, 3) face-frame mesh points; handles : ``(vertex_indices, weights)``
    pairs (``shapes.handles``).  Raises ValueError when the bound key points have no extent
    along an axis (a flat or degenerate rig).
    """
    pts = np.asarray(face_points, dtype=np.float64)
    bound = np.array([np.asarray(w, dtype=np.float64) @ pts[np.asarray(i, dtype=np.int64)]
                      for i, w in handles]).reshape(-1, 3)
    extent = np.ptp(bound, axis=0) if len(bound) else np.zeros(3)
    if not np.all(np.isfinite(extent)) or np.any(extent <= 1e-9 * max(float(extent.max()), 1e-300)):
        raise ValueError(f"the key points bound on the mesh have no extent along "
                         f"{'xyz'[int(np.argmin(extent))]} ({extent.tolist()}): cannot normalise the face")
    return CANONICAL_EXTENT / extent
