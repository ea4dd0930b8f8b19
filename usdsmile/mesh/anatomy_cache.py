"""The per-face arrays of :class:`usdsmile.mesh.anatomy.Anatomy` on disk, beside the basis cache.

Stored twice: keyed by what it is built from (points, triangles, handles, eyeballs, pivot:
a warm ``shapes.basis`` loads it without scipy), and by the residual basis's key with the
eyeballs and the pivot (a warm ``shapes.asset_basis`` that skips reading the topology).
Either way a warm run gets exactly what a cold one computes: the jaw weights (float32, as
built), the static mask, the lid layers and the triangles that can turn over.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from usdsmile.mesh import anatomy as anat
from usdsmile.mesh.cache import read_members, save_npz
from usdsmile.mesh.hashing import crcs
from usdsmile.mesh.eyeball import LidLayer

VERSION = "usdsmile.anatomy/11"


def input_key(points, triangles, handles, eyeballs, pivot) -> str:
    """The key of an anatomy by what it is built from (numpy hashing only: a warm run loads
    no scipy): points (as float32, as USD stores them), triangles, handles, eyeballs, pivot."""
    h = hashlib.blake2b(digest_size=20)
    h.update(np.ascontiguousarray(points, dtype="<f4").tobytes())
    h.update(np.ascontiguousarray(triangles, dtype="<i4").tobytes())
    for idx, w in handles:
        h.update(np.asarray(idx, dtype="<i8").tobytes() + b"|" + np.asarray(w, dtype="<f8").tobytes() + b";")
    return key("inputs:" + h.hexdigest(), eyeballs, pivot)


def key(basis_key: str, eyeballs, pivot) -> str:
    """The key of an anatomy by its residual basis's key (``shapes.asset_basis``'s fast path)."""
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


#: the large arrays of a record, read straight into memory and checked by the record's own CRC32s
CHECKED = ("static", "watch", "used", "weights", "bounds", "block_rates")


def store(directory: Path, digest: str, anatomy: "anat.Anatomy") -> None:
    arrays = {"static": anatomy.static, "watch": anatomy.triangles.astype(np.int32), "used": anatomy.used,
              "pivot": np.zeros(0) if anatomy.pivot is None else anatomy.pivot,
              "weights": np.zeros(0, np.float32) if anatomy.weights is None else anatomy.weights,
              "lids": np.array(len(anatomy.lids)),
              "bounds": np.zeros((0, 2), np.float32) if anatomy.bounds is None else anatomy.bounds[0],
              "block_rates": np.zeros((0, 0), np.float32) if anatomy.bounds is None else anatomy.bounds[1]}
    for i, layer in enumerate(anatomy.lids):
        arrays[f"lid{i}_indices"] = layer.indices
        arrays[f"lid{i}_thickness"] = layer.thickness
        arrays[f"lid{i}_fade"] = layer.fade
    save_npz(directory / f"anatomy-{digest}.npz", **arrays, crc=crcs([arrays[name] for name in CHECKED]))


def load(directory: Path, digest: str, labels, keypoints, handles, eyeballs, n: int) -> "anat.Anatomy | None":
    path = directory / f"anatomy-{digest}.npz"
    if not path.is_file():
        return None
    lid_names = [f"lid{i}_{part}" for i in range(len(eyeballs)) for part in ("indices", "thickness", "fade")]
    try:
        d = read_members(path, CHECKED, small=("pivot", "lids", "crc", *lid_names))
        if d is None or int(d["lids"]) != len(eyeballs) or not np.array_equal(d["crc"], crcs([d[k] for k in CHECKED])):
            return None
    except Exception:  # noqa: BLE001 - an unreadable record is a miss
        return None
    static, watch, used, pivot, weights = d["static"], d["watch"], d["used"], d["pivot"], d["weights"]
    bounds = (d["bounds"], d["block_rates"])
    lids = [LidLayer(ball, d[f"lid{i}_indices"], d[f"lid{i}_thickness"], d[f"lid{i}_fade"])
            for i, ball in enumerate(eyeballs)]
    if (static.shape != (n,) or used.shape != (n,) or used.dtype != bool or (len(weights) and weights.shape != (n,))
            or watch.ndim != 2 or (len(watch) and watch.max() >= n)):
        return None
    from usdsmile.mesh.folds import BLOCK

    per_tri, blocks = bounds
    if (per_tri.shape != (len(watch), 2) or blocks.shape != ((len(watch) + BLOCK - 1) // BLOCK, len(handles))
            or per_tri.dtype != np.float32 or blocks.dtype != np.float32
            or not (np.all(np.isfinite(per_tri)) and np.all(np.isfinite(blocks)))):
        return None  # (no bounds: stored before the residual basis existed; rebuilt then)
    return anat.assemble(labels, keypoints, pivot if len(pivot) else None, weights if len(weights) else None,
                         static, lids, handles, watch, n, bounds, used=used)
