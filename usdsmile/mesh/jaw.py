"""The jaw: a hinge the lower face turns about, fitted from the face, and its skinning weights.

A smile moves the lips on top of the jaw.  The jaw itself is a rotation about a hinge axis:
the face frame's X axis (ear to ear) through a *pivot* near the temporomandibular joints.

Pivot (:func:`fit_pivot`), from the skin and the key points, in the face frame:

* height: the outer eye corners' height less 35 % of their height above the lip corners
  (the condyles sit at the level of the tragus, about a third of the way from the eyes
  down to the mouth);
* depth: the depth of the widest skin points at that height (the sides of the face in front
  of the ears on a mask, the ears on a head: the joint lies just in front of the ear canal),
  kept between 1.5 and 2.0 mouth widths behind the lip corners (a face without sides -- a
  mask cut at the cheeks -- gets the nearest of those bounds; ICT's head, whose widest points
  there are its ears, gets 2.0);
* x = 0: the axis runs through both joints.

A pivot is *inside out* (:func:`pivot_problem`) when it is not behind the lips or not below
the eyes: a hinge there would swing the chin up or forward.

Opening (:func:`opening_angle`): the lower lip K rides on the jaw, the upper lip J does not.
The lips part a little by themselves (ICT's Duchenne parts them 1.4 mm): of the J-K opening
``o``, the first ``LIP_SLACK[0]`` x EMS moves no jaw, and from ``LIP_SLACK[1]`` x EMS on every
further unit drops the jaw by one (C1 in between).  The angle is the hinge turn that lowers
K by that drop, at most ``MAX_OPEN_DEG``; the jaw also glides forward by what keeps K from
swinging back (the condyles slide forward on opening), so the chin drops with the lower lip
and moves back only by its greater depth below the hinge.

Weights (:func:`jaw_weights`): harmonic on the mesh (cotangent Laplacian), 1 on the lower
lip K and the chin (below the mouth, near it), 0 on the upper lip J and the other handles,
above the mouth and far from it (neck, back of the head).  Being harmonic along the surface,
they cross the mouth opening cleanly: the upper lip stays with the skull, the lower lip goes
with the jaw, and the lip corners go half-way.

The residual -- the lips' own motion on top of the jaw -- is left to the biharmonic
deformation, with :func:`jaw_static` (the jaw line and the chin, away from the lips) held
still in the jaw-moved frame.  Pure numpy/scipy.
"""

from __future__ import annotations

import numpy as np

#: the pivot's height below the outer eye corners, as a fraction of their height above the lip corners
PIVOT_DROP = 0.2
#: depth bounds behind the lip corners, in mouth widths
PIVOT_DEPTH = (1.5, 2.0)
#: lips part by themselves up to the first, the jaw takes all beyond the second (x EMS)
LIP_SLACK = (0.04, 0.12)
MAX_OPEN_DEG = 40.0
#: jaw weights are 0 above the lip corners by this fraction of their height below the eye corners
ZERO_ABOVE = 0.5
#: residual-static: farther than this (x mouth width) along the skin from every lip handle
STATIC_REACH = 1.0
LIPS = ("LI", "RI", "J", "K")
EYES = ("LD", "LE", "LF", "LG", "RD", "RE", "RF", "RG")


def _kp(keypoints: dict, label: str) -> np.ndarray:
    return np.asarray(keypoints[label], dtype=np.float64).reshape(3)


def has_jaw(keypoints: dict) -> bool:
    return all(l in keypoints for l in LIPS + ("LF", "RF"))


