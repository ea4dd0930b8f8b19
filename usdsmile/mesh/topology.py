"""Pure triangle-mesh geometry for face meshes (numpy/scipy only, no ``pxr``).

Everything here is a function of plain arrays:

* ``points``      : (n, 3) float64 vertex positions,
* ``triangles``   : (t, 3) int64 vertex indices, counter-clockwise seen from outside,
* ``face_vertex_counts`` / ``face_vertex_indices`` : USD-style polygon description.

Operations never renumber vertices: opening the eyes and mouth only removes triangles,
subdivision keeps the original ``n`` vertices as the first ``n`` and appends one vertex per
edge, so a key point bound to vertex ``i`` of the coarse mesh is still vertex ``i``.

The MediaPipe helpers use MediaPipe's published lid-margin and inner-lip contours of its
468-vertex topology (``face_mesh_connections``: FACEMESH_LEFT_EYE, FACEMESH_RIGHT_EYE, the
inner ring of FACEMESH_LIPS), and check them against the mesh: each must be a closed edge
cycle, and the opening is what that cycle encloses (found by flood fill, not by a list of
triangles), so a re-triangulated cover is removed as well.
"""

from __future__ import annotations

import os
from typing import NamedTuple, Sequence

import numpy as np
from ._lazy import LazyModule
from .model import as_points

sparse = LazyModule("scipy.sparse")
csgraph = LazyModule("scipy.sparse.csgraph")

__all__ = [
    "ObjMesh",
    "read_obj",
    "triangulate",
    "unique_edges",
    "boundary_loops",
    "triangle_normals",
    "vertex_normals",
    "flipped_triangles",
    "open_loops",
    "open_mediapipe_face",
    "MEDIAPIPE_LEFT_EYE_LOOP",
    "MEDIAPIPE_RIGHT_EYE_LOOP",
    "MEDIAPIPE_INNER_LIP_LOOP",
    "loop_subdivide",
    "loop_subdivision_matrix",
    "loop_parent",
    "reshape_face",
]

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


# --------------------------------------------------------------------------- input/output


class ObjMesh(NamedTuple):
    """A polygon mesh read from OBJ.

    points : (n, 3) float64
    face_vertex_counts : (f,) int64
    face_vertex_indices : (m,) int64, zero-based, m = face_vertex_counts.sum()
    uvs : (m, 2) float64 face-varying texture coordinates (one per face corner, USD
        ``faceVarying`` order), or None when the faces carry no ``vt`` reference.
    """

    points: np.ndarray
    face_vertex_counts: np.ndarray
    face_vertex_indices: np.ndarray
    uvs: np.ndarray | None


def _obj_index(token: str, count: int, path: str, lineno: int) -> int:
    """One-based (or negative, relative) OBJ index -> zero-based index."""
    try:
        value = int(token)
    except ValueError:
        raise ValueError(f"{path}:{lineno}: bad index {token!r}") from None
    if value > 0:
        index = value - 1
    elif value < 0:
        index = count + value
    else:
        raise ValueError(f"{path}:{lineno}: index 0 is not valid in OBJ (indices are 1-based)")
    if not 0 <= index < count:
        raise ValueError(f"{path}:{lineno}: index {token} out of range (have {count})")
    return index


