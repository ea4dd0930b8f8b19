"""Where a face is in a mesh: its skin piece, its mirror plane and a first pose (pure numpy/scipy).

:func:`skin` splits a triangle mesh into connected pieces and keeps the face's skin
(the largest by area), refusing empty, non-manifold and multi-head meshes.
:func:`initial_poses` proposes template poses from the stage's up axis and the mirror
plane: the front is either way along the plane, up either way along the stage's up, so
four hypotheses are tried and scored; the best wins, and an upside-down or rolled
winner is refused by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from usdsmile.core.errors import AssetError


@dataclass(frozen=True)
class Pieces:
    labels: np.ndarray  # (n,) piece of each point, -1 for unused points
    count: int
    areas: np.ndarray  # (count,)
    skin: int  # the face's piece


def triangle_areas(points, triangles) -> np.ndarray:
    c = np.cross(points[triangles[:, 1]] - points[triangles[:, 0]], points[triangles[:, 2]] - points[triangles[:, 0]])
    return 0.5 * np.linalg.norm(c, axis=1)


def pieces(points: np.ndarray, triangles: np.ndarray) -> Pieces:
    """Connected pieces (through shared points) and the skin: the largest by area."""
    n = len(points)
    if len(triangles) == 0 or n < 3:
        raise AssetError("the mesh is empty (no faces)")
    if not np.all(np.isfinite(points)):
        raise AssetError("the mesh has points that are not finite")
    t = triangles
    rows = np.r_[t[:, 0], t[:, 1], t[:, 2]]
    cols = np.r_[t[:, 1], t[:, 2], t[:, 0]]
    adj = sparse.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    count, labels = csgraph.connected_components(adj, directed=False)
    used = np.zeros(n, bool)
    used[t.ravel()] = True
    labels = np.where(used, labels, -1)
    # renumber the used pieces 0..k-1 in order of first point (deterministic)
    ids = np.unique(labels[used])
    remap = np.full(count, -1)
    remap[ids] = np.arange(len(ids))
    labels = np.where(used, remap[np.maximum(labels, 0)], -1)
    areas = np.bincount(labels[t[:, 0]], weights=triangle_areas(points, t), minlength=len(ids))
    if areas.max() <= 0:
        raise AssetError("the mesh has no area (every face is degenerate)")
    return Pieces(labels, len(ids), areas, int(np.argmax(areas)))


def check_heads(points: np.ndarray, p: Pieces) -> None:
    """Refuse a mesh with several heads: another big piece outside the skin's box."""
    skin = points[p.labels == p.skin]
    lo, hi = skin.min(axis=0), skin.max(axis=0)
    size = np.linalg.norm(hi - lo)
    apart = 0
    for k in range(p.count):
        if k == p.skin or p.areas[k] < 0.35 * p.areas[p.skin]:
            continue
        other = points[p.labels == k]
        olo, ohi = other.min(axis=0), other.max(axis=0)
        overlap = np.clip(np.minimum(hi, ohi) - np.maximum(lo, olo), 0, None)
        if np.prod(overlap) < 0.25 * np.prod(np.maximum(ohi - olo, 1e-12 * size)):
            apart += 1
    if apart:
        raise AssetError(f"the mesh holds {apart + 1} separate pieces of a head's size; give one head per Mesh")


def check_manifold(triangles: np.ndarray) -> None:
    """Refuse a skin with edges shared by more than two faces (beyond a few stray ones)."""
    e = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    bad = int((counts > 2).sum())
    if bad > max(3, 0.002 * len(counts)):
        raise AssetError(f"the face's surface is non-manifold ({bad} edges shared by more than two faces)")


def mirror_plane(points: np.ndarray, weights: np.ndarray, up: np.ndarray, size: float):
    """Normal and offset of the best mirror plane of ``points`` containing (about) ``up``.

    A coarse scan of directions perpendicular to ``up`` scored by the mean distance of the
    reflected points to the cloud, then reflective ICP that may tilt the plane (a rolled head).
    Returns ``(normal, offset, error)`` with ``normal . p = offset`` on the plane and the
    mean mirror distance in units of ``size``.
    """
    step = max(1, len(points) // 4000)
    pts, w = points[::step], weights[::step]
    centre = (w @ pts) / w.sum()
    tree = cKDTree(pts)
    a = np.cross(up, [1.0, 0.0, 0.0])
    if np.linalg.norm(a) < 0.5:
        a = np.cross(up, [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(up, a)

    few = pts[::max(1, len(pts) // 800)]

    def err(n, c, sample=few):
        refl = sample - 2.0 * ((sample - c) @ n)[:, None] * n
        d, _ = tree.query(refl, distance_upper_bound=0.1 * size)
        return float(np.mean(np.minimum(d, 0.1 * size)))

    angles = np.radians(np.arange(0.0, 180.0, 2.0))
    scores = [err(np.cos(t) * a + np.sin(t) * b, centre) for t in angles]
    t0 = angles[int(np.argmin(scores))]
    n = np.cos(t0) * a + np.sin(t0) * b
    off = float(n @ centre)
    for _ in range(30):
        refl = pts - 2.0 * (pts @ n - off)[:, None] * n
        d, j = tree.query(refl)
        keep = d < max(3 * np.median(d), 1e-9 * size)
        p, q = pts[keep], pts[j[keep]]
        diff = p - q
        # the plane normal is the main direction of the point-to-mirror-image vectors
        m = diff.T @ diff
        vals, vecs = np.linalg.eigh(m)
        n2 = vecs[:, -1]
        if n2 @ n < 0:
            n2 = -n2
        off2 = float(np.mean((p + q) @ n2) / 2.0)
        moved = np.linalg.norm(n2 - n) + abs(off2 - off) / size
        n, off = n2, off2
        if moved < 1e-12:
            break
    return n, off, err(n, n * off, pts) / size


def face_axes(up: np.ndarray, normal: np.ndarray, front_sign: float, up_sign: float) -> np.ndarray:
    """Rows x (subject's left), y (up), z (front) for one hypothesis (right-handed)."""
    y = up_sign * (up - (up @ normal) * normal)
    y /= np.linalg.norm(y)
    z = front_sign * np.cross(normal, y)
    z /= np.linalg.norm(z)
    x = np.cross(y, z)
    return np.array([x, y, z])


def nose_tip(points: np.ndarray, axes: np.ndarray, normal: np.ndarray, offset: float, size: float) -> np.ndarray:
    """The front-most point near the mirror plane (the nose tip on a face)."""
    near = np.abs(points @ normal - offset) < 0.04 * size
    cand = points[near] if near.sum() >= 3 else points
    return cand[int(np.argmax(cand @ axes[2]))]
