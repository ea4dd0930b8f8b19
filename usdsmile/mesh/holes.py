"""Opening the eyes and mouth of a closed face mesh (MediaPipe's 468-vertex topology).

The MediaPipe helpers use MediaPipe's published lid-margin and inner-lip contours of its
468-vertex topology (``face_mesh_connections``: FACEMESH_LEFT_EYE, FACEMESH_RIGHT_EYE, the
inner ring of FACEMESH_LIPS), and check them against the mesh: each must be a closed edge
cycle, and the opening is what that cycle encloses (found by flood fill, not by a list of
triangles), so a re-triangulated cover is removed as well.  Opening only removes triangles:
vertices are never renumbered.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from usdsmile.core.lazy import LazyModule
from usdsmile.mesh.topology import _as_points, _as_triangles, unique_edges

sparse = LazyModule("scipy.sparse")
csgraph = LazyModule("scipy.sparse.csgraph")


# Lid margins and inner lip of MediaPipe's 468-vertex face topology, each a closed cycle.
# Left = subject's left (+x).  Left eye: 362 inner corner, 386 upper lid centre,
# 263 outer corner, 374 lower lid centre.  Inner lip: 78/308 inner corners, 13 upper, 14 lower.
MEDIAPIPE_LEFT_EYE_LOOP: tuple[int, ...] = (
    263, 249, 390, 373, 374, 380, 381, 382, 362, 398, 384, 385, 386, 387, 388, 466)
MEDIAPIPE_RIGHT_EYE_LOOP: tuple[int, ...] = (
    33, 7, 163, 144, 145, 153, 154, 155, 133, 173, 157, 158, 159, 160, 161, 246)
MEDIAPIPE_INNER_LIP_LOOP: tuple[int, ...] = (
    78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308, 415, 310, 311, 312, 13, 82, 81, 80, 191)
MEDIAPIPE_VERTEX_COUNT = 468


def open_loops(triangles: np.ndarray, loops: Sequence[Sequence[int]]) -> np.ndarray:
    """Remove the triangles enclosed by closed edge cycles; vertex indices are unchanged.

    triangles : (t, 3); loops : closed vertex cycles (consecutive vertices, and last-first,
    must be mesh edges).  The triangle adjacency graph is cut along the loop edges; the
    pieces that do not reach the mesh's existing boundary (or, on a closed mesh, all but the
    largest piece) are the openings.  Returns the kept triangles (t', 3) int64 in order.

    Raises ValueError if a loop is not a cycle of mesh edges or encloses nothing.
    """
    tris = _as_triangles(triangles)
    edges, tri_edge, count = unique_edges(tris)
    n = int(tris.max()) + 1
    keys = edges[:, 0] * n + edges[:, 1]
    cut = np.zeros(len(edges), dtype=bool)
    for number, loop in enumerate(loops):
        lp = np.asarray(loop, dtype=np.int64).reshape(-1)
        if lp.size < 3:
            raise ValueError(f"loop {number} has {lp.size} vertices; a cycle needs at least 3")
        a, b = lp, np.roll(lp, -1)
        k = np.minimum(a, b) * n + np.maximum(a, b)
        pos = np.searchsorted(keys, k)
        pos = np.minimum(pos, len(keys) - 1)
        missing = keys[pos] != k
        if missing.any():
            i = int(np.argmax(missing))
            raise ValueError(
                f"loop {number}: ({int(a[i])}, {int(b[i])}) is not an edge of the mesh")
        cut[pos] = True
    # triangle adjacency through interior, uncut edges
    t = len(tris)
    e_of = tri_edge.reshape(-1)
    f_of = np.repeat(np.arange(t, dtype=np.int64), 3)
    keep_edge = (count[e_of] == 2) & ~cut[e_of]
    order = np.argsort(e_of[keep_edge], kind="stable")
    fe = f_of[keep_edge][order]
    pairs = fe.reshape(-1, 2)
    adj = sparse.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(t, t))
    ncomp, label = csgraph.connected_components(adj, directed=False)
    touches_border = np.zeros(ncomp, dtype=bool)
    border_faces = f_of[count[e_of] == 1]
    touches_border[label[border_faces]] = True
    if not touches_border.any():  # closed mesh: keep the largest piece
        touches_border[np.argmax(np.bincount(label, minlength=ncomp))] = True
    keep = touches_border[label]
    if keep.all():
        raise ValueError("the loops enclose no triangles (already open?)")
    return tris[keep]


def open_mediapipe_face(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Open the eyes and the mouth of MediaPipe's 468-vertex canonical face.

    points : (468 + a, 3) (extra appended vertices, e.g. from subdivision, are allowed but
    the loops must still be edges: open before subdividing); triangles : (t, 3).
    Returns the kept triangles; the result has four boundary loops (outline, two eyes,
    inner lip) and upper and lower lids / lips share no triangle across an opening.
    """
    pts = _as_points(points)
    if len(pts) < MEDIAPIPE_VERTEX_COUNT:
        raise ValueError(
            f"points has shape {pts.shape}; MediaPipe's face topology has {MEDIAPIPE_VERTEX_COUNT} vertices")
    tris = _as_triangles(triangles, len(pts))
    return open_loops(tris, [MEDIAPIPE_LEFT_EYE_LOOP, MEDIAPIPE_RIGHT_EYE_LOOP,
                             MEDIAPIPE_INNER_LIP_LOOP])
