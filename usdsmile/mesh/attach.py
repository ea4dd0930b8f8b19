"""Meshes attached to a face's skin: binding and evaluation (pure numpy/scipy, no ``pxr``).

A multi-part face asset (ICT-FaceKit, a studio head) has one skin mesh that the smile
deforms and other meshes that must go with it. Their attachment modes (``MODES``):

* ``surface`` -- lashes, eye occlusion, lacrimal fluid, eye blend, cards: each point is bound
  once to the skin's surface (:func:`bind_surface`): the three skin points of its closest
  triangle, the barycentric coordinates of the closest point there, and its offset from that
  point in that triangle's tangent frame (its first edge, the bitangent, its normal). On the
  deformed skin the frame is rebuilt and the point put back (:func:`evaluate_surface`), so
  a point on the skin stays on it and a lash standing off the lid turns with the lid.
* ``eye`` -- an eyeball: rigid, turned by its pupil key point's gaze about the eyeball's
  centre (:func:`sphere_centre`, :func:`gaze_rotation`).
* ``rigid`` -- moves with the head only (upper teeth).
* ``jaw`` -- moves with the jaw (lower teeth, tongue): the rigid motion of the jaw the
  smile's anatomy turns (:func:`jaw_transform`), per point scaled by an optional jaw weight
  (:func:`jaw_offsets`: 1 rides on the jaw, 0 stays with the skull, as ICT's gums and tongue
  do in its own ``jawOpen``); a rig without a jaw, or a smile that opens none, moves it as
  ``rigid``.
* ``static`` -- not moved by the smile.

Everything is in the skin mesh's local space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


from usdsmile.mesh.surface import closest_on_triangles

MODES = ("surface", "eye", "rigid", "jaw", "static")
#: modes whose points the smile's deformation moves (and that get a BlendShape).
DEFORMED = ("surface", "jaw")
#: skin points with at least this jaw weight go fully with the jaw (the lower lip, the chin):
#: the jaw's rigid motion is fitted to the jaw turn there
JAW_FULL = 0.999


@dataclass(frozen=True)
class SurfaceBinding:
    """Per attached point: its skin triangle's points, barycentric weights and local offset."""

    vertices: np.ndarray  # (m, 3) int: skin point indices of the triangle
    barycentric: np.ndarray  # (m, 3) float64, rows sum to 1
    offsets: np.ndarray  # (m, 3) float64: (tangent, bitangent, normal) components
    distance: np.ndarray  # (m,) float64: distance to the skin when bound

    def __len__(self) -> int:
        return len(self.vertices)