def fit_pivot(points: np.ndarray, keypoints: dict) -> np.ndarray:
    """The hinge's pivot (3,) in the face frame from the skin ``points`` (n, 3, face frame) and
    the neutral key points (label -> (3,))."""
    pts = np.asarray(points, dtype=np.float64)
    eye_y = 0.5 * (_kp(keypoints, "LF")[1] + _kp(keypoints, "RF")[1])
    li, ri = _kp(keypoints, "LI"), _kp(keypoints, "RI")
    mouth_y, mouth_z = 0.5 * (li[1] + ri[1]), 0.5 * (li[2] + ri[2])
    height = eye_y - mouth_y
    width = li[0] - ri[0]
    y = eye_y - PIVOT_DROP * height
    lo, hi = mouth_z - PIVOT_DEPTH[1] * width, mouth_z - PIVOT_DEPTH[0] * width
    band = np.abs(pts[:, 1] - y) < 0.1 * height
    z = hi
    if band.sum() >= 4:
        side = np.abs(pts[band, 0])
        widest = side >= np.quantile(side, 0.98)
        z = float(np.median(pts[band][widest, 2]))
    return np.array([0.0, y, float(np.clip(z, lo, hi))])


def pivot_problem(pivot, keypoints: dict) -> str | None:
    """Why ``pivot`` (face frame) cannot be the jaw's hinge, or None."""
    p = np.asarray(pivot, dtype=np.float64).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        return "is not a finite 3-vector"
    lips = np.array([_kp(keypoints, l) for l in LIPS if l in keypoints])
    eyes = np.array([_kp(keypoints, l) for l in EYES if l in keypoints])
    if len(lips) and p[2] >= lips[:, 2].min():
        return (f"is inside out: z = {p[2]:.6g} is not behind the lips (z >= {lips[:, 2].min():.6g}); "
                "the jaw hinge lies near the ears")
    if len(eyes) and p[1] >= eyes[:, 1].min():
        return (f"is inside out: y = {p[1]:.6g} is not below the eyes (y >= {eyes[:, 1].min():.6g}); "
                "the jaw hinge lies near the ears")
    return None


def _rotate_x(rel: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """rel (m, 3) turned about +X by angle (m,) radians (positive: the chin goes down)."""
    c, s = np.cos(angle), np.sin(angle)
    out = rel.copy()
    out[:, 1] = rel[:, 1] * c - rel[:, 2] * s
    out[:, 2] = rel[:, 1] * s + rel[:, 2] * c
    return out


def jaw_drop(opening: float, ems: float) -> float:
    """How far the jaw lowers K for a J-K opening ``opening`` (C1, 0 for small openings)."""
    s0, s1 = LIP_SLACK[0] * ems, LIP_SLACK[1] * ems
    if opening <= s0:
        return 0.0
    if opening < s1:
        return (opening - s0) ** 2 / (2.0 * (s1 - s0))
    return opening - 0.5 * (s0 + s1)


def opening(keypoints: dict, displacements: dict, pivot) -> tuple[float, float]:
    """``(angle, glide)`` of the jaw for the smile's J and K displacements (label -> (3,)):
    the hinge turn (radians, >= 0) that lowers K by :func:`jaw_drop` of the J-K opening, and
    the forward glide (face +Z) that keeps K from swinging back (the condyles slide forward
    as the jaw opens), so the jaw alone moves K straight down."""
    k = _kp(keypoints, "K")
    dj = np.asarray(displacements.get("J", np.zeros(3)), dtype=np.float64)
    dk = np.asarray(displacements.get("K", np.zeros(3)), dtype=np.float64)
    ems = -np.mean([_kp(keypoints, l)[1] for l in LIPS])
    drop = jaw_drop(float(dj[1] - dk[1]), float(max(ems, 1e-12)))
    if drop <= 0.0:
        return 0.0, 0.0
    rel = k - np.asarray(pivot, dtype=np.float64)
    ry, rz = rel[1], rel[2]
    radius = float(np.hypot(ry, rz))
    beta = float(np.arctan2(rz, ry))
    target = max(ry - drop, -radius)
    angle = float(np.arccos(np.clip(target / radius, -1.0, 1.0)) - beta)
    angle = float(np.clip(angle, 0.0, np.radians(MAX_OPEN_DEG)))
    turned = _rotate_x(rel[None], np.array([angle]))[0]
    return angle, float(rel[2] - turned[2])


def jaw_motion(points: np.ndarray, weights: np.ndarray, pivot, angle: float, glide: float = 0.0) -> np.ndarray:
    """(n, 3) displacement: each point turned about the hinge by ``weights * angle`` and slid
    forward by ``weights * glide``."""
    pts = np.asarray(points, dtype=np.float64)
    if angle == 0.0 and glide == 0.0:
        return np.zeros_like(pts)
    w = np.asarray(weights, dtype=np.float64)
    rel = pts - np.asarray(pivot, dtype=np.float64)
    out = _rotate_x(rel, w * angle) - rel
    out[:, 2] += w * glide
    return out


def _geodesic(points, triangles, sources: np.ndarray, limit: float = np.inf) -> np.ndarray:
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    from usdsmile.mesh.topology import unique_edges

    n = len(points)
    edges, _, _ = unique_edges(triangles)
    length = np.maximum(np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1), 1e-12)
    graph = csr_matrix((np.r_[length, length], (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]])),
                       shape=(n, n))
    return dijkstra(graph, indices=np.unique(sources), min_only=True, limit=limit)


