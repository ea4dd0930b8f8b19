"""Anatomy on top of the biharmonic deformation: a jaw, a nose that stays on the skull, lids
that slide over the eyeballs, and no more folded triangles than the smile needs.

The deformation of :mod:`usdsmile.mesh.deform` is one linear map from key-point (handle)
displacements to vertex displacements.  A face is not that simple:

1. **Jaw** (:mod:`usdsmile.mesh.jaw`).  The lower face turns about a hinge by the angle the
   J-K opening asks for; that turn moves every point by its jaw weight.  The handles' targets
   less what the jaw already gives them is the *residual*, carried by the biharmonic basis
   built with the jaw line, the chin and the nose's ridge (:mod:`usdsmile.mesh.nose`) static
   (:func:`static_mask`): the first two move with the jaw and nothing else, the ridge not at all.  A closed-mouth smile turns no jaw, so the chin and the jaw line stay
   where they were; an open-mouth smile drops them together.
2. **Lids** (:mod:`usdsmile.mesh.eyeball`).  Skin points resting on an eyeball on the neutral
   face are pushed back out along the eyeball's radius to their neutral thickness.
3. **Folds** (:func:`unfold`).  Where triangles turn over relative to the neutral (the
   commissure's slivers between the upper and the lower lip, as a lip corner is pulled), the
   displacement around them is replaced by one affine map fitted to its surroundings and the
   handles there, blended in smoothly: an affine map folds nothing.

Building an :class:`Anatomy` needs scipy (geodesics, a harmonic solve); applying one does not.
On a large mesh the jaw weights and the geodesic distances are computed on the solver's
coarse mesh and carried back (:mod:`usdsmile.mesh.coarse`); each smile's fold check tests
only the triangles a precomputed bound cannot clear (:mod:`usdsmile.mesh.folds`: the same
result as testing every triangle, a fraction of the work).

After 2 and 3 the handles are put back exactly by the basis itself (``W (d - C u)``, with
``C W = I``), so every key point still lands exactly on its target.  Pure numpy/scipy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from usdsmile.mesh import eyeball as eyes
from usdsmile.mesh import jaw

#: lid layer: skin points within this fraction of the eyeball's mean radius of its surface
LID_BAND = 0.2
#: fold repair: patch margin beyond a cluster of flipped triangles (x mouth width), and the
#: weight of the handles in the patch's affine fit (relative to all shell points together)
UNFOLD_MARGIN = 0.05
UNFOLD_HANDLE_WEIGHT = 100.0
#: rounds of (lids, folds, handles exact); a round that changes nothing ends them (an ICT
#: identity at +3 SD kept 2 folded triangles after 3 rounds once the nose was held still)
ROUNDS = 5


@dataclass(frozen=True)
class Anatomy:
    """What the anatomical deformation of one face needs (all face frame).

    labels : the handles' labels, in basis column order; keypoints : label -> neutral (3,);
    pivot : (3,) or None (no jaw); weights : (n,) float32 jaw weights; static : (n,) bool, the
    residual basis's static mask; lids : one LidLayer per eyeball; c : (k, n) csr handle matrix;
    triangles : the triangles that can turn over (a corner not static), used : their points;
    bounds : the fold bounds (:func:`usdsmile.mesh.folds.fold_bounds`) or None.
    """

    labels: tuple[str, ...]
    keypoints: dict
    pivot: np.ndarray | None
    weights: np.ndarray | None
    static: np.ndarray
    lids: tuple = ()
    c: object = None
    triangles: np.ndarray | None = None
    used: np.ndarray | None = None
    bounds: np.ndarray | None = None


def rig_pivot(rig) -> np.ndarray | None:
    """A rig's (``usdsmile.core.model.FaceRig``) authored jaw pivot, face frame, checked to be
    no pivot inside out (:func:`jaw.pivot_problem`); None when unauthored (then fitted)."""
    from usdsmile.core.errors import AssetError

    if rig.jaw_pivot is None:
        return None
    kp = {l: rig.keypoints[l].neutral for l in rig.labels}
    why = jaw.pivot_problem(rig.jaw_pivot, kp)
    if why:
        raise AssetError(f"jaw pivot {why}", file=rig.file, prim=rig.path, attribute="jawPivot",
                         hint="re-author the rig (usdsmile author fits it) or remove the attribute")
    return np.asarray(rig.jaw_pivot, dtype=np.float64)


class HandleMatrix:
    """The (k, n) handle matrix C as index/weight arrays: ``C @ x`` and its row sums in numpy
    (a warm deformation loads no scipy)."""

    def __init__(self, handles: Sequence, n: int):
        rows, cols, vals = [], [], []
        for j, (idx, w) in enumerate(handles):
            idx = np.atleast_1d(np.asarray(idx, dtype=np.int64))
            rows.append(np.full(len(idx), j))
            cols.append(idx)
            vals.append(np.atleast_1d(np.asarray(w, dtype=np.float64)))
        self.rows, self.cols, self.vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
        self.shape = (len(handles), n)

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        out = np.zeros((self.shape[0],) + x.shape[1:])
        np.add.at(out, self.rows, self.vals.reshape((-1,) + (1,) * (x.ndim - 1)) * x[self.cols])
        return out

    def positions(self, points: np.ndarray) -> np.ndarray:
        """Each handle's position: the weighted mean of its points, (k, 3)."""
        total = np.bincount(self.rows, weights=self.vals, minlength=self.shape[0])
        return (self @ points) / total[:, None]