def closest_triangles(points, triangles, query, *, candidates: int = 16):
    """Exact closest point on a triangle mesh for each query point (vectorised).

    The ``candidates`` triangles with the nearest centroids (scipy cKDTree) are projected on
    exactly; a point whose best distance leaves room for a closer triangle (its centroid
    within best distance + the largest centroid-to-corner radius) is searched again with
    every triangle in that ball. Returns ``(triangle (k,), barycentric (k, 3), foot (k, 3),
    distance (k,))``.
    """
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=np.float64)
    tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    q = np.asarray(query, dtype=np.float64).reshape(-1, 3)
    if len(tris) == 0:
        raise ValueError("the skin has no triangles")
    corners = pts[tris]
    centroids = corners.mean(axis=1)
    radii = np.linalg.norm(corners - centroids[:, None], axis=2).max(axis=1)
    # the few largest triangles (the back of a head) are always projected on; the others are
    # searched near each point, within (best distance + their largest radius)
    small = radii <= np.quantile(radii, 0.99)
    large = np.nonzero(~small)[0]
    small_ids = np.nonzero(small)[0]
    radius = float(radii[small].max()) if len(small_ids) else 0.0

    def project(rows, cands):
        flat = cands.reshape(-1)
        rep = np.repeat(q[rows], cands.shape[1], axis=0)
        foot, bary = closest_on_triangles(rep, corners[flat, 0], corners[flat, 1], corners[flat, 2])
        dist = np.linalg.norm(foot - rep, axis=1).reshape(len(rows), -1)
        best = dist.argmin(axis=1)
        pick = np.arange(len(rows)) * cands.shape[1] + best
        return flat[pick], bary[pick], foot[pick], dist[np.arange(len(rows)), best]

    rows_all = np.arange(len(q))
    tree = cKDTree(centroids[small_ids]) if len(small_ids) else None
    k = min(candidates, len(small_ids))
    if k:
        cand = small_ids[np.asarray(tree.query(q, k=k)[1]).reshape(len(q), k)]
        tri, bary, foot, dist = project(rows_all, cand)
    else:
        tri, bary, foot, dist = (np.zeros(len(q), np.int64), np.zeros((len(q), 3)), np.zeros((len(q), 3)),
                                 np.full(len(q), np.inf))
    if len(large):
        t, b, f, d = project(rows_all, np.broadcast_to(large, (len(q), len(large))).copy())
        better = d < dist
        tri[better], bary[better], foot[better], dist[better] = t[better], b[better], f[better], d[better]
    if 0 < k < len(small_ids):  # the k-th centroid may be nearer than a closer triangle's centroid
        far = np.linalg.norm(centroids[cand[:, -1]] - q, axis=1)
        unsure = np.nonzero(far < dist + radius)[0]
        if len(unsure):
            balls = tree.query_ball_point(q[unsure], dist[unsure] + radius + 1e-12)
            sizes = np.array([len(b) for b in balls])
            rows = np.repeat(np.arange(len(unsure)), sizes)
            flat = small_ids[np.concatenate([np.asarray(b, dtype=np.int64) for b in balls])]
            f, b = closest_on_triangles(q[unsure][rows], corners[flat, 0], corners[flat, 1], corners[flat, 2])
            d = np.linalg.norm(f - q[unsure][rows], axis=1)
            order = np.lexsort((d, rows))  # by row, nearest first
            first = order[np.r_[0, np.cumsum(sizes)[:-1]]]
            better = d[first] < dist[unsure]
            sel, src = unsure[better], first[better]
            tri[sel], bary[sel], foot[sel], dist[sel] = flat[src], b[src], f[src], d[src]
    return tri, bary, foot, dist