def read_obj(path: str | os.PathLike[str]) -> ObjMesh:
    """Read the geometry of a Wavefront OBJ file (``v``, ``vt``, ``f``; the rest is ignored).

    Faces may use ``a``, ``a/b``, ``a/b/c`` and ``a//c`` corners and negative (relative)
    indices.  ``uvs`` is returned only when every face corner has a ``vt`` index.

    Raises ValueError naming the file and line on malformed input.
    """
    path = os.fspath(path)
    points: list[list[float]] = []
    texcoords: list[list[float]] = []
    counts: list[int] = []
    vidx: list[int] = []
    tidx: list[int] = []
    all_uv = True
    with open(path, "r", encoding="utf-8", errors="replace") as stream:
        for lineno, raw in enumerate(stream, start=1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            tag, *fields = line.split()
            if tag == "v":
                if len(fields) < 3:
                    raise ValueError(f"{path}:{lineno}: vertex needs 3 coordinates: {raw.strip()!r}")
                try:
                    xyz = [float(x) for x in fields[:3]]
                except ValueError:
                    raise ValueError(f"{path}:{lineno}: bad vertex {raw.strip()!r}") from None
                if not np.all(np.isfinite(xyz)):
                    raise ValueError(f"{path}:{lineno}: non-finite vertex {raw.strip()!r}")
                points.append(xyz)
            elif tag == "vt":
                if len(fields) < 2:
                    raise ValueError(f"{path}:{lineno}: texture coordinate needs 2 values")
                try:
                    texcoords.append([float(x) for x in fields[:2]])
                except ValueError:
                    raise ValueError(f"{path}:{lineno}: bad texture coordinate {raw.strip()!r}") from None
            elif tag == "f":
                if len(fields) < 3:
                    raise ValueError(f"{path}:{lineno}: face needs at least 3 corners")
                for corner in fields:
                    parts = corner.split("/")
                    if len(parts) > 3 or not parts[0]:
                        raise ValueError(f"{path}:{lineno}: bad face corner {corner!r}")
                    vidx.append(_obj_index(parts[0], len(points), path, lineno))
                    if len(parts) >= 2 and parts[1]:
                        tidx.append(_obj_index(parts[1], len(texcoords), path, lineno))
                    else:
                        all_uv = False
                        tidx.append(-1)
                counts.append(len(fields))
            # other statements (vn, o, g, s, usemtl, mtllib, l, ...) carry no geometry we use
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    fvc = np.asarray(counts, dtype=np.int64)
    fvi = np.asarray(vidx, dtype=np.int64)
    uvs = None
    if all_uv and len(tidx) and texcoords:
        uvs = np.asarray(texcoords, dtype=np.float64)[np.asarray(tidx, dtype=np.int64)]
    return ObjMesh(pts, fvc, fvi, uvs)


# --------------------------------------------------------------------------- topology


def _as_points(points: np.ndarray) -> np.ndarray:
    return as_points(points)


def _as_triangles(triangles: np.ndarray, n: int | None = None) -> np.ndarray:
    tris = np.asarray(triangles)
    if tris.ndim != 2 or tris.shape[1] != 3:
        raise ValueError(f"triangles must have shape (t, 3), got {tris.shape}")
    if tris.size and not np.issubdtype(tris.dtype, np.integer):
        if not np.all(np.equal(np.mod(tris, 1), 0)):
            raise ValueError("triangles must hold integer vertex indices")
    tris = tris.astype(np.int64, copy=False)
    if tris.size and tris.min() < 0:
        raise ValueError("triangles hold a negative vertex index")
    if n is not None and tris.size and tris.max() >= n:
        raise ValueError(f"triangles index vertex {int(tris.max())} but there are {n} points")
    return tris


def triangulate(face_vertex_counts: Sequence[int],
                face_vertex_indices: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Fan-triangulate polygons.

    face_vertex_counts : (f,) int, each >= 3
    face_vertex_indices : (m,) int, m = sum(face_vertex_counts)

    Returns ``(triangles (t, 3) int64, triangle_face (t,) int64)``: polygon ``(v0, v1, ..., vk)``
    becomes ``(v0, v1, v2), (v0, v2, v3), ...`` and ``triangle_face`` maps each triangle to
    the polygon it came from.
    """
    counts = np.asarray(face_vertex_counts, dtype=np.int64).reshape(-1)
    fvi = np.asarray(face_vertex_indices, dtype=np.int64).reshape(-1)
    if counts.size and counts.min() < 3:
        bad = int(np.argmin(counts))
        raise ValueError(f"face {bad} has {int(counts[bad])} vertices; faces need at least 3")
    if int(counts.sum()) != fvi.size:
        raise ValueError(
            f"face_vertex_indices has {fvi.size} entries but face_vertex_counts sums to {int(counts.sum())}")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    ntri = counts - 2
    face = np.repeat(np.arange(counts.size, dtype=np.int64), ntri)
    # local fan index j = 1 .. count-2 for each triangle
    first = np.concatenate([[0], np.cumsum(ntri)[:-1]]).astype(np.int64)
    j = np.arange(face.size, dtype=np.int64) - np.repeat(first, ntri) + 1
    base = starts[face]
    tris = np.stack([fvi[base], fvi[base + j], fvi[base + j + 1]], axis=1)
    return tris, face


def unique_edges(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Undirected edges of a triangle mesh.

    Returns ``(edges (e, 2) int64 with edges[:, 0] < edges[:, 1], tri_edge (t, 3) int64,
    edge_face_count (e,) int64)``; ``tri_edge[f, c]`` is the edge opposite corner ``c`` of
    triangle ``f``, i.e. between its corners ``c + 1`` and ``c + 2``.
    """
    tris = _as_triangles(triangles)
    if tris.size == 0:
        return np.zeros((0, 2), np.int64), np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    a = tris[:, [1, 2, 0]].reshape(-1)
    b = tris[:, [2, 0, 1]].reshape(-1)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    n = int(tris.max()) + 1
    key = lo * n + hi
    uniq, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    edges = np.stack([uniq // n, uniq % n], axis=1)
    return edges, inverse.reshape(-1, 3).astype(np.int64), counts.astype(np.int64)


def boundary_loops(triangles: np.ndarray) -> list[np.ndarray]:
    """Closed boundary loops of a triangle mesh, each an (l,) int64 array of vertex indices.

    A boundary edge belongs to exactly one triangle; loops follow the triangles'
    orientation.  Loops are ordered longest first (by vertex count).  Vertices where two
    loops touch are visited by each loop.
    """
    tris = _as_triangles(triangles)
    edges, tri_edge, count = unique_edges(tris)
    if tris.size == 0:
        return []
    on_boundary = count[tri_edge] == 1  # (t, 3): edge opposite corner c
    f, c = np.nonzero(on_boundary)
    start = tris[f, (c + 1) % 3]
    end = tris[f, (c + 2) % 3]
    order = np.argsort(start, kind="stable")
    start, end = start[order], end[order]
    used = np.zeros(start.size, dtype=bool)
    first_out = {}
    for i, s in enumerate(start.tolist()):
        first_out.setdefault(s, []).append(i)
    loops: list[np.ndarray] = []
    for e0 in range(start.size):
        if used[e0]:
            continue
        loop = []
        e = e0
        while not used[e]:
            used[e] = True
            loop.append(int(start[e]))
            nxt = [i for i in first_out.get(int(end[e]), ()) if not used[i]]
            if not nxt:
                break
            e = nxt[0]
        loops.append(np.asarray(loop, dtype=np.int64))
    loops.sort(key=len, reverse=True)
    return loops


# --------------------------------------------------------------------------- normals


def triangle_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Unit normals of triangles, (t, 3) float64; zero for degenerate (zero-area) triangles."""
    pts = _as_points(points)
    tris = _as_triangles(triangles, len(pts))
    cross = np.cross(pts[tris[:, 1]] - pts[tris[:, 0]], pts[tris[:, 2]] - pts[tris[:, 0]])
    norm = np.linalg.norm(cross, axis=1, keepdims=True)
    return np.divide(cross, norm, out=np.zeros_like(cross), where=norm > 0)


def vertex_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, (n, 3) float64; zero for unused vertices."""
    pts = _as_points(points)
    tris = _as_triangles(triangles, len(pts))
    cross = np.cross(pts[tris[:, 1]] - pts[tris[:, 0]], pts[tris[:, 2]] - pts[tris[:, 0]])
    acc = np.zeros_like(pts)
    for c in range(3):
        np.add.at(acc, tris[:, c], cross)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0)


def flipped_triangles(points_before: np.ndarray, points_after: np.ndarray,
                      triangles: np.ndarray, max_angle_degrees: float = 90.0) -> np.ndarray:
    """Indices (int64) of triangles whose normal turns by more than ``max_angle_degrees``.

    points_before, points_after : (n, 3); triangles : (t, 3).  A triangle that is
    non-degenerate before and degenerate after counts as flipped (it collapsed).
    """
    before = _as_points(points_before)
    after = _as_points(points_after)
    if before.shape != after.shape:
        raise ValueError(f"points_before {before.shape} and points_after {after.shape} differ")
    n0 = triangle_normals(before, triangles)
    n1 = triangle_normals(after, triangles)
    had = np.any(n0 != 0, axis=1)
    cosine = np.einsum("ij,ij->i", n0, n1)
    return np.nonzero(had & (cosine <= np.cos(np.radians(max_angle_degrees)) + 1e-12))[0]


# --------------------------------------------------------------------------- opening holes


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


# --------------------------------------------------------------------------- subdivision


def _loop_subdivide_once(pts: np.ndarray, tris: np.ndarray, smooth: bool) -> tuple[np.ndarray, np.ndarray]:
    n = len(pts)
    edges, tri_edge, count = unique_edges(tris)
    ne = len(edges)
    a, b = edges[:, 0], edges[:, 1]
    if smooth:
        # odd (edge) vertices: 3/8 (a + b) + 1/8 (c + d) inside, midpoint on boundary/non-manifold
        opp = np.zeros((ne, 3))
        ids = tri_edge.reshape(-1)
        corner = tris.reshape(-1)
        for d in range(3):
            opp[:, d] = np.bincount(ids, weights=pts[corner, d], minlength=ne)
        interior = (count == 2)[:, None]
        odd = np.where(interior, 0.375 * (pts[a] + pts[b]) + 0.125 * opp, 0.5 * (pts[a] + pts[b]))
        # even (original) vertices
        valence = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
        nsum = np.zeros((n, 3))
        for d in range(3):
            nsum[:, d] = (np.bincount(a, weights=pts[b, d], minlength=n)
                          + np.bincount(b, weights=pts[a, d], minlength=n))
        k = np.maximum(valence, 1).astype(np.float64)
        beta = (0.625 - (0.375 + 0.25 * np.cos(2.0 * np.pi / k)) ** 2) / k
        even = (1.0 - k * beta)[:, None] * pts + beta[:, None] * nsum
        bnd = count != 2
        ba, bb = a[bnd], b[bnd]
        bval = np.bincount(ba, minlength=n) + np.bincount(bb, minlength=n)
        bsum = np.zeros((n, 3))
        for d in range(3):
            bsum[:, d] = (np.bincount(ba, weights=pts[bb, d], minlength=n)
                          + np.bincount(bb, weights=pts[ba, d], minlength=n))
        regular_boundary = bval == 2
        even[regular_boundary] = 0.75 * pts[regular_boundary] + 0.125 * bsum[regular_boundary]
        corner_like = (bval > 2) | (valence == 0)  # non-manifold or unused: keep in place
        even[corner_like] = pts[corner_like]
    else:
        odd = 0.5 * (pts[a] + pts[b])
        even = pts
    new_pts = np.concatenate([even, odd], axis=0)
    e = tri_edge + n  # vertex id of the edge point opposite each corner
    v0, v1, v2 = tris[:, 0], tris[:, 1], tris[:, 2]
    m0, m1, m2 = e[:, 0], e[:, 1], e[:, 2]  # m0 on edge v1-v2, m1 on v2-v0, m2 on v0-v1
    new_tris = np.concatenate([
        np.stack([v0, m2, m1], axis=1),
        np.stack([v1, m0, m2], axis=1),
        np.stack([v2, m1, m0], axis=1),
        np.stack([m0, m1, m2], axis=1),
    ], axis=0)
    return new_pts, new_tris


def loop_subdivision_matrix(triangles: np.ndarray, n_vertices: int) -> sparse.csr_matrix:
    """The linear map of one Loop subdivision step, (n + e, n) csr.

    triangles : (t, 3) of a mesh with ``n_vertices`` vertices.  Row ``i < n`` is the even
    rule of vertex ``i``, row ``n + j`` the odd rule of edge ``j`` of ``unique_edges``, with
    the same boundary rules as ``loop_subdivide`` (``S @ points`` equals its points).
    """
    tris = _as_triangles(triangles, n_vertices)
    n = int(n_vertices)
    edges, tri_edge, count = unique_edges(tris)
    ne = len(edges)
    a, b = edges[:, 0], edges[:, 1]
    interior = count == 2
    # odd rows
    eid = np.arange(ne)
    rows = [n + eid, n + eid]
    cols = [a, b]
    vals = [np.where(interior, 0.375, 0.5), np.where(interior, 0.375, 0.5)]
    ids = tri_edge.reshape(-1)
    corner = tris.reshape(-1)
    inner = interior[ids]
    rows.append(n + ids[inner])
    cols.append(corner[inner])
    vals.append(np.full(int(inner.sum()), 0.125))
    # even rows
    valence = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
    k = np.maximum(valence, 1).astype(np.float64)
    beta = (0.625 - (0.375 + 0.25 * np.cos(2.0 * np.pi / k)) ** 2) / k
    bnd = ~interior
    bval = np.bincount(a[bnd], minlength=n) + np.bincount(b[bnd], minlength=n)
    kind = np.where((bval > 2) | (valence == 0), 2, np.where(bval == 2, 1, 0))  # 0 in, 1 bnd, 2 fixed
    centre = np.select([kind == 0, kind == 1], [1.0 - k * beta, 0.75], 1.0)
    rows.append(np.arange(n))
    cols.append(np.arange(n))
    vals.append(centre)
    for u, v in ((a, b), (b, a)):
        ku = kind[u]
        w_in = np.where(ku == 0, beta[u], 0.0)
        w_bd = np.where((ku == 1) & bnd, 0.125, 0.0)
        w = w_in + w_bd
        nz = w != 0
        rows.append(u[nz])
        cols.append(v[nz])
        vals.append(w[nz])
    return sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(n + ne, n))


def loop_parent(triangles: np.ndarray, n_vertices: int) -> tuple[np.ndarray, int] | None:
    """Undo one ``loop_subdivide`` step combinatorially, or None.

    triangles : (t, 3) of a mesh with ``n_vertices`` vertices.  If the mesh is exactly what
    one ``loop_subdivide`` step makes (triangle order and vertex numbering included), returns
    ``(coarse_triangles (t/4, 3), n_coarse)``; otherwise None.  Every triangle is checked.
    """
    tris = _as_triangles(triangles, n_vertices)
    t = len(tris)
    if t == 0 or t % 4:
        return None
    tc = t // 4
    b0, b1, b2, b3 = tris[:tc], tris[tc:2 * tc], tris[2 * tc:3 * tc], tris[3 * tc:]
    coarse = np.stack([b0[:, 0], b1[:, 0], b2[:, 0]], axis=1)
    m0, m1, m2 = b3[:, 0], b3[:, 1], b3[:, 2]
    if not (np.array_equal(b0[:, 1], m2) and np.array_equal(b0[:, 2], m1)
            and np.array_equal(b1[:, 1], m0) and np.array_equal(b1[:, 2], m2)
            and np.array_equal(b2[:, 1], m1) and np.array_equal(b2[:, 2], m0)):
        return None
    if np.any(coarse[:, 0] == coarse[:, 1]) or np.any(coarse[:, 1] == coarse[:, 2]) \
            or np.any(coarse[:, 0] == coarse[:, 2]):
        return None
    edges, tri_edge, _ = unique_edges(coarse)
    n_coarse = int(n_vertices) - len(edges)
    if n_coarse <= 0 or coarse.max() >= n_coarse:
        return None
    if not np.array_equal(tri_edge + n_coarse, b3):
        return None
    return coarse, n_coarse


def loop_subdivide(points: np.ndarray, triangles: np.ndarray, levels: int = 1,
                   *, smooth: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Loop subdivision (vectorised), keeping the original vertices first.

    points : (n, 3); triangles : (t, 3); levels >= 0.
    Returns ``(points (n', 3), triangles (4**levels * t, 3))`` where each level appends one
    vertex per edge (n' = n + e per level) and vertex ``i < n`` is still the original vertex
    ``i`` (moved by Loop's even-vertex rule when ``smooth``; ``smooth=False`` is plain
    midpoint subdivision, which keeps every position).  Boundary edges and vertices use the
    boundary (curve) rules, so holes stay open and boundary loops keep their count.
    Unused and non-manifold vertices stay in place.
    """
    pts = _as_points(points)
    tris = _as_triangles(triangles, len(pts))
    if int(levels) != levels or levels < 0:
        raise ValueError(f"levels must be a non-negative integer, got {levels!r}")
    for _ in range(int(levels)):
        pts, tris = _loop_subdivide_once(pts, tris, smooth)
    return pts, tris


# --------------------------------------------------------------------------- proportion warps


def _softplus(x: np.ndarray) -> np.ndarray:
    return np.logaddexp(0.0, x)


def reshape_face(points: np.ndarray, *, jaw_width: float = 1.0, eye_narrow: float = 0.0,
                 face_length: float = 1.0) -> np.ndarray:
    """Smooth, monotone proportion warp of a face given in the face frame.

    points : (n, 3) float64, face frame (origin between the inner eye corners, +x subject's
    left, +y up, +z out of the face).  Lengths of the blends are fractions of the points'
    height, so the warp is scale-invariant.

    * ``face_length`` (> 0): vertical stretch of everything below the eye line, blended in
      smoothly (dy'/dy = 1 + (face_length - 1) * s(y), s a logistic step) -- 1 keeps it.
    * ``jaw_width`` (> 0): horizontal scale of the lower face, blended from 1 at the nose
      to ``jaw_width`` at the jaw (x' = x * (1 + (jaw_width - 1) * s(y))).
    * ``eye_narrow`` (in [0, 1)): pulls the middle of the face in horizontally around the
      eye line (eyes closer together) with a Gaussian falloff so the outline stays;
      dx'/dx >= 1 - eye_narrow > 0.

    Every factor keeps the map's Jacobian determinant positive, so small triangles do not flip.
    Returns new (n, 3) points.
    """
    pts = _as_points(points).copy()
    if not (jaw_width > 0 and face_length > 0 and 0 <= eye_narrow < 1):
        raise ValueError(
            f"need jaw_width > 0, face_length > 0, 0 <= eye_narrow < 1; got "
            f"{jaw_width}, {face_length}, {eye_narrow}")
    if len(pts) == 0:
        return pts
    height = float(np.ptp(pts[:, 1])) or 1.0
    width = float(np.ptp(pts[:, 0])) or 1.0
    x, y = pts[:, 0].copy(), pts[:, 1].copy()
    # eye_narrow first, on the original heights
    if eye_narrow:
        sy = 0.12 * height
        sx = 0.3 * width
        pts[:, 0] = x * (1.0 - eye_narrow * np.exp(-(y / sy) ** 2) * np.exp(-(x / sx) ** 2))
    if jaw_width != 1.0:
        y0, w = -0.3 * height, 0.08 * height
        s = 1.0 / (1.0 + np.exp(np.clip((y - y0) / w, -60, 60)))
        pts[:, 0] = pts[:, 0] * (1.0 + (jaw_width - 1.0) * s)
    if face_length != 1.0:
        w = 0.06 * height
        # integral of the logistic step 1/(1+exp(t/w)) from 0 to y
        ramp = y - w * (_softplus(y / w) - np.log(2.0))
        pts[:, 1] = y + (face_length - 1.0) * ramp
    return pts
