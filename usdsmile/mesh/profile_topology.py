"""Does a mesh have the topology a built-in key-point profile was written for?

A profile such as ``mediapipe468`` binds key points by vertex number, which only means
something on the exact mesh it was made for.  The check is combinatorial and pure numpy:

* a mesh made by ``meshops.loop_subdivide`` (its first vertices are its ancestor's, see
  ``meshops.loop_parent``) is reduced to its coarsest ancestor, step by step, every triangle
  checked;
* the ancestor must have the profile's point count, and the SHA-256 of its triangles in a
  canonical form (each triangle rotated so that its smallest index comes first, orientation
  kept; the list sorted; int32 little-endian) must be one of the profile's known hashes
  (for MediaPipe: the canonical face as published, and as ``meshops.open_mediapipe_face``
  opens it at the eyes and the mouth).

A reordered, retopologised or re-triangulated copy fails, so ``author --profile`` refuses it
instead of binding key points to unrelated vertices.
"""

from __future__ import annotations

import hashlib

import numpy as np

from usdsmile.mesh.subdivision import loop_parent


def canonical_triangles(triangles: np.ndarray) -> np.ndarray:
    """(t, 3) int64: each row rotated to start at its smallest index, rows sorted."""
    tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    shift = np.argmin(tris, axis=1)
    rows = np.arange(len(tris))[:, None]
    rotated = tris[rows, (shift[:, None] + np.arange(3)[None, :]) % 3]
    order = np.lexsort((rotated[:, 2], rotated[:, 1], rotated[:, 0]))
    return rotated[order]


def triangles_hash(triangles: np.ndarray) -> str:
    """SHA-256 (hex) of :func:`canonical_triangles` as int32 little-endian bytes."""
    return hashlib.sha256(np.ascontiguousarray(canonical_triangles(triangles), dtype="<i4").tobytes()).hexdigest()


def ancestor(triangles: np.ndarray, n_points: int, stop_at: int) -> tuple[np.ndarray, int, int]:
    """``(triangles, points, levels)`` of the coarsest Loop ancestor with at least ``stop_at``
    points (the mesh itself when it is no subdivision result)."""
    tris, n, levels = np.asarray(triangles), int(n_points), 0
    while n > stop_at:
        parent = loop_parent(tris, n)
        if parent is None:
            break
        tris, n = parent
        levels += 1
    return tris, n, levels


def check(triangles: np.ndarray, n_points: int, points: int, hashes) -> str | None:
    """None when the mesh has the topology, else why not (one sentence)."""
    tris, n, levels = ancestor(triangles, n_points, points)
    made = f" (after undoing {levels} Loop subdivision step{'s' * (levels != 1)})" if levels else ""
    if n != points:
        return (f"has {n} points{made}, the profile's mesh has {points}"
                + ("" if levels else " (and the mesh is no Loop subdivision of it)"))
    digest = triangles_hash(tris)
    if digest not in set(hashes):
        return (f"has {points} points{made} but other triangles (hash {digest[:12]}…): "
                "not the profile's vertex numbering")
    return None
