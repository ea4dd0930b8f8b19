"""A coarse proxy of any triangle mesh and the sparse map that carries functions back.

The large-mesh deformation (``usdsmile.deform``) solves the biharmonic problem on a coarse
*proxy* of the face and prolongates the weights, ``w = P a``.  For a mesh that is exactly a
``meshops.loop_subdivide`` result the proxy is its ancestor and P the subdivision matrices;
for every other mesh (scans, sculpts, retopologised quads, renumbered copies) the proxy is
built here, by quadric edge-collapse decimation (``fast_simplification``, Garland and
Heckbert's quadrics) to a target vertex count with the open boundary kept (so the face
outline and the opened mouth and eye holes survive, and no collapse can join the lips), and
P holds each fine vertex's barycentric coordinates on a nearby proxy triangle:

* every fine vertex is followed through the collapse history to the proxy vertex it was
  merged into (an edge path: same connected piece of the mesh, never across an opening);
* among the proxy triangles around that vertex (its one-ring, then the two-ring) the one
  whose plane-projected barycentric coordinates are least negative is taken, and negative
  coordinates are clipped to 0 and renormalised, so every row of P is a convex combination
  (rows sum to 1: constants are reproduced exactly, linear functions up to the clip).

Nothing here depends on the vertex numbering but the decimation's own tie-breaking, and the
cost is linear in the number of points (the decimation, single-threaded, most of it: ~1 s
of CPU for the 220k triangles of a 110k-point face on the bench machine; P a few vectorised
passes).  Above ``settings.PREPASS_FROM`` x the target used points the decimation starts
from a star-collapse coarsening (:mod:`usdsmile.mesh.collapse`: numpy rounds that keep the
boundary, the handles and every survivor's position, ~4x a round, down to no fewer than
``PREPASS_TO`` x the target free vertices): at 1M points 2 rounds (~2 s) and a decimation of
~70k points (~0.5 s) instead of one of 1M (7-9 s); a fine vertex then follows its star's
centre, then the decimation's collapses.  The last proxy built is kept in memory for the same inputs, so the default static
mask, the anatomy's fields (:mod:`usdsmile.mesh.coarse`) and the basis decimate once.  Pure numpy/scipy plus ``fast_simplification``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdsmile.core.lazy import LazyModule
from usdsmile.mesh import collapse, settings

sparse = LazyModule("scipy.sparse")

__all__ = ["Proxy", "build_proxy"]


@dataclass(frozen=True)
class Proxy:
    """A coarse proxy: points (m, 3), triangles (t, 3), P (n, m) csr (rows sum to 1), and
    ``fine_index`` (m,): the mesh vertex each proxy vertex is (the one it survived as)."""

    points: np.ndarray
    triangles: np.ndarray
    prolongation: "sparse.csr_matrix"
    fine_index: np.ndarray


def build_proxy(points: np.ndarray, triangles: np.ndarray, target: int,
                keep: np.ndarray | None = None) -> Proxy:
    """Decimate (points (n, 3), triangles (t, 3)) to about ``target`` vertices and map back.

    Vertices in no triangle get an all-zero row of P.  Raises ValueError if the decimation
    returns nothing usable.  The last proxy built is kept for the same inputs (the static
    mask, the anatomy's fields and the basis of one face all solve on one proxy).
    """
    pts = np.ascontiguousarray(points, dtype=np.float64)
    tris = np.ascontiguousarray(triangles, dtype=np.int64)
    digest = _digest(pts, tris, target, keep)
    if _LAST and _LAST[0] == digest:
        return _LAST[1]
    # decimate a canonical copy (vertices in a hashed order of their positions, triangles
    # sorted): the proxy, hence the basis, is then the same for any numbering of the mesh
    order = canonical_order(pts)
    inv = np.empty_like(order)
    inv[order] = np.arange(len(order))
    keep_c = None if keep is None else inv[np.asarray(keep, dtype=np.int64)]
    n_used = int(np.count_nonzero(np.bincount(tris.reshape(-1), minlength=len(pts))))
    if n_used > settings.PREPASS_FROM * target:
        # a large mesh: vectorised edge collapses first (collapse.py), on the mesh as it is
        # numbered (ties broken by the canonical ranks), so the quadric decimation only sees
        # a few times the target
        locked = np.zeros(len(pts), dtype=bool)
        if keep is not None:
            locked[np.asarray(keep, dtype=np.int64)] = True
        into, coarse = collapse.coarsen(pts, tris, locked, int(settings.PREPASS_TO * target), rank=inv)
        proxy = _build(pts[order], inv[tris], target, keep_c, inv[into[order]], inv[coarse])
    else:
        proxy = _build(pts[order], _canonical_triangles(inv[tris]), target, keep_c)
    p_mat = proxy.prolongation[inv].tocsr()  # row i: the canonical copy's row inv[i]
    built = Proxy(proxy.points, proxy.triangles, p_mat, order[proxy.fine_index])
    _LAST[:] = [digest, built]
    return built


#: (digest of the inputs, Proxy) of the last build_proxy call
_LAST: list = []


def _digest(pts: np.ndarray, tris: np.ndarray, target: int, keep) -> bytes:
    from usdsmile.mesh.hashing import digest_of

    keep = np.zeros(0, np.int64) if keep is None else np.ascontiguousarray(keep, dtype=np.int64)
    return digest_of(pts, tris, keep, text=f"{pts.shape}|{tris.shape}|{int(target)}|{keep.shape}|")


def canonical_order(pts: np.ndarray) -> np.ndarray:
    """The vertices in an order that depends on their positions only, (n,) int64: sorted by
    a hash of the coordinates' bits (coincident points keep their index order).  A scrambled order, not a
    sweep: the decimation's greedy passes then coarsen evenly (sorted by x, the proxy of the
    110k face was 1.7 % off the direct solve; hashed, 0.4 %, in a development run)."""
    n = len(pts)
    bits = np.ascontiguousarray(pts, dtype=np.float64).view(np.uint64).reshape(n, 3)
    with np.errstate(over="ignore"):
        key = (bits[:, 0] * np.uint64(0x9E3779B97F4A7C15)
               ^ bits[:, 1] * np.uint64(0xC2B2AE3D27D4EB4F)
               ^ bits[:, 2] * np.uint64(0x165667B19E3779F9))
        key ^= key >> np.uint64(29)
        key *= np.uint64(0xBF58476D1CE4E5B9)
        key ^= key >> np.uint64(32)
    return np.argsort(key, kind="stable")  # equal keys: only coincident points, in index order


def _canonical_triangles(tris: np.ndarray) -> np.ndarray:
    """Each triangle rotated to start at its smallest index (orientation kept), then sorted."""
    first = np.argmin(tris, axis=1)
    rot = (first[:, None] + np.arange(3)[None, :]) % 3
    tris = np.take_along_axis(tris, rot, axis=1)
    n = int(tris.max()) + 1
    if n < 2 ** 21:  # one int64 key: (a * n + b) * n + c
        key = (tris[:, 0] * n + tris[:, 1]) * n + tris[:, 2]
        return np.ascontiguousarray(tris[np.argsort(key, kind="stable")])
    return np.ascontiguousarray(tris[np.lexsort((tris[:, 2], tris[:, 1], tris[:, 0]))])


def _build(pts: np.ndarray, tris: np.ndarray, target: int, keep: np.ndarray | None,
           into: np.ndarray | None = None, coarse: np.ndarray | None = None) -> Proxy:
    """The proxy of (pts, tris) in canonical order (tris sorted unless ``coarse`` is given).
    ``into`` (n,), ``coarse`` (t', 3): a first coarsening (every vertex -> its survivor, the
    survivors' triangles); the quadric decimation then runs on that."""
    import fast_simplification

    n = len(pts)
    used = np.zeros(n, dtype=bool)
    used[tris.reshape(-1)] = True
    if coarse is None:  # the decimation sees the mesh itself
        into = survivors = pos = np.arange(n, dtype=np.int64)
        tris_s = tris
    else:  # the survivors, in index order (canonical), their triangles sorted
        on = np.zeros(n, dtype=bool)
        on[coarse.reshape(-1)] = True
        survivors = np.nonzero(on)[0]
        pos = np.full(n, -1, dtype=np.int64)
        pos[survivors] = np.arange(len(survivors))
        tris_s = _canonical_triangles(pos[coarse])
    tris_s = np.ascontiguousarray(tris_s, dtype=np.int32)
    # a closed manifold has t ~ 2 v; an open face a little less: aim the triangle count so
    # that the vertex count lands near the target
    want = int(round(len(tris_s) * min(1.0, target / max(int(used[survivors].sum()), 1))))
    pts_lib, _, collapses = fast_simplification.simplify(
        np.ascontiguousarray(pts[survivors]), tris_s, target_count=max(want, 4),
        preserve_border=True, return_collapses=True)
    # survivor -> the decimation's survivor it was collapsed into (pointer jumping on the
    # collapse forest: each vertex dies at most once, into a vertex alive at that time)
    parent_s = np.arange(len(survivors), dtype=np.int64)
    collapses = np.asarray(collapses, dtype=np.int64).reshape(-1, 2)
    parent_s[collapses[:, 1]] = collapses[:, 0]
    while True:
        nxt = parent_s[parent_s]
        if np.array_equal(nxt, parent_s):
            break
        parent_s = nxt
    # every mesh vertex -> the vertex it ends in (one of the decimation's survivors)
    first = pos[into]
    parent = np.where(first >= 0, survivors[parent_s[np.maximum(first, 0)]], np.arange(n))
    # the proxy: the triangles whose three vertices collapsed into three different
    # survivors (exactly the decimation's own triangles), on the survivors, placed where the
    # decimation put them (its flip checks hold for those positions)
    t_root = survivors[parent_s[tris_s]]
    distinct = ((t_root[:, 0] != t_root[:, 1]) & (t_root[:, 1] != t_root[:, 2])
                & (t_root[:, 0] != t_root[:, 2]))
    t_root = t_root[distinct]
    if len(t_root) == 0:
        raise ValueError("the mesh decimated to nothing: cannot build a coarse proxy")
    alive = np.zeros(n, dtype=bool)
    alive[t_root.reshape(-1)] = True
    rank = np.cumsum(alive) - 1
    kept = np.nonzero(alive)[0]
    if len(pts_lib) != len(kept):
        raise ValueError(f"decimation bookkeeping mismatch: {len(kept)} survivors, "
                         f"{len(pts_lib)} proxy points")
    pts_c = np.asarray(pts_lib, dtype=np.float64)  # the survivors, in index order
    tris_c = rank[t_root]
    # a vertex whose survivor kept no triangle (a tiny piece decimated away) gets no row:
    # it stays still
    root = np.where(used & alive[parent], rank[parent], -1)
    if keep is not None and len(keep):
        pts_c, tris_c, kept, alive, rank = _insert(pts, keep, root, pts_c, tris_c, kept, alive, rank)
    # a survivor the decimation did not move (the open boundary, kept whole, and the handles
    # put in) takes its own proxy vertex's value exactly; every other vertex (the moved
    # survivors too: quadric placement slides them along the surface by up to several edges)
    # a barycentric combination on the proxy triangle it lies on
    still = np.zeros(n, dtype=bool)
    still[kept] = np.all(pts_c[rank[kept]] == pts[kept], axis=1)
    root = np.where(alive, rank, root)
    merged = np.nonzero((root >= 0) & ~still)[0]
    prolong = _barycentric_map(pts, merged, root[merged], pts_c, tris_c)
    exact = np.nonzero(still)[0]
    inject = sparse.csr_matrix((np.ones(len(exact)), (exact, rank[exact])), shape=(n, len(pts_c)))
    return Proxy(pts_c, tris_c, (prolong + inject).tocsr(), kept)


def _rings(tris_c: np.ndarray, m: int) -> "sparse.csr_matrix":
    """Vertex -> incident triangles, (m, t) csr of ones."""
    t = len(tris_c)
    rows = tris_c.reshape(-1)
    cols = np.repeat(np.arange(t), 3)
    return sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(m, t))