def handle_matrix(handles: Sequence, n: int) -> HandleMatrix:
    return HandleMatrix(handles, n)


def static_mask(points, triangles, handles, labels, keypoints, coarse=None) -> np.ndarray:
    """The residual basis's static mask: ``deform.default_static_mask``, the jaw line and chin
    (``jaw.jaw_static``, on ``coarse`` when given) when the face has lips, and the nose's
    ridge (:func:`usdsmile.mesh.nose.nose_static`) when it shows one."""
    from usdsmile.mesh.nose import nose_static
    from usdsmile.mesh.static import default_static_mask

    static = default_static_mask(points, triangles, handles) | nose_static(points, keypoints)
    if jaw.has_jaw(keypoints):
        hv = {l: np.asarray(h[0]) for l, h in zip(labels, handles)}
        static = static | jaw.jaw_static(points, triangles, keypoints, hv, coarse)
    for idx, _ in handles:
        static[np.asarray(idx, dtype=np.int64)] = False
    return static


def build(points, triangles, handles, labels, keypoints, *, pivot=None, eyeballs=()) -> Anatomy:
    """The face's :class:`Anatomy`.  points (n, 3) and key points in the face frame; handles as
    ``deform.build_basis`` takes them, ``labels`` naming each; ``pivot`` the rig's jaw pivot
    (None: fitted, :func:`jaw.fit_pivot`); ``eyeballs`` a sequence of :class:`eyeball.Eyeball`."""
    pts = np.ascontiguousarray(points, dtype=np.float64)  # (to_face gives Fortran order: slow rows)
    tris = np.asarray(triangles, dtype=np.int64)
    labels = tuple(labels)
    kp = {l: np.asarray(v, dtype=np.float64) for l, v in keypoints.items()}
    from usdsmile.mesh.coarse import coarse_mesh

    coarse = coarse_mesh(pts, tris, handles)  # a large mesh: the fields on the solver's coarse mesh
    static = static_mask(pts, tris, handles, labels, kp, coarse)
    weights = None
    if jaw.has_jaw(kp):
        pivot = jaw.fit_pivot(pts, kp) if pivot is None else np.asarray(pivot, dtype=np.float64)
        hv = {l: np.asarray(h[0]) for l, h in zip(labels, handles)}
        weights = jaw.jaw_weights(pts, tris, kp, hv, coarse)
    else:
        pivot = None
    used = np.zeros(len(pts), bool)
    used[tris.reshape(-1)] = True
    lids = []
    for ball in eyeballs:
        layer = eyes.lid_layer(np.where(used[:, None], pts, np.inf), ball, LID_BAND * ball.mean_radius())
        lids.append(layer)
    if weights is not None:  # what the cache stores: a warm run computes the same numbers
        weights = weights.astype(np.float32)
    from usdsmile.mesh.folds import best_corner_first, spatial_order

    watch = tris[~static[tris].all(axis=1)]
    watch = best_corner_first(pts, watch[spatial_order(pts, watch)])  # blocks of the fold bounds: patches
    return assemble(labels, kp, pivot, weights, static, tuple(lids), handles, watch, len(pts))


