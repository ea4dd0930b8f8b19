"""A smile on a face asset's mesh: key-point handles -> offsets of every vertex.

Pure numpy (through :mod:`usdsmile.deform`): transfer, bake and inspect all get
their mesh offsets here, so the three agree by construction. The head rotation
is not part of the offsets: it is a rigid turn about O (a joint or an xform).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from . import params
from .errors import AssetError, KeyPointError
from .frame import to_face, vectors_to_mesh
from .model import FaceRig, SmileSet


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
    :mod:`usdsmile.mesh.anatomy`).  ``apply`` gives the face-frame vertex displacements."""
    from .deform import cached_basis
    from .mesh import anatomy
    from .usd.anatomy import jaw_pivot

    from .mesh import anatomy_cache
    from .deform import cache_directory

    pts = to_face(np.asarray(mesh_points, dtype=np.float64), rig.frame)
    labels = handle_labels(rig)
    pivot = jaw_pivot(rig)
    hs = handles(rig, labels)
    kp = {l: rig.keypoints[l].neutral for l in rig.labels}
    folder = cache_directory(cache_dir)
    try:
        ikey = anatomy_cache.input_key(pts, triangles, hs, eyeballs, pivot)
        face = anatomy_cache.load(folder, ikey, labels, kp, hs, eyeballs, len(pts))
        if face is None:
            face = anatomy.build(pts, triangles, hs, labels, kp, pivot=pivot, eyeballs=eyeballs)
            _store_anatomy(folder, ikey, face)
        residual = cached_basis(pts, triangles, hs, face.static, cache_dir=cache_dir)
    except ValueError as exc:
        raise AssetError(f"cannot deform the mesh: {exc}", file=rig.file, prim=rig.mesh) from exc
    if residual.key:
        bkey = anatomy_cache.key(residual.key, eyeballs, pivot)
        if not (folder / f"anatomy-{bkey}.npz").is_file():
            _store_anatomy(folder, bkey, face)
    return anatomy.AnatomicalBasis(residual, face, pts)


def _store_anatomy(folder, key, face) -> None:
    from .mesh import anatomy_cache

    try:
        anatomy_cache.store(folder, key, face)
    except OSError:
        pass  # a cache only saves time


def _warm_anatomy(rig: FaceRig, residual, points, eyeballs, cache_dir):
    """The stored anatomy of a warm basis (``asset_basis``'s fast path), or None."""
    from .deform import cache_directory
    from .mesh import anatomy, anatomy_cache
    from .usd.anatomy import jaw_pivot

    pivot = jaw_pivot(rig)
    labels = handle_labels(rig)
    face = anatomy_cache.load(cache_directory(cache_dir), anatomy_cache.key(residual.key, eyeballs, pivot),
                              labels, {l: rig.keypoints[l].neutral for l in rig.labels}, handles(rig, labels),
                              eyeballs, len(points))
    if face is None:
        return None
    return anatomy.AnatomicalBasis(residual, face, to_face(np.asarray(points, dtype=np.float64), rig.frame))


def asset_basis(stage, rig: FaceRig, *, cache_dir=None):
    """``(basis, mesh)`` of an asset's face: :func:`basis` through a fast path.

    A warm hit is found from the identity of the files that hold the mesh (real path,
    size, modification time, inode) and the rig's bindings and frame, recorded beside the
    cache the first time, so an unchanged asset skips reading its topology (10M indices on
    a 1.75M-point face) and hashing it. Any change to those files, or a missing record,
    takes the full path, which keys the cache by the mesh's content as always.
    ``mesh`` is a :class:`usdsmile.usdio.MeshData`, without topology on the fast path.
    """
    from . import deform, usdio

    from .usd.anatomy import eyeballs

    points_only = usdio.read_mesh(stage, rig.mesh, topology=False)
    usdio.check_bindings(rig, points_only)
    balls = eyeballs(stage, rig)
    alias = _alias_path(stage, rig, points_only, cache_dir)
    if alias is not None and alias.is_file():
        try:
            hit = deform.load_cached(alias.read_text().strip(), len(points_only.points),
                                     len(handle_labels(rig)), cache_dir=cache_dir)
        except OSError:
            hit = None
        warm = None if hit is None else _warm_anatomy(rig, hit, points_only.points, balls, cache_dir)
        if warm is not None:
            return warm, points_only
    mesh = usdio.read_mesh(stage, rig.mesh)
    face_basis = basis(rig, mesh.points, mesh.triangles, cache_dir=cache_dir, eyeballs=balls)
    if alias is not None and face_basis.key:
        try:
            from .atomic import write_text

            write_text(alias, face_basis.key + "\n")
        except Exception:  # noqa: BLE001 - the record only saves time; never fail for it
            pass
    return face_basis, mesh


def remember_basis(asset, rig: FaceRig, key: str, *, cache_dir=None) -> None:
    """Record ``key`` for the asset's current files (after an edit that kept its mesh), so the
    next :func:`asset_basis` on it takes the fast path."""
    from . import usdio
    from .atomic import write_text

    try:
        stage = usdio.open_stage(asset)
        alias = _alias_path(stage, rig, usdio.read_mesh(stage, rig.mesh, topology=False), cache_dir)
        if alias is not None and key:
            write_text(alias, key + "\n")
    except Exception:  # noqa: BLE001 - the record only saves time; never fail for it
        pass


def _alias_path(stage, rig: FaceRig, mesh, cache_dir):
    """The fast-path record for this asset's mesh, or None if its files cannot be identified."""
    import hashlib
    import os

    from pxr import Usd

    from . import usdio
    from .deform import METHOD_VERSION, cache_directory

    from .mesh.anatomy_cache import VERSION as ANATOMY_VERSION

    prim = stage.GetPrimAtPath(rig.mesh)
    parts = [METHOD_VERSION, ANATOMY_VERSION, rig.mesh, str(len(mesh.points))]
    for name in ("points", "faceVertexCounts", "faceVertexIndices"):
        stack = prim.GetAttribute(name).GetPropertyStack(Usd.TimeCode.Default())
        if not stack:
            return None
        for spec in stack:
            path = spec.layer.realPath
            if not path:
                return None  # an anonymous layer: nothing on disk to recognise it by
            path = usdio.original_file(path)  # an in-place edit's working copy: its asset
            try:
                st = os.stat(path)
            except OSError:
                return None
            parts.append(f"{name}|{path}|{st.st_size}|{st.st_mtime_ns}|{st.st_ino}|{spec.path}")
    for label in handle_labels(rig):
        b = rig.keypoints[label].binding
        parts.append(f"{label}|{b.vertex_indices}|{b.weights}")
    parts.append(repr(np.asarray(rig.frame, dtype=np.float64).tolist()))
    digest = hashlib.sha256("\n".join(parts).encode()).hexdigest()[:40]
    return cache_directory(cache_dir) / f"alias-{digest}.txt"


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
    units = params.face_units(rig.labels, rig.neutral())
    return float(units.get("ES", max(units["EXTX"], units["EXTY"])))