def _insert(pts, keep, root, pts_c, tris_c, kept, alive, rank):
    """Make the ``keep`` vertices (the handles') proxy vertices too: each one that did not
    survive splits the proxy triangle it lies on into three at its own position."""
    keep = np.unique(np.asarray(keep, dtype=np.int64))
    keep = keep[(root[keep] >= 0) & ~alive[keep]]
    if len(keep) == 0:
        return pts_c, tris_c, kept, alive, rank
    tri, _ = _locate(pts, keep, root[keep], pts_c, tris_c)
    pts_c, tris_c = list(pts_c), np.array(tris_c)
    alive, rank, new_kept = alive.copy(), rank.copy(), list(kept)
    split = {}  # triangle -> its three pieces, when a second handle falls on it
    for v, t in zip(keep, tri):
        t = int(t)
        if t in split:  # the piece of that triangle this vertex lies on
            pieces = np.array(split[t])
            sub, _ = _locate(pts, np.array([v]), np.array([tris_c[pieces[0], 2]]),
                             np.asarray(pts_c), tris_c[pieces], rings=False)
            t = int(pieces[sub[0]])
        a, b, c = tris_c[t]
        m = len(pts_c)
        pts_c.append(pts[v])
        first = len(tris_c)
        tris_c = np.concatenate([tris_c, [[b, c, m], [c, a, m]]])
        tris_c[t] = [a, b, m]
        split[t] = [t, first, first + 1]
        split[first] = split[first + 1] = split[t]
        alive[v] = True
        rank[v] = m
        new_kept.append(v)
    return np.asarray(pts_c), tris_c, np.asarray(new_kept), alive, rank


