"""The per-face arrays of :class:`usdsmile.mesh.anatomy.Anatomy` on disk, beside the basis cache.

Keyed by the residual basis's key (a hash of the mesh, the bindings and the static mask),
the eyeballs' geometry and the pivot, so that a warm transfer that skips reading the mesh's
topology (``shapes.asset_basis``) still gets the same anatomy a cold one computes: the jaw
weights (float32, as built), the lid layers and the triangles that can turn over.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

from usdsmile.mesh import anatomy as anat
from usdsmile.mesh.eyeball import LidLayer

VERSION = "usdsmile.anatomy/4"


def key(basis_key: str, eyeballs, pivot) -> str:
    h = hashlib.blake2b(digest_size=20)
    h.update(f"{VERSION}|{basis_key}|{anat.LID_BAND}".encode())
    for name in ("PIVOT_DROP", "PIVOT_DEPTH", "LIP_SLACK", "STATIC_REACH"):
        h.update(repr(getattr(anat.jaw, name)).encode())
    h.update(b"none" if pivot is None else np.asarray(pivot, dtype="<f8").tobytes())
    for ball in eyeballs:
        h.update(np.asarray(ball.centre, dtype="<f8").tobytes() + repr(ball.radius).encode())
        if ball.triangles is not None:
            h.update(np.ascontiguousarray(ball.points, dtype="<f8").tobytes())
            h.update(np.ascontiguousarray(ball.triangles, dtype="<i8").tobytes())
    return h.hexdigest()


def store(directory: Path, digest: str, anatomy: "anat.Anatomy") -> None:
    arrays = {"static": anatomy.static, "watch": anatomy.triangles.astype(np.int32),
              "pivot": np.zeros(0) if anatomy.pivot is None else anatomy.pivot,
              "weights": np.zeros(0, np.float32) if anatomy.weights is None else anatomy.weights,
              "lids": np.array(len(anatomy.lids))}
    for i, layer in enumerate(anatomy.lids):
        arrays[f"lid{i}_indices"] = layer.indices
        arrays[f"lid{i}_thickness"] = layer.thickness
        arrays[f"lid{i}_fade"] = layer.fade
    directory.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f"anatomy-{digest}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as stream:
            np.savez(stream, **arrays)
        os.replace(tmp, directory / f"anatomy-{digest}.npz")
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def load(directory: Path, digest: str, labels, keypoints, handles, eyeballs, n: int) -> "anat.Anatomy | None":
    path = directory / f"anatomy-{digest}.npz"
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as d:
            static, watch, pivot, weights = d["static"], d["watch"], d["pivot"], d["weights"]
            lids = []
            for i, ball in enumerate(eyeballs):
                lids.append(LidLayer(ball, d[f"lid{i}_indices"], d[f"lid{i}_thickness"], d[f"lid{i}_fade"]))
            if int(d["lids"]) != len(eyeballs):
                return None
    except Exception:  # noqa: BLE001 - an unreadable record is a miss
        return None
    if static.shape != (n,) or (len(weights) and weights.shape != (n,)) or (len(watch) and watch.max() >= n):
        return None
    return anat.assemble(labels, keypoints, pivot if len(pivot) else None, weights if len(weights) else None,
                         static, lids, handles, watch, n)