def surface_frames(points: np.ndarray, vertices: np.ndarray,
                   barycentric: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(foot (m, 3), frames (m, 3, 3))``: the bound surface point and its triangle's tangent
    frame (rows: the triangle's first edge, made tangent; the bitangent; the triangle's unit
    normal).  The frame is the triangle's own, so it turns exactly as the triangle does; an
    interpolated vertex normal would also turn with the triangles around it, which at a lid's
    margin (where the eye socket folds in behind it) swing by tens of degrees while the lid
    itself hardly turns."""
    corners = points[vertices]  # (m, 3, 3)
    foot = np.einsum("mk,mkc->mc", barycentric, corners)
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    t = corners[:, 1] - corners[:, 0]
    t = t - np.einsum("mc,mc->m", t, n)[:, None] * n
    t = t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)
    b = np.cross(n, t)
    return foot, np.stack([t, b, n], axis=1)


def pieces(n: int, triangles) -> np.ndarray:
    """(n,) label of the connected piece of each point of a mesh with ``triangles``."""
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components

    tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    rows, cols = tris.reshape(-1), np.roll(tris, 1, axis=1).reshape(-1)
    graph = sparse.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def bind_surface(skin_points, skin_triangles, points, triangles=None, *, root_distance: float,
                 max_distance: float, candidates: int = 16) -> SurfaceBinding:
    """Bind ``points`` (m, 3) of a mesh with ``triangles`` to the skin surface.

    A point within ``root_distance`` of the skin is a *root*: bound to its closest skin
    point. The other points of a piece (connected through ``triangles``) that has roots are
    bound to the surface point of their nearest root, with their offset in that point's local
    frame, so a lash turns with the lid it grows from instead of sticking to whatever skin is
    nearest its tip. A piece without roots is bound point by point to the closest skin point,
    each within ``max_distance``; else ValueError names the first point too far.
    """
    from scipy.spatial import cKDTree

    skin = np.asarray(skin_points, dtype=np.float64)
    tris = np.asarray(skin_triangles, dtype=np.int64).reshape(-1, 3)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tri, bary, _, dist = closest_triangles(skin, tris, p, candidates=candidates)
    src = np.arange(len(p))
    label = pieces(len(p), triangles) if triangles is not None and len(p) else np.arange(len(p))
    root = dist <= root_distance
    order = np.argsort(label, kind="stable")
    bounds = np.r_[0, np.cumsum(np.bincount(label))]
    for i in range(len(bounds) - 1):
        members = order[bounds[i]:bounds[i + 1]]
        roots = members[root[members]]
        if len(roots) == 0:
            far = members[dist[members] > max_distance]
            if len(far):
                j = int(far[np.argmax(dist[far])])
                raise ValueError(f"point {j} is {dist[j]:.4g} from the skin (farther than "
                                 f"{max_distance:.4g}) and its piece touches no skin")
            continue
        rest = members[~root[members]]
        if len(rest):
            src[rest] = roots[cKDTree(p[roots]).query(p[rest])[1]]
    vertices, bary = tris[tri[src]], bary[src]
    foot, frames = surface_frames(skin, vertices, bary)
    offsets = np.einsum("mrc,mc->mr", frames, p - foot)
    return SurfaceBinding(vertices, bary, offsets, dist)


def evaluate_surface(binding: SurfaceBinding, skin_points) -> np.ndarray:
    """Positions (m, 3) of the bound points on the (deformed) skin ``skin_points``: each bound
    surface point plus its offset in the bound triangle's tangent frame there."""
    skin = np.asarray(skin_points, dtype=np.float64)
    foot, frames = surface_frames(skin, binding.vertices, binding.barycentric)
    return foot + np.einsum("mr,mrc->mc", binding.offsets, frames)


def surface_offsets(binding: SurfaceBinding, skin_points, skin_offsets, eyeballs=(), frame=None,
                    on_skin: float = 0.0) -> np.ndarray:
    """(m, 3) offsets of the bound points when the skin moves by ``skin_offsets`` (n, 3);
    with ``eyeballs`` (face frame, ``frame``: the rig's), each point near an eyeball ends no
    deeper in it than on the neutral (:func:`usdsmile.mesh.eyeball.keep_no_deeper`: films on
    the eyeball slide over it as the lids do), but the points within ``on_skin`` of the skin
    (:data:`ROOT_DISTANCE` x face size): they go with the lid skin they lie on, which the
    skin's own anatomy keeps off the eyeball."""
    skin = np.asarray(skin_points, dtype=np.float64)
    rest = evaluate_surface(binding, skin)
    moved = evaluate_surface(binding, skin + np.asarray(skin_offsets, dtype=np.float64))
    if len(eyeballs) and len(rest):
        from usdsmile.core.frame import to_face, vectors_to_mesh
        from usdsmile.mesh.eyeball import keep_no_deeper

        free = np.linalg.norm(binding.offsets, axis=1) <= on_skin  # the frames are orthonormal
        push = keep_no_deeper(eyeballs, to_face(rest, frame), to_face(moved, frame), free=free)
        moved = moved + vectors_to_mesh(push, frame)
    return moved - rest


# ---------------------------------------------------------------- eyes


def sphere_centre(points) -> tuple[np.ndarray, float]:
    """Least-squares sphere through ``points`` (m, 3): ``(centre (3,), radius)``."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) < 4:
        raise ValueError("a sphere needs at least 4 points")
    a = np.c_[2 * p, np.ones(len(p))]
    sol, *_ = np.linalg.lstsq(a, (p * p).sum(axis=1), rcond=None)
    centre = sol[:3]
    r2 = sol[3] + centre @ centre
    if not np.isfinite(r2) or r2 <= 0:
        raise ValueError("the points do not lie on a sphere")
    return centre, float(np.sqrt(r2))


def gaze_rotation(centre, neutral_pupil, pupil) -> np.ndarray:
    """(3, 3) column-vector rotation about ``centre`` taking the neutral pupil's direction to
    ``pupil``'s (the shortest turn; identity when they coincide)."""
    c = np.asarray(centre, dtype=np.float64)
    a = np.asarray(neutral_pupil, dtype=np.float64) - c
    b = np.asarray(pupil, dtype=np.float64) - c
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, cos = np.linalg.norm(axis), float(a @ b)
    if s < 1e-15:
        return np.eye(3)
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - cos) * kx @ kx