def _barycentric_map(pts: np.ndarray, fine: np.ndarray, root: np.ndarray, pts_c: np.ndarray,
                     tris_c: np.ndarray) -> "sparse.csr_matrix":
    n, m = len(pts), len(pts_c)
    best_tri, b = _locate(pts, fine, root, pts_c, tris_c)
    rows = np.repeat(fine, 3)
    cols = tris_c[best_tri].reshape(-1)
    return sparse.csr_matrix((b.reshape(-1), (rows, cols)), shape=(n, m))


def _locate(pts: np.ndarray, fine: np.ndarray, root: np.ndarray, pts_c: np.ndarray,
            tris_c: np.ndarray, rings: bool = True, block: int = 1 << 17
            ) -> tuple[np.ndarray, np.ndarray]:
    """(triangle (q,), clipped barycentric coordinates (q, 3)) of the fine vertices ``fine``
    on the proxy, searched around their proxy vertices ``root`` (``rings=False``: among all
    of ``tris_c``)."""
    if not rings:
        bary = _plane_barycentrics(np.repeat(pts[fine], len(tris_c), axis=0), pts_c,
                                   np.tile(tris_c, (len(fine), 1)))
        best = bary.reshape(len(fine), len(tris_c), 3).min(axis=2).argmax(axis=1)
        return best, None
    m = len(pts_c)
    ring = _rings(tris_c, m)
    best_tri = np.full(len(fine), -1, dtype=np.int64)
    best_bary = np.zeros((len(fine), 3))
    best_score = np.full(len(fine), -np.inf)
    # one-ring candidates for everyone, then the two- and three-ring for those still outside
    frames = np.ascontiguousarray(_triangle_frames(pts_c, tris_c).T)  # (13, t): one gather a column
    at = np.ascontiguousarray(pts[fine].T)
    todo = np.arange(len(fine))
    vv = None
    for step in range(3):
        if len(todo) == 0:
            break
        if step > 0 and vv is None:
            vv = (ring @ ring.T).tocsr()
        for s in range(0, len(todo), block):  # bounded temporaries on millions of points
            part = todo[s:s + block]
            cand = ring[root[part]]
            if step > 0:
                rows = vv[root[part]]
                for _ in range(step - 1):
                    rows = rows @ vv
                cand = rows @ ring
            cand = cand.tocsr()
            counts = np.diff(cand.indptr)
            live = counts > 0
            who = np.repeat(part, counts)
            tri = cand.indices.astype(np.int64)
            bary = _columns_barycentrics([col[who] for col in at], [col[tri] for col in frames])
            score = np.minimum(np.minimum(bary[0], bary[1]), bary[2])
            # the best candidate of each vertex (candidates come grouped by vertex, in order)
            starts = cand.indptr[:-1][live]
            top = np.maximum.reduceat(score, starts)
            pos = np.where(score == np.repeat(top, counts[live]), np.arange(len(score)), len(score))
            pick = np.minimum.reduceat(pos, starts)
            w = part[live]
            better = score[pick] > best_score[w]
            w, pick = w[better], pick[better]
            best_score[w] = score[pick]
            best_tri[w] = tri[pick]
            best_bary[w] = np.column_stack([b[pick] for b in bary])
        todo = todo[best_score[todo] < -1e-3]
    if np.any(best_tri < 0):
        raise ValueError("a mesh vertex found no proxy triangle near it")
    b = np.clip(best_bary, 0.0, None)
    sums = b.sum(axis=1, keepdims=True)
    b = np.where(sums > 0, b / np.where(sums > 0, sums, 1.0), 1.0 / 3.0)
    return best_tri, b