def _frame(keypoints: dict) -> tuple[float, float, float, float]:
    eye_y = 0.5 * (_kp(keypoints, "LF")[1] + _kp(keypoints, "RF")[1])
    li, ri = _kp(keypoints, "LI"), _kp(keypoints, "RI")
    mouth_y = 0.5 * (li[1] + ri[1])
    return eye_y, mouth_y, eye_y - mouth_y, li[0] - ri[0]


def jaw_weights(points: np.ndarray, triangles: np.ndarray, keypoints: dict,
                handle_vertices: dict, coarse=None) -> np.ndarray:
    """(n,) harmonic jaw weights in [0, 1] (see the module doc).

    points (n, 3) face frame; triangles (t, 3); keypoints label -> neutral (3,);
    handle_vertices label -> vertex indices of that key point's binding; ``coarse`` a
    :class:`usdsmile.mesh.coarse.Coarse` of a large mesh: solved there and carried back.
    """
    pts = np.asarray(points, dtype=np.float64)
    if coarse is not None:  # solved on the coarse mesh; the fine fixed values imposed on the way back
        hv = {l: coarse.vertices(idx) for l, idx in handle_vertices.items()}
        d_c = _geodesic(coarse.points, coarse.triangles, hv["K"])
        w_c = _harmonic(coarse.points, coarse.triangles, *_fixed(coarse.points, coarse.triangles, d_c,
                                                                   keypoints, hv))
        one, zero = _fixed(pts, triangles, coarse.distances(d_c), keypoints, handle_vertices)
        w = np.asarray(coarse.prolong(w_c), dtype=np.float64)
        w[one], w[zero] = 1.0, 0.0
        return np.clip(w, 0.0, 1.0)
    d_k = _geodesic(pts, triangles, np.asarray(handle_vertices["K"], dtype=np.int64))
    return np.clip(_harmonic(pts, triangles, *_fixed(pts, triangles, d_k, keypoints, handle_vertices)), 0.0, 1.0)


def _fixed(pts: np.ndarray, triangles, d_k: np.ndarray, keypoints: dict, handle_vertices: dict):
    """(one, zero): the points whose jaw weight is fixed at 1 and at 0 (``d_k``: geodesic
    distance from K)."""
    n = len(pts)
    _, mouth_y, height, width = _frame(keypoints)
    k_idx = np.asarray(handle_vertices["K"], dtype=np.int64)
    used = np.zeros(n, bool)
    used[np.asarray(triangles).reshape(-1)] = True
    one = np.zeros(n, bool)
    zero = ~used | ~np.isfinite(d_k)
    k_y = _kp(keypoints, "K")[1]
    one |= (pts[:, 1] < k_y - 0.25 * height) & (d_k < 1.0 * width)
    zero |= (pts[:, 1] > mouth_y + ZERO_ABOVE * height) | (d_k > 2.0 * width)
    for label, idx in handle_vertices.items():
        if label != "K" and label not in ("LI", "RI"):
            zero[np.asarray(idx, dtype=np.int64)] = True
    one &= ~zero
    one[k_idx] = True
    zero[k_idx] = False
    return one, zero