def assemble(labels, keypoints, pivot, weights, static, lids, handles, watch, n, bounds=None, used=None) -> Anatomy:
    """An :class:`Anatomy` from its stored parts (``watch``: the triangles that can turn over;
    ``used``: their points, found from them when not given)."""
    # int32 as the cache stores them (a warm run converts nothing)
    watch = np.ascontiguousarray(watch, dtype=np.int32 if n < 2 ** 31 else np.int64).reshape(-1, 3)
    if used is None:
        used = np.zeros(n, bool)
        used[watch.reshape(-1)] = True
    return Anatomy(tuple(labels), keypoints, pivot, weights, np.asarray(static, dtype=bool), tuple(lids),
                   handle_matrix(handles, n), watch, used, bounds)


def deform(anatomy: Anatomy, basis, points, handle_displacements) -> np.ndarray:
    """(n, 3) face-frame displacement of every point for the handles' (k, 3) displacements;
    ``basis`` is the residual basis (built with ``anatomy.static``)."""
    pts = np.asarray(points, dtype=np.float64)
    hd = np.asarray(handle_displacements, dtype=np.float64)
    c = anatomy.c
    disp = np.zeros_like(pts)
    angle = 0.0
    if anatomy.weights is not None:
        by_label = dict(zip(anatomy.labels, hd))
        angle, glide = jaw.opening(anatomy.keypoints, by_label, anatomy.pivot)
        disp = jaw.jaw_motion(pts, anatomy.weights, anatomy.pivot, angle, glide)
    residual = hd - c @ disp  # what the basis has carried so far (the fold bounds' input)
    disp = disp + basis.apply(residual)
    touched = np.zeros(len(pts), dtype=bool)  # points the lids or a repair moved
    memo: dict = {}
    for _ in range(ROUNDS):
        before = disp
        where, push = lid_push(anatomy, pts, disp, touched)
        pushed = len(where) > 0
        if pushed:
            disp = disp.copy()
            disp[where] += push
        checked = disp
        if anatomy.triangles is not None:
            disp = unfold(anatomy, basis, pts, disp, hd, angle=angle, residual=residual, touched=touched,
                          memo=memo)
        repaired = disp is not checked
        step = hd - c @ disp
        residual = residual + step
        if not (pushed or repaired):
            # only the basis's own float32 rounding is left (C W = I to ~1e-7): put the key
            # points back through the rows of their own points (C touches no other), a change
            # of ~1e-7 of the step there, below what the float32 offsets hold; another round
            # would find the same
            rows = np.sort(c.cols)
            rows = rows[np.r_[True, rows[1:] != rows[:-1]]]  # (np.unique would import numpy.ma: 12 ms)
            disp[rows] += basis.take(rows) @ step
            break
        disp = disp + basis.apply(step)  # the key points back on their targets
        if np.array_equal(before, disp):
            break
    return disp


def lid_push(anatomy: Anatomy, pts, disp, touched=None) -> tuple[np.ndarray, np.ndarray]:
    """``(points (m,), push (m, 3))``: what keeps every lid layer outside its eyeball, at the
    points it moves (each layer from the same ``disp``; a point two layers move gets their
    sum); ``touched`` (n,) bool, when given, is set there.  Only the layers' points are read."""
    where, pushes = [], []
    for layer in anatomy.lids:
        if len(layer.indices) == 0:
            continue
        step = eyes.push_out(layer, pts[layer.indices] + disp[layer.indices])
        moved = np.any(step != 0, axis=1)
        where.append(layer.indices[moved])
        pushes.append(step[moved])
    if not where or sum(len(w) for w in where) == 0:
        return np.zeros(0, np.int64), np.zeros((0, 3))
    idx, steps = np.concatenate(where), np.concatenate(pushes)
    order = np.argsort(idx, kind="stable")  # (layer order within a point: the sums as before)
    idx, steps = idx[order], steps[order]
    first = np.r_[True, idx[1:] != idx[:-1]]
    total = np.add.reduceat(steps, np.nonzero(first)[0], axis=0) if not first.all() else steps
    idx = idx[first]
    if touched is not None:
        touched[idx] = True
    return idx, total


