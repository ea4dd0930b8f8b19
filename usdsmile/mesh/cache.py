"""The on-disk cache of deformation bases, keyed by a hash of everything that defines them.
"""

from __future__ import annotations

import hashlib
import logging
import os
import struct
import tempfile
import warnings
import zipfile
from pathlib import Path
from typing import Sequence

import numpy as np

from usdsmile.mesh import settings
from usdsmile.mesh.hashing import crcs, digests as _digests, halves as _halves
from usdsmile.mesh.deform import DeformationBasis, build_basis, exact_handle_rows
from usdsmile.mesh.operators import (
    _as_points,
    _as_static,
    _checked_triangles,
    _handle_arrays,
)
from usdsmile.mesh.settings import Handle

log = logging.getLogger(__name__)


def cache_directory(cache_dir: str | os.PathLike[str] | None = None) -> Path:
    """The basis cache folder: ``cache_dir``, else $USDSMILE_CACHE_DIR, else
    $XDG_CACHE_HOME/usdsmile, else ~/.cache/usdsmile."""
    if cache_dir is not None:
        return Path(cache_dir)
    from usdsmile.core import environment

    env = environment.get("USDSMILE_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "usdsmile"


def _basis_key(pts: np.ndarray, tris: np.ndarray, coo: tuple, static: np.ndarray | None,
               method: str, reduced: bool | str | None) -> str:
    # points as float32 (what USD stores; a basis is smooth in them, and float32 halves the
    # bytes to hash) and triangles as int32: ~60 MB instead of ~130 MB at 1.75M vertices
    h = hashlib.blake2b(digest_size=20)
    h.update(f"{settings.METHOD_VERSION}|{method}|{reduced}|{settings.DIRECT_MAX_FREE}|{settings.REDUCED_TARGET}|{settings.PROXY_TARGET}|"
             f"{settings.PREPASS_FROM}|{settings.PREPASS_TO}|"
             f"{settings.STATIC_BAND}|{settings.STATIC_FAR}|{pts.shape}|{tris.shape}|{coo[3]}".encode())
    p32 = np.ascontiguousarray(pts, dtype="<f4")
    t32 = np.ascontiguousarray(tris, dtype="<i4" if len(pts) < 2 ** 31 else "<i8")
    for d in _digests([*_halves(p32), *_halves(t32)]):
        h.update(d)
    rows, cols, vals, _ = coo
    h.update(np.ascontiguousarray(rows, dtype="<i8").tobytes())
    h.update(np.ascontiguousarray(cols, dtype="<i8").tobytes())
    h.update(np.ascontiguousarray(vals, dtype="<f8").tobytes())
    h.update(b"default-static" if static is None else np.packbits(static).tobytes())
    return h.hexdigest()


def _checksum(weights: np.ndarray, static: np.ndarray) -> np.ndarray:
    """Two CRC32s of the weights' halves (two threads) and one of the static mask, (3,) uint32."""
    return crcs([*_halves(weights), np.ascontiguousarray(static, dtype=np.uint8)])


def _read_stored_npy(stream, info: zipfile.ZipInfo) -> np.ndarray | None:
    """A stored (uncompressed) ``.npy`` member of an ``.npz``, read straight into an array
    (zipfile would CRC it serially as it reads; ``_checksum`` covers it instead)."""
    if info.compress_type != zipfile.ZIP_STORED:
        return None
    stream.seek(info.header_offset)
    local = stream.read(30)
    if len(local) != 30 or local[:4] != b"PK\x03\x04":
        return None
    name_len, extra_len = struct.unpack("<HH", local[26:30])
    stream.seek(info.header_offset + 30 + name_len + extra_len)
    version = np.lib.format.read_magic(stream)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(stream)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(stream)
    else:
        return None
    if fortran or dtype.hasobject:
        return None
    array = np.empty(shape, dtype=dtype)
    if array.size == 0:
        return array
    view = memoryview(array.reshape(-1).view(np.uint8))
    if stream.readinto(view) != view.nbytes:
        return None
    return array


def handles_hold(weights, coo: tuple, tol: float = 1e-4) -> bool:
    """True when ``C W = I``: every handle's weighted vertices sum to 1 in its own column and 0
    in the others (what a basis built for these handles satisfies; float32 rounding aside).
    ``weights``: the (n, k) matrix, or a basis with ``take(rows)`` (a prolongated one)."""
    rows, cols, vals, k = coo
    at = weights.take(cols) if hasattr(weights, "coarse") else weights[cols]
    if at.ndim != 2 or at.shape[1] != k:
        return False
    cw = np.zeros((k, k))
    np.add.at(cw, rows, vals[:, None] * at.astype(np.float64))
    return bool(np.abs(cw - np.eye(k)).max() <= tol)


def _rejected(path: Path, why: str) -> None:
    log.warning("deformation cache entry %s %s: recomputing it", path.name, why)
    return None


def _load(path: Path, key: str, n: int, k: int, coo: tuple | None = None) -> DeformationBasis | None:
    try:
        with open(path, "rb") as stream, np.load(stream, allow_pickle=False) as data:
            stored_key = str(data["key"])
            if stored_key != key:
                return None
            static = data["static"]
            method = str(data["method"])
            crc = np.asarray(data["crc"])
            if "coarse" in data.files:
                return _load_prolongated(path, data, stream, static, method, key, crc, n, k, coo)
            weights = _read_stored_npy(stream, data.zip.getinfo("weights.npy"))
    except Exception:  # noqa: BLE001 - any unreadable file is a cache miss
        return None
    if (weights is None or weights.shape != (n, k) or weights.dtype != np.float32
            or static.shape != (n,) or static.dtype != bool or crc.shape != (3,)
            or not np.array_equal(crc, _checksum(weights, static))):
        return _rejected(path, "is torn, of another shape or fails its checksum")
    # what is found is checked, never trusted: finite weights that meet the handles' constraints
    if not np.isfinite(weights).all():
        return _rejected(path, "holds non-finite weights")
    if coo is not None and not handles_hold(weights, coo):
        return _rejected(path, "does not meet this face's handle constraints (C W != I)")
    return DeformationBasis._trusted(weights, static, method, key)


#: the arrays of a prolongated basis's cache entry (usdsmile.mesh.prolongated), checksummed in this order
PROLONGATED = ("index", "bary", "coarse", "exact_rows", "exact_values")


def _load_prolongated(path, data, stream, static, method, key, crc, n, k, coo):
    from usdsmile.mesh.prolongated import ProlongatedBasis

    parts = _members(stream, data, PROLONGATED)
    if parts is None:
        return _rejected(path, "is torn, of another shape or fails its checksum")
    if (static.shape != (n,) or static.dtype != bool or crc.shape != (len(PROLONGATED) + 1,)
            or parts["index"].shape != (3, n) or parts["coarse"].ndim != 2 or parts["coarse"].shape[1] != k
            or not np.array_equal(crc, crcs([*parts.values(), static]))):
        return _rejected(path, "is torn, of another shape or fails its checksum")
    try:  # checks the shapes, the index range and finiteness
        basis = ProlongatedBasis(*parts.values(), static, method, key)
    except ValueError:
        return _rejected(path, "holds non-finite weights or indices out of range")
    if coo is not None and not handles_hold(basis, coo):
        return _rejected(path, "does not meet this face's handle constraints (C W != I)")
    return basis


def read_members(path: Path, names, small=()) -> dict | None:
    """The named arrays of a cache entry written by :func:`save_npz`, read straight into
    memory (``small``: through ``np.load``); None when a member is missing or not stored
    plainly.  The caller checks them (zip's own CRC is not: the entry carries its own)."""
    with open(path, "rb") as stream, np.load(stream, allow_pickle=False) as data:
        out = _members(stream, data, names)
        return None if out is None else {**{name: data[name] for name in small}, **out}


def _members(stream, data, names) -> dict | None:
    """``{name: array}`` of an open entry's plainly stored members, read into memory; None when
    one is not stored plainly."""
    out = {}
    for name in names:
        a = _read_stored_npy(stream, data.zip.getinfo(name + ".npy"))
        if a is None:
            return None
        out[name] = a
    return out


def save_npz(path: Path, **arrays) -> None:
    """Write a cache entry: ``np.savez`` to a temporary file beside ``path``, then rename.
    No fsync: this is a cache; a file torn by a crash fails its checksum and is rebuilt."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as stream:
            np.savez(stream, **arrays)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _store(path: Path, basis: DeformationBasis) -> None:
    if hasattr(basis, "coarse"):  # prolongated: its factors (~3x smaller than the dense weights)
        parts = basis.arrays()
        save_npz(path, **parts, static=basis.static, key=np.str_(basis.key), method=np.str_(basis.method),
                 crc=crcs([*(parts[name] for name in PROLONGATED), basis.static]))
        return
    save_npz(path, weights=basis.weights, static=basis.static, key=np.str_(basis.key),
             method=np.str_(basis.method), crc=_checksum(basis.weights, basis.static))


def _as_stored(basis: DeformationBasis, key: str, c_rows: tuple) -> DeformationBasis:
    """The basis as the cache keeps it: float32 weights (4 bytes a weight: 140 MB instead of
    280 MB at 1.75M vertices and 20 handles), with each single-vertex handle's row set to its
    exact value e_j / w (the solve meets it to ~1e-15), so that handle still moves exactly.
    A prolongated basis keeps its factors (float32) and those rows."""
    if hasattr(basis, "coarse"):
        return basis.stored(c_rows, key)
    w = np.array(basis.weights, dtype=np.float32)
    rows, values = exact_handle_rows(lambda r: w[r], c_rows)
    w[rows] = values
    return DeformationBasis(w, basis.static, basis.method, key)


def cached_basis(points: np.ndarray, triangles: np.ndarray, handles: Sequence[Handle],
                 static: np.ndarray | None = None, *, cache_dir: str | os.PathLike[str] | None = None,
                 method: str = "biharmonic", reduced: bool | None = None) -> DeformationBasis:
    """``build_basis`` through an on-disk cache (see ``cache_directory``).

    The key hashes points (as float32), triangles, handles, the static mask and the method
    version; a missing, unreadable or corrupt file (CRC32 of the weights) is rebuilt and
    rewritten atomically.  An unwritable cache folder only warns.  The weights are float32
    (a built basis is rounded the same way, so a cold and a warm run agree exactly).
    """
    if method not in settings.METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {settings.METHODS}")
    pts = _as_points(points)
    n = len(pts)
    tris = _checked_triangles(triangles, n)
    coo = _handle_arrays(handles, n)
    mask = _as_static(static, n)
    key = _basis_key(pts, tris, coo, mask, method, reduced)
    path = cache_directory(cache_dir) / f"basis-{key}.npz"
    hit = _load(path, key, n, coo[3], coo) if path.exists() else None
    if hit is not None:
        return hit
    built = build_basis(pts, tris, handles, mask, method=method, reduced=reduced)
    basis = _as_stored(built, key, coo)
    try:
        _store(path, basis)
    except OSError as exc:
        warnings.warn(f"could not write the deformation cache {path}: {exc}", RuntimeWarning,
                      stacklevel=2)
    return basis


def load_cached(key: str, n: int, k: int, *, handles: Sequence[Handle] | None = None,
                cache_dir: str | os.PathLike[str] | None = None) -> DeformationBasis | None:
    """The cached basis stored under ``key`` (``DeformationBasis.key``) for n points and k
    handles, or None when it is missing, corrupt, of another shape, not finite or (given
    ``handles``) not a basis of those handles."""
    if not key or not all(c in "0123456789abcdef" for c in key):
        return None
    path = cache_directory(cache_dir) / f"basis-{key}.npz"
    coo = None if handles is None else _handle_arrays(handles, n)
    return _load(path, key, n, k, coo) if path.exists() else None
