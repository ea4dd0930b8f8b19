"""A smile on a face asset's mesh: key-point handles -> offsets of every vertex.

Pure numpy (through :mod:`usdsmile.mesh.deform`; reading an asset's basis is :mod:`usdsmile.usd.basis`): transfer, bake and inspect all get
their mesh offsets here, so the three agree by construction. The head rotation
is not part of the offsets: it is a rigid turn about O (a joint or an xform).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from usdsmile.core import params
from usdsmile.core.errors import AssetError, KeyPointError
from usdsmile.core.frame import to_face, vectors_to_mesh
from usdsmile.core.model import FaceRig, SmileSet


def handle_labels(rig: FaceRig) -> tuple[str, ...]:
    """The key points that steer the mesh: every key point bound on it.

    O is not a handle: it is the midpoint of LD and RD, so its motion follows theirs.
    """
    return tuple(l for l in rig.labels if rig.keypoints[l].binding.on_mesh)


def handles(rig: FaceRig, labels: Sequence[str] | None = None) -> list[tuple[tuple[int, ...], tuple[float, ...]]]:
    labels = handle_labels(rig) if labels is None else labels
    return [(rig.keypoints[l].binding.vertex_indices, rig.keypoints[l].binding.weights) for l in labels]


def smiling_positions(rig: FaceRig, smile: SmileSet) -> dict[str, np.ndarray]:
    """label -> smiling position (face frame, head rotation removed) on this rig's face."""
    labels = [l for l in smile.labels if l in rig.keypoints]
    if smile.smiling is not None and len(smile.smiling) == len(smile.labels):
        rows = {l: smile.smiling[i] for i, l in enumerate(smile.labels)}
        return {l: rows[l] for l in labels}
    keep = [smile.labels.index(l) for l in labels]
    fallbacks = [f for f in smile.paper_fallbacks if f.rpartition(".")[0] in labels]
    smiling = params.apply(labels, rig.neutral(labels), smile.parameters[keep], mode=smile.mode,
                           paper_fallbacks=fallbacks)
    return dict(zip(labels, smiling))


def handle_displacements(rig: FaceRig, smile: SmileSet, labels: Sequence[str] | None = None) -> np.ndarray:
    """(k, 3) face-frame displacement of each handle; O and key points the set lacks stay."""
    labels = handle_labels(rig) if labels is None else labels
    target = smiling_positions(rig, smile)
    out = np.zeros((len(labels), 3))
    for i, label in enumerate(labels):
        if label in target:
            out[i] = target[label] - rig.keypoints[label].neutral
    if not np.all(np.isfinite(out)):
        raise KeyPointError(f"smile set {smile.name} gives non-finite key points", file=rig.file, prim=rig.path)
    return out


def basis(rig: FaceRig, mesh_points, triangles, *, cache_dir=None, eyeballs=()):
    """The face's deformation (face-frame geometry, one column per handle): the cached
    residual basis with the face's anatomy on top (jaw, lids over ``eyeballs``, folds; see
    :mod:`usdsmile.mesh.anatomy`).  ``apply`` gives the face-frame vertex displacements.

    Both are computed in the face's normalised frame (:mod:`usdsmile.mesh.normalised`: per-axis
    scale equivariant, the anatomy included).  The anatomy is cached too, keyed by what it is
    built from, so a warm call loads no scipy.
    """
    from usdsmile.mesh import anatomy, anatomy_cache
    from usdsmile.mesh.cache import cache_directory, cached_basis
    from usdsmile.mesh.normalised import axis_scale

    pts = np.ascontiguousarray(to_face(np.asarray(mesh_points, dtype=np.float64), rig.frame))
    labels = handle_labels(rig)
    pivot = anatomy.rig_pivot(rig)
    hs = handles(rig, labels)
    folder = cache_directory(cache_dir)
    try:
        scale = axis_scale(pts, hs)
        pts = pts * scale
        kp = {l: rig.keypoints[l].neutral * scale for l in rig.labels}
        pivot = None if pivot is None else pivot * scale
        eyeballs = [ball.scaled(scale) for ball in eyeballs]
        ikey = anatomy_cache.input_key(pts, triangles, hs, eyeballs, pivot)
        face = anatomy_cache.load(folder, ikey, labels, kp, hs, eyeballs, len(pts))
        if face is None:
            face = anatomy.build(pts, triangles, hs, labels, kp, pivot=pivot, eyeballs=eyeballs)
        residual = cached_basis(pts, triangles, hs, face.static, cache_dir=cache_dir)
        if face.bounds is None:  # built now: its fold bounds need the residual basis
            face = anatomy.with_bounds(face, residual.weights, pts)
            _store_anatomy(folder, ikey, face)
    except (ValueError, ArithmeticError, RuntimeError) as exc:  # RuntimeError: scipy's "Factor is exactly singular"
        raise AssetError(f"cannot deform the mesh: {exc}", file=rig.file, prim=rig.mesh) from exc
    if residual.key:
        bkey = anatomy_cache.key(residual.key, eyeballs, pivot)
        if not (folder / f"anatomy-{bkey}.npz").is_file():
            _store_anatomy(folder, bkey, face, same_as=folder / f"anatomy-{ikey}.npz")
    return anatomy.AnatomicalBasis(residual, face, pts, scale)