def unfold(anatomy: Anatomy, basis, pts, disp, hd, *, angle: float = 0.0, residual=None,
           touched=None, memo=None) -> np.ndarray:
    """Replace the displacement around each cluster of flipped triangles by one affine map.

    For a cluster with centroid ``c0`` and radius ``r0``: the patch is the ball of radius
    ``rho = r0 + UNFOLD_MARGIN x scale`` (scale: the key points' mouth width, else their extent),
    the map ``u(p) = M (p - c0) + t`` is fitted (least squares) to the displacement on the shell
    ``rho <= |p - c0| < 1.5 rho`` and to the handles in the shell's reach (weighted so they
    dominate), and blended in with a smoothstep from 1 inside the ball to 0 at 1.5 rho.  An
    affine map turns no triangle over (a smile's maps are far from singular), so the folds go;
    the caller puts the key points back exactly.

    Only the triangles the smile might turn over are tested (:mod:`usdsmile.mesh.folds`:
    ``disp`` is the jaw's turn by ``angle`` plus the basis applied to ``residual`` (k, 3)
    except at the ``touched`` points, whose triangles are tested too); without ``residual`` or
    the anatomy's bounds, every triangle is.  ``memo`` (a dict kept over the rounds of one
    deformation) keeps the neutral corners of the triangles tested last.
    """
    from usdsmile.mesh import folds
    from usdsmile.mesh.topology import flipped_triangles

    tris = anatomy.triangles
    if anatomy.bounds is not None and residual is not None:
        check = folds.candidates(anatomy.bounds, angle, residual)
        if touched is not None and touched.any():
            also = touched[tris[:, 0]] | touched[tris[:, 1]] | touched[tris[:, 2]]
            also[check] = True
            check = np.nonzero(also)[0]
        if memo is not None and memo.get("which") is not None:  # within the last round's set:
            inside = np.zeros(len(tris), dtype=bool)  # test that set again (the others there
            inside[memo["which"]] = True  # provably keep their side) and reuse its corners
            if inside[check].all():
                check = memo["which"]
        bad = check[folds.flipped(pts, disp, tris, check, memo)] if len(check) else check
    else:
        bad = flipped_triangles(pts, pts + disp, tris)
    if len(bad) == 0:
        return disp
    return folds.repair(tris, bad, pts, disp, anatomy.used, anatomy.c.positions(pts), hd, _scale(anatomy),
                        UNFOLD_MARGIN, UNFOLD_HANDLE_WEIGHT, touched)


def with_bounds(anatomy: Anatomy, weights, points) -> Anatomy:
    """``anatomy`` with its fold bounds (:func:`usdsmile.mesh.folds.fold_bounds`) for the
    residual basis ``weights`` (n, k), points in the anatomy's frame."""
    from dataclasses import replace

    from usdsmile.mesh import folds

    glide = 0.0
    if anatomy.pivot is not None and "K" in anatomy.keypoints:
        glide = float(np.linalg.norm(np.asarray(anatomy.keypoints["K"]) - anatomy.pivot))
    bounds = folds.fold_bounds(points, anatomy.triangles, weights, anatomy.weights, anatomy.pivot, glide)
    return replace(anatomy, bounds=bounds)


def _scale(anatomy: Anatomy) -> float:
    kp = anatomy.keypoints
    if "LI" in kp and "RI" in kp:
        return float(kp["LI"][0] - kp["RI"][0])
    pos = np.array(list(kp.values()))
    return float(np.ptp(pos, axis=0).max())


class AnatomicalBasis:
    """A residual :class:`usdsmile.mesh.deform.DeformationBasis` with the face's :class:`Anatomy`:
    ``apply(handle_displacements)`` is :func:`deform`, so every caller of a basis (transfer,
    bake, inspect) gets the anatomical deformation.  ``points`` and the anatomy are in the
    frame ``scale`` takes the face frame to (the normalised frame); ``apply`` takes and gives
    face-frame displacements.  ``key``, ``static``, ``weights``,
    ``method`` are the residual basis's."""

    def __init__(self, basis, anatomy: Anatomy, points, scale=(1.0, 1.0, 1.0)):
        self.basis = basis
        self.anatomy = anatomy
        self.points = np.ascontiguousarray(points, dtype=np.float64)  # row gathers: C order
        self.scale = np.asarray(scale, dtype=np.float64).reshape(3)  # face frame -> the anatomy's frame

    def __getattr__(self, name):
        return getattr(self.basis, name)

    def apply(self, handle_displacements) -> np.ndarray:
        hd = np.asarray(handle_displacements, dtype=np.float64)
        if hd.ndim != 2 or hd.shape[0] != self.basis.n_handles:
            raise ValueError(f"handle_displacements must have shape ({self.basis.n_handles}, 3), got {hd.shape}")
        return deform(self.anatomy, self.basis, self.points, hd * self.scale) / self.scale