def _columns_barycentrics(p: list, f: list) -> tuple:
    """:func:`_barycentrics_in` (the same arithmetic) on columns: p the 3 coordinates, f the 13
    frame columns (gathered per candidate); returns the 3 coordinates' columns."""
    dx, dy, dz = p[0] - f[0], p[1] - f[1], p[2] - f[2]
    r1 = dx * f[3] + dy * f[4] + dz * f[5]
    r2 = dx * f[6] + dy * f[7] + dz * f[8]
    v = f[9] * r1 + f[10] * r2 + f[12]
    w = f[10] * r1 + f[11] * r2 + f[12]
    return 1.0 - v - w, v, w


def _plane_barycentrics(p: np.ndarray, pts_c: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Barycentric coordinates (q, 3) of points p (q, 3) projected on triangles tri (q, 3)."""
    return _barycentrics_in(p, _triangle_frames(pts_c, tri))


def _triangle_frames(pts_c: np.ndarray, tris_c: np.ndarray) -> np.ndarray:
    """Per triangle (t, 13): corner a, edges e1 = b - a, e2 = c - a, the inverse Gram matrix
    (A, B, C) and a bias (-1 for a degenerate triangle, whose coordinates are then -1)."""
    a = pts_c[tris_c[:, 0]]
    e1 = pts_c[tris_c[:, 1]] - a
    e2 = pts_c[tris_c[:, 2]] - a
    d11 = np.einsum("ij,ij->i", e1, e1)
    d12 = np.einsum("ij,ij->i", e1, e2)
    d22 = np.einsum("ij,ij->i", e2, e2)
    det = d11 * d22 - d12 * d12
    ok = det > 1e-30 * (d11 * d22 + 1e-300)
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    return np.column_stack([a, e1, e2, d22 * inv, -d12 * inv, d11 * inv, np.where(ok, 0.0, -1.0)])


def _barycentrics_in(p: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Plane-projected barycentric coordinates (q, 3) of p (q, 3) in frames f (q, 13)."""
    dx, dy, dz = p[:, 0] - f[:, 0], p[:, 1] - f[:, 1], p[:, 2] - f[:, 2]
    r1 = dx * f[:, 3] + dy * f[:, 4] + dz * f[:, 5]
    r2 = dx * f[:, 6] + dy * f[:, 7] + dz * f[:, 8]
    v = f[:, 9] * r1 + f[:, 10] * r2 + f[:, 12]
    w = f[:, 10] * r1 + f[:, 11] * r2 + f[:, 12]
    return np.column_stack([1.0 - v - w, v, w])
