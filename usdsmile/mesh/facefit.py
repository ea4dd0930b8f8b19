"""Register the canonical face template onto a face mesh (pure numpy/scipy).

The template is MediaPipe's canonical face (Apache-2.0, see samples/NOTICE) with its
eyes and mouth opened, once Loop-subdivided for a denser fit; its first 468 points are
the canonical ones, so the key points of the ``mediapipe468`` profile are template
vertices. Coordinates: centimetres, +X the subject's left, +Y up, +Z out of the face.

The fit runs in three steps, each deterministic (no random sampling):

1. :func:`similarity_icp` -- a rotation, uniform scale and translation (never a
   reflection), point-to-plane, with trimmed correspondences whose normals agree;
2. :func:`nonrigid_fit` -- a smooth displacement field on the template, closest points
   with a stiffness on the Laplacian of the displacement that relaxes step by step.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import splu
from scipy.spatial import cKDTree

#: template vertices of the paper's key points (the mediapipe468 profile) and a few more
NOSE_TIP = 1


@dataclass(frozen=True)
class Template:
    points: np.ndarray  # (m, 3) cm, face-frame axes
    triangles: np.ndarray  # (t, 3)
    keyvertices: dict  # label -> template vertex
    laplacian: sparse.csr_matrix  # (m, m) uniform graph Laplacian
    normals: np.ndarray  # (m, 3)
    eye_width: float  # template |LF - RF|
    rims: np.ndarray  # vertices of the eye and inner-lip openings


def vertex_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    cross = np.cross(points[triangles[:, 1]] - points[triangles[:, 0]],
                     points[triangles[:, 2]] - points[triangles[:, 0]])
    acc = np.zeros_like(points)
    for c in range(3):
        np.add.at(acc, triangles[:, c], cross)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0)


def graph_laplacian(triangles: np.ndarray, n: int) -> sparse.csr_matrix:
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    a = sparse.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
                          shape=(n, n)).tocsr()
    deg = np.asarray(a.sum(axis=1)).ravel()
    return (sparse.identity(n) - sparse.diags(1.0 / np.maximum(deg, 1)) @ a).tocsr()


@lru_cache(maxsize=None)
def template() -> Template:
    """The opened canonical face, Loop-subdivided once (cached)."""
    from usdsmile.mesh.subdivision import loop_subdivide
    from usdsmile.mesh.topology import boundary_loops

    with resources.files("usdsmile.data").joinpath("face_template.npz").open("rb") as fh:
        d = np.load(fh)
        pts, tris = d["points"].astype(np.float64), d["triangles"].astype(np.int64)
    pts, tris = loop_subdivide(pts, tris, 1)
    doc = json.loads(resources.files("usdsmile.data").joinpath("mediapipe468.json").read_text("utf-8"))
    keys = {l: e["vertex"] for l, e in doc["keypoints"].items() if e.get("vertex") is not None}
    width = float(np.linalg.norm(pts[keys["LF"]] - pts[keys["RF"]]))
    rims = np.concatenate(boundary_loops(tris)[1:])  # all but the outline
    return Template(pts, tris, keys, graph_laplacian(tris, len(pts)), vertex_normals(pts, tris), width, rims)


def umeyama(src: np.ndarray, dst: np.ndarray, w: np.ndarray | None = None):
    """Rotation R, scale s, translation t minimising sum w |s R src + t - dst|^2 (det R = +1)."""
    w = np.ones(len(src)) if w is None else w
    w = w / w.sum()
    ms, md = w @ src, w @ dst
    a, b = src - ms, dst - md
    cov = (b * w[:, None]).T @ a
    u, sv, vt = np.linalg.svd(cov)
    d = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        d[2] = -1
    r = u @ np.diag(d) @ vt
    var = w @ np.einsum("ij,ij->i", a, a)
    s = float((sv * d).sum() / var) if var > 0 else 1.0
    return r, s, md - s * (r @ ms)


@dataclass
class Target:
    """The face surface the template is fitted to (one connected skin piece)."""

    points: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray
    tree: cKDTree
    border: np.ndarray  # (b, 3) points along the boundary edges (holes, cuts)
    border_tree: cKDTree | None

    @classmethod
    def of(cls, points, triangles) -> "Target":
        from usdsmile.mesh.topology import unique_edges

        pts = np.asarray(points, dtype=np.float64)
        tris = np.asarray(triangles, dtype=np.int64)
        used = np.unique(tris)
        normals = vertex_normals(pts, tris)
        edges, _, count = unique_edges(tris)
        b = edges[count == 1]
        border = np.concatenate([pts[b[:, 0]] + f * (pts[b[:, 1]] - pts[b[:, 0]]) for f in (0.0, 0.25, 0.5, 0.75)])
        return cls(pts, tris, normals, _Tree(pts, used), border, cKDTree(border) if len(border) else None)


class _Tree:
    """KD-tree over the used points only, answering in original indices."""

    def __init__(self, pts, used):
        self.used = used
        self.tree = cKDTree(pts[used])

    def query(self, x, k=1):
        d, j = self.tree.query(x, k=k)
        return d, self.used[j]


def _closest(target: Target, x: np.ndarray, normals: np.ndarray, reach: float):
    """Closest target points (projected onto their tangent plane) and weights."""
    d, j = target.tree.query(x)
    n = target.normals[j]
    q = x - np.einsum("ij,ij->i", x - target.points[j], n)[:, None] * n
    agree = np.einsum("ij,ij->i", normals, n)
    w = ((d < reach) & (agree > 0.5)).astype(np.float64)
    return q, w, d


def transform(points, r, s, t):
    return s * points @ r.T + t


def similarity_icp(target: Target, r, s, t, *, iterations: int = 40, reach: float = 0.6,
                   scale: bool = True):
    """Refine ``p -> s R p + t`` of the template onto ``target``; returns (r, s, t, score)."""
    tpl = template()
    src = tpl.points
    for it in range(iterations):
        x = transform(src, r, s, t)
        q, w, d = _closest(target, x, tpl.normals @ r.T, reach * s * tpl.eye_width)
        if w.sum() < 20:
            break
        if it > 5:  # trim the worst fifth once the pose has settled
            cut = np.quantile(d[w > 0], 0.8)
            w = w * (d <= cut)
        r2, s2, t2 = umeyama(src, q, w)
        if not scale:
            s2 = s
            t2 = (w @ (q - s * src @ r2.T)) / w.sum()
        done = np.abs(r2 - r).max() < 1e-10 and abs(s2 - s) < 1e-10 * s
        r, s, t = r2, s2, t2
        if done:
            break
    return r, s, t, pose_score(target, r, s, t)


def pose_score(target: Target, r, s, t) -> float:
    """Mean truncated squared distance of the template to the target, in eye widths (lower is better)."""
    tpl = template()
    x = transform(tpl.points, r, s, t)
    d, j = target.tree.query(x)
    tau = 0.08 * s * tpl.eye_width
    agree = np.einsum("ij,ij->i", tpl.normals @ r.T, target.normals[j])
    d = np.where(agree > 0.3, d, tau)
    if not tau > 0:
        return float("inf")
    return float(np.mean(np.minimum(d, tau) ** 2) / tau ** 2)


def nonrigid_fit(target: Target, x0: np.ndarray, eye_width: float,
                 stiffness=(50.0, 20.0, 8.0, 4.0, 2.0, 1.0), inner: int = 3,
                 slide: float = 0.1) -> np.ndarray:
    """Template points (in target space, start ``x0``) pulled onto ``target`` smoothly.

    Point-to-plane data term (a point may slide along the surface; ``slide`` weighs the
    point-to-point part), the template's openings pulled onto the target's holes, and a
    stiffness on the Laplacian of the displacement that relaxes step by step.
    """
    tpl = template()
    m = len(x0)
    ltl = (tpl.laplacian.T @ tpl.laplacian).tocsr()
    big = sparse.kron(ltl, sparse.identity(3)).tocsc()
    rows = np.repeat(np.arange(m) * 3, 9) + np.tile(np.repeat(np.arange(3), 3), m)
    cols = np.repeat(np.arange(m) * 3, 9) + np.tile(np.tile(np.arange(3), 3), m)
    x = x0.copy()
    reaches = np.linspace(0.3, 0.08, len(stiffness))
    for alpha, reach in zip(stiffness, reaches):
        for _ in range(inner):
            normals = vertex_normals(x, tpl.triangles)
            q, w, _ = _closest(target, x, normals, 0.25 * eye_width)
            d, j = target.tree.query(x)
            n = target.normals[j]
            blocks = w[:, None, None] * (n[:, :, None] * n[:, None, :] + slide * np.eye(3))
            rhs = np.einsum("ijk,ik->ij", blocks, q)
            wr = np.zeros(m)
            rr = np.zeros((m, 3))
            _rim_pull(target, x, tpl.rims, reach * eye_width, wr, rr)
            blocks = blocks + wr[:, None, None] * np.eye(3)
            rhs = rhs + rr
            a = sparse.coo_matrix((blocks.ravel(), (rows, cols)), shape=(3 * m, 3 * m)).tocsc() + alpha * big
            b = rhs.ravel() + alpha * (big @ x0.ravel())
            x = splu(a, permc_spec="MMD_ATA").solve(b).reshape(m, 3)
    return x


def _rim_pull(target: Target, x, rims, reach, w, rhs, weight: float = 2.0) -> None:
    """The template's eye and lip openings onto the target's openings, where it has holes there.

    Each rim vertex pulls towards the nearest target border point, and each target border
    point near a rim pulls its nearest rim vertex; adds to ``w`` and ``rhs`` in place.
    """
    if target.border_tree is None:
        return
    d, j = target.border_tree.query(x[rims])
    ok = d < reach
    w[rims[ok]] += weight
    rhs[rims[ok]] += weight * target.border[j[ok]]
    near = target.border_tree.query_ball_point(x[rims], reach)
    idx = np.unique(np.concatenate([np.asarray(n, dtype=np.int64) for n in near] + [np.zeros(0, np.int64)]))
    if len(idx) == 0:
        return
    rim_tree = cKDTree(x[rims])
    d2, k = rim_tree.query(target.border[idx])
    ok = d2 < reach
    v = rims[k[ok]]
    each = weight / 4.0  # four border samples per boundary edge
    np.add.at(w, v, each)
    np.add.at(rhs, v, each * target.border[idx[ok]])


def fit_residual(target: Target, x: np.ndarray, eye_width: float):
    """Distance of each fitted template point to the target, in eye widths."""
    d, _ = target.tree.query(x)
    return d / eye_width