def _harmonic(pts: np.ndarray, triangles, one: np.ndarray, zero: np.ndarray) -> np.ndarray:
    """The harmonic function (cotangent Laplacian) that is 1 on ``one`` and 0 on ``zero``."""
    from scipy.sparse.linalg import splu

    from usdsmile.mesh.operators import cotangent_laplacian

    fixed = one | zero
    w = one.astype(np.float64)
    free = np.nonzero(~fixed)[0]
    if len(free):
        lap, _ = cotangent_laplacian(pts, triangles)
        lap = lap.tocsr()
        a = lap[free][:, free].tocsc()
        rhs = -(lap[free][:, np.nonzero(one)[0]] @ np.ones(int(one.sum())))
        reg = 1e-12 * float(abs(a.diagonal()).mean() or 1.0)
        from scipy.sparse import identity

        w[free] = splu((a + reg * identity(len(free), format="csc")).tocsc()).solve(np.asarray(rhs).ravel())
    return w


def jaw_static(points: np.ndarray, triangles: np.ndarray, keypoints: dict, handle_vertices: dict,
               coarse=None) -> np.ndarray:
    """(n,) bool: the jaw line and the chin, held still (in the jaw-moved frame) by the lips'
    residual: below the lip corners and farther than ``STATIC_REACH`` mouth widths along the
    skin from every lip key point, and a mask's outline below the lip corners (with a band).
    ``coarse`` (a large mesh's :class:`usdsmile.mesh.coarse.Coarse`): the geodesic distances
    are measured on it and carried back to every point."""
    from usdsmile.mesh.topology import boundary_loops

    pts = np.asarray(points, dtype=np.float64)
    _, mouth_y, height, width = _frame(keypoints)
    lips = np.concatenate([np.asarray(handle_vertices[l], dtype=np.int64) for l in LIPS if l in handle_vertices])
    on, on_tris, on_lips = pts, triangles, lips
    if coarse is not None:
        on, on_tris, on_lips = coarse.points, coarse.triangles, coarse.vertices(lips)
    d = _geodesic(on, on_tris, on_lips, limit=4.0 * width)
    if coarse is not None:
        d = coarse.distances(d)
    static = (pts[:, 1] < mouth_y) & (d > STATIC_REACH * width)
    # a mask's outline below the mouth (its chin and jaw line): still, with a band as wide
    # as deform.STATIC_BAND of its distance to the lips (deform leaves it free for the jaw)
    loops = boundary_loops(np.asarray(on_tris))
    if loops:
        from usdsmile.mesh.settings import STATIC_BAND

        perimeter = [np.linalg.norm(on[lp] - on[np.roll(lp, -1)], axis=1).sum() for lp in loops]
        outer = np.unique(loops[int(np.argmax(perimeter))])
        outer = outer[on[outer, 1] < mouth_y]
        if len(outer):
            d_out = _geodesic(on, on_tris, outer)
            reach = d_out[on_lips][np.isfinite(d_out[on_lips])]
            limit = STATIC_BAND * float(reach.min()) if reach.size else 0.0
            if coarse is None:
                band = d_out < limit
                band[outer] = True
            else:  # the outline's own points carry back 0 (kept by the decimation, or Loop's
                band = coarse.distances(d_out)  # boundary rules on zeros)
                band = (band < limit) | (band <= 0.0)
            static |= band & (pts[:, 1] < mouth_y)
    return static