def rotate_about(points, centre, rotation) -> np.ndarray:
    """``points`` (m, 3) turned by the column-vector ``rotation`` (3, 3) about ``centre``."""
    c = np.asarray(centre, dtype=np.float64)
    return (np.asarray(points, dtype=np.float64) - c) @ np.asarray(rotation).T + c


def rigid_fit(a, b) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rotation R (column vectors) and translation t with ``b ~ a @ R.T + t``."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return r, cb - ca @ r.T


# ---------------------------------------------------------------- jaw


def jaw_transform(face_basis, handle_displacements) -> tuple[np.ndarray, np.ndarray] | None:
    """The jaw's rigid motion ``(R (3, 3) column vectors, t (3,))``, face frame, for a smile's
    handle displacements (k, 3, face frame) on a face whose ``face_basis`` is a
    ``usdsmile.mesh.anatomy.AnatomicalBasis``; None when the face has no jaw or the smile
    opens none (then a jaw-attached mesh moves with the head only).

    The anatomy turns the jaw about its hinge in the face's normalised frame; back in the face
    frame that turn is exactly a rotation when the normalised frame scales y and z alike, and
    a slightly elliptical one when not.  The jaw's motion is the rigid motion closest (least
    squares) to that turn over the skin points that go fully with the jaw (weight >=
    ``JAW_FULL``: the lower lip and the chin), so every jaw-attached mesh (teeth, gums, tongue)
    moves by one and the same rigid motion, and by exactly the hinge turn on an evenly scaled
    face."""
    from usdsmile.mesh import jaw

    anatomy = getattr(face_basis, "anatomy", None)
    if anatomy is None or anatomy.weights is None or anatomy.pivot is None:
        return None
    scale = np.asarray(face_basis.scale, dtype=np.float64).reshape(3)
    hd = np.asarray(handle_displacements, dtype=np.float64) * scale
    angle, glide = jaw.opening(anatomy.keypoints, dict(zip(anatomy.labels, hd)), anatomy.pivot)
    if angle == 0.0 and glide == 0.0:
        return None
    weights = np.asarray(anatomy.weights, dtype=np.float64)
    full = weights >= JAW_FULL
    if full.sum() < 3:
        full = weights >= 0.5 * weights.max()
    pts = np.asarray(face_basis.points, dtype=np.float64)[full]
    moved = pts + jaw.jaw_motion(pts, np.ones(len(pts)), anatomy.pivot, angle, glide)
    return rigid_fit(pts / scale, moved / scale)