def warm_basis(rig: FaceRig, residual, points, eyeballs, cache_dir=None):
    """:func:`basis` from a warm residual basis and the anatomy stored under its key, without
    the topology (``usdsmile.usd.basis.asset_basis``'s fast path); None when it is not stored."""
    from usdsmile.mesh import anatomy, anatomy_cache
    from usdsmile.mesh.cache import cache_directory
    from usdsmile.mesh.normalised import axis_scale

    pivot = anatomy.rig_pivot(rig)
    labels = handle_labels(rig)
    hs = handles(rig, labels)
    pts = to_face(np.asarray(points, dtype=np.float64), rig.frame)
    try:
        scale = axis_scale(pts, hs)
    except ValueError:
        return None
    pivot = None if pivot is None else pivot * scale
    eyeballs = [ball.scaled(scale) for ball in eyeballs]
    face = anatomy_cache.load(cache_directory(cache_dir), anatomy_cache.key(residual.key, eyeballs, pivot),
                              labels, {l: rig.keypoints[l].neutral * scale for l in rig.labels}, hs,
                              eyeballs, len(pts))
    if face is None:
        return None
    return anatomy.AnatomicalBasis(residual, face, pts * scale, scale)


def _store_anatomy(folder, key, face, same_as=None) -> None:
    """Store the anatomy under ``key``; ``same_as``: a record of the same anatomy already
    written (under the input key), hard-linked instead of written again (47 MB at 1M points)."""
    import os

    from usdsmile.mesh import anatomy_cache

    try:
        if same_as is not None and same_as.is_file():
            try:
                os.link(same_as, folder / f"anatomy-{key}.npz")
                return
            except FileExistsError:
                return
            except OSError:  # no hard links here: write it
                pass
        anatomy_cache.store(folder, key, face)
    except OSError:
        pass  # a cache only saves time


def mesh_offsets(rig: FaceRig, smile: SmileSet, face_basis) -> np.ndarray:
    """(n, 3) offsets of the mesh's points in mesh-local space for ``smile``."""
    return vectors_to_mesh(face_basis.apply(handle_displacements(rig, smile)), rig.frame)


def moving_points(offsets, face_size: float, rel_tol: float = 1e-7) -> np.ndarray:
    """Indices (m,) of the points whose offset exceeds ``rel_tol * face_size`` on some axis."""
    o = np.asarray(offsets)
    largest = np.maximum(np.maximum(np.abs(o[:, 0]), np.abs(o[:, 1])), np.abs(o[:, 2]))  # 6x axis=1
    return np.nonzero(largest > rel_tol * face_size)[0]


def face_size(rig: FaceRig) -> float:
    """The eye separation ES (or the key points' extent): the scale of every tolerance."""
    return params.face_size(params.face_units(rig.labels, rig.neutral()))
