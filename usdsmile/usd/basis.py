"""A face asset's deformation basis, with a fast path for an unchanged asset.

The pure part (handles, offsets) is :mod:`usdsmile.mesh.shapes`; this module reads the
mesh from the stage and recognises an asset's files to skip re-reading its topology.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.model import FaceRig
from usdsmile.mesh.shapes import basis, handle_labels, handles


def asset_basis(stage, rig: FaceRig, *, cache_dir=None):
    """``(basis, mesh)`` of an asset's face: :func:`basis` through a fast path.

    A warm hit is found from the identity of the files that hold the mesh (real path,
    size, modification time, inode) and the rig's bindings and frame, recorded beside the
    cache the first time, so an unchanged asset skips reading its topology (10M indices on
    a 1.75M-point face) and hashing it. Any change to those files, or a missing record,
    takes the full path, which keys the cache by the mesh's content as always.
    ``mesh`` is a :class:`usdsmile.usd.usdio.MeshData`, without topology on the fast path.
    """
    from usdsmile.mesh import cache
    from usdsmile.mesh.shapes import warm_basis
    from usdsmile.usd import rigchecks, usdio
    from usdsmile.usd.anatomy import eyeballs

    points_only = usdio.read_mesh(stage, rig.mesh, topology=False)
    usdio.check_bindings(rig, points_only)
    rigchecks.check_rest_pose(rig, points_only)
    balls = eyeballs(stage, rig)
    alias = _alias_path(stage, rig, points_only, cache_dir)
    if alias is not None and alias.is_file():
        try:
            hit = cache.load_cached(alias.read_text().strip(), len(points_only.points),
                                     len(handle_labels(rig)), handles=handles(rig, handle_labels(rig)),
                                     cache_dir=cache_dir)
        except OSError:
            hit = None
        warm = None if hit is None else warm_basis(rig, hit, points_only.points, balls, cache_dir)
        if warm is not None:
            return warm, points_only
    from usdsmile.core.progress import working

    mesh = usdio.read_mesh(stage, rig.mesh)
    with working(f"building the deformation basis of {rig.mesh} ({len(mesh.points):,} points; "
                 "cached for the next run)"):
        face_basis = basis(rig, mesh.points, mesh.triangles, cache_dir=cache_dir, eyeballs=balls)
    if alias is not None and face_basis.key:
        try:
            from usdsmile.core.atomic import write_text

            write_text(alias, face_basis.key + "\n", record=False)  # a cache record, not an output
        except Exception:  # noqa: BLE001 - the record only saves time; never fail for it
            pass
    return face_basis, mesh


def remember_basis(asset, rig: FaceRig, key: str, *, cache_dir=None) -> None:
    """Record ``key`` for the asset's current files (after an edit that kept its mesh), so the
    next :func:`asset_basis` on it takes the fast path."""
    from usdsmile.core.atomic import write_text
    from usdsmile.usd import usdio

    try:
        stage = usdio.open_stage(asset)
        alias = _alias_path(stage, rig, usdio.read_mesh(stage, rig.mesh, topology=False), cache_dir)
        if alias is not None and key:
            write_text(alias, key + "\n", record=False)
    except Exception:  # noqa: BLE001 - the record only saves time; never fail for it
        pass


def _alias_path(stage, rig: FaceRig, mesh, cache_dir):
    """The fast-path record for this asset's mesh, or None if its files cannot be identified."""
    import hashlib
    import os

    from pxr import Usd

    from usdsmile.mesh.cache import cache_directory
    from usdsmile.mesh.settings import METHOD_VERSION
    from usdsmile.usd import usdio

    from usdsmile.mesh.anatomy_cache import VERSION as ANATOMY_VERSION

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
    # the points' own content, as float32 (what USD stores: 12 MB at 1M points, ~10 ms with
    # SHA-256's CPU instructions): a file rewritten with its size, modification time and inode
    # kept still misses
    parts.append(hashlib.sha256(memoryview(np.ascontiguousarray(mesh.points, dtype="<f4")).cast("B")).hexdigest())
    digest = hashlib.sha256("\n".join(parts).encode()).hexdigest()[:40]
    return cache_directory(cache_dir) / f"alias-{digest}.txt"