def jaw_offsets(points, motion, weights=None) -> np.ndarray:
    """(m, 3) offsets of ``points`` (m, 3, face frame) riding on the jaw's rigid ``motion``
    ``(R, t)`` (:func:`jaw_transform`), each scaled by its jaw weight (``weights`` (m,), None:
    all 1); zeros for ``motion`` None."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if motion is None:
        return np.zeros_like(p)
    r, t = motion
    off = p @ np.asarray(r).T + np.asarray(t) - p
    if weights is not None:
        off = off * np.asarray(weights, dtype=np.float64).reshape(-1, 1)
    return off


# ---------------------------------------------------------------- attachments and proposals

#: a point within this fraction of the eye separation from the skin is on it (a root).
ROOT_DISTANCE = 0.004
#: a piece with no root is bound point by point, each within this fraction of the eye separation.
MAX_DISTANCE = 0.1


@dataclass(frozen=True)
class Attachment:
    """One attached mesh of a rig (a SmileAttachment prim)."""

    mesh: str  # prim path of the attached Mesh
    mode: str = "static"
    key_point: str = ""  # 'eye': the pupil (LH, RH)
    binding: SurfaceBinding | None = None  # 'surface'
    path: str | None = None  # prim path of the SmileAttachment
    jaw_weights: np.ndarray | None = None  # 'jaw': (m,) per point in [0, 1]; None: all 1

    @property
    def moves_with_skin(self) -> bool:
        """Gets a BlendShape of its own (surface: follows the skin; jaw: rides on the jaw)."""
        return self.mode in DEFORMED

    @property
    def moves_with_head(self) -> bool:
        """Turned by the head rotation (everything but static; an eye through its eye prim)."""
        return self.mode != "static"


SURFACE_WORDS = ("lash", "occlusion", "lacrimal", "tear", "blend", "meniscus", "caruncle", "brow", "card")
EYE_WORDS = ("eyeball", "cornea", "sclera", "iris")
MOUTH_WORDS = ("teeth", "tooth", "gum", "tongue")
LOWER_WORDS = ("lower", "bottom", "mandib")
UPPER_WORDS = ("upper", "top", "maxill")


def _words(name: str) -> str:
    return "".join(c for c in name.lower() if c.isalnum())


def looks_like_eyeball(points_face, eye_separation: float) -> bool:
    """A closed-ish sphere of an eyeball's size (radius 10-35 % of the eye separation)."""
    try:
        centre, radius = sphere_centre(points_face)
    except ValueError:
        return False
    resid = np.abs(np.linalg.norm(np.asarray(points_face) - centre, axis=1) - radius)
    return 0.1 * eye_separation <= radius <= 0.35 * eye_separation and np.median(resid) < 0.1 * radius


def propose(name: str, points_face, *, eye_separation: float, lip_y: float) -> tuple[str, str, str]:
    """``(mode, key point, why)`` for a mesh called ``name`` with ``points_face`` (m, 3) in the
    rig's face frame: lashes, occlusion, lacrimal, blend -> surface; an eyeball -> eye (LH if
    it lies at +X, the subject's left); teeth, gums, tongue -> jaw when named lower or lying
    below the lips' midline, else rigid; anything else static."""
    words = _words(name)
    pts = np.asarray(points_face, dtype=np.float64).reshape(-1, 3)
    if any(w in words for w in SURFACE_WORDS):
        return "surface", "", "named like a mesh that lies on the skin"
    if any(w in words for w in EYE_WORDS) or ("eye" in words and "socket" not in words
                                              and looks_like_eyeball(pts, eye_separation)):
        side = "LH" if pts[:, 0].mean() > 0 else "RH"
        return "eye", side, f"an eyeball on the subject's {'left' if side == 'LH' else 'right'}"
    if any(w in words for w in MOUTH_WORDS):
        if any(w in words for w in LOWER_WORDS):
            return "jaw", "", "named lower"
        if any(w in words for w in UPPER_WORDS):
            return "rigid", "", "named upper"
        if pts[:, 1].max() < lip_y:
            return "jaw", "", "lies below the lips"
        if pts[:, 1].min() > lip_y:
            return "rigid", "", "lies above the lips"
        return "rigid", "", "spans the upper and lower mouth (cannot follow the jaw as one piece)"
    return "static", "", "not recognised as a face part"
