"""What every command checks on a rig and its smile sets, read or about to be written.

``usdsmile validate`` reports these as findings (rules smile-finite, smile-rotation,
smile-magnitude, smile-complete, face-frame); the commands refuse with one line,
so that nothing they copy or measure can produce an asset that fails validate:
``usdio.read_rig`` checks what it reads (through ``usd/rigchecks.py``) and
``rigwrite.write_smile_set`` what it writes.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.errors import AssetError
from usdsmile.core.model import MODES, ROTATION_ORDERS
from usdsmile.core.tolerances import TOLERANCES, Tolerances


def _items(labels, mask) -> str:
    cells = [f"{labels[i] if i < len(labels) else i}.{'xyz'[a]}" for i, a in np.argwhere(mask)]
    return ", ".join(cells[:6]) + (" ..." if len(cells) > 6 else "")


def check_smile_set(s, *, file: str | None = None, prim: str | None = None,
                    keypoints=None, tol: Tolerances = TOLERANCES) -> None:
    """Raise :class:`AssetError` unless the :class:`~usdsmile.core.model.SmileSet` ``s`` is usable.

    ``keypoints``: the rig's key-point labels; the set must have exactly those.
    """
    def at(attr: str, hint: str | None = None) -> dict:
        return {"file": file, "prim": prim, "attribute": f"smileSet:{s.name}:{attr}", "hint": hint}

    name = f"smile set {s.name}"
    from usdsmile.core.params import UNITS_VERSIONS

    if s.units_version is not None and s.units_version not in UNITS_VERSIONS:
        raise AssetError(f"{name}: unit definitions version {s.units_version} is unknown to this usdsmile (it "
                         f"knows {', '.join(map(str, UNITS_VERSIONS))})", **at("unitsVersion"))
    if s.mode not in MODES:
        raise AssetError(f"{name}: mode {s.mode!r} is not one of {', '.join(MODES)}", **at("mode"))
    if s.rotation_order not in ROTATION_ORDERS:
        raise AssetError(f"{name}: rotationOrder {s.rotation_order!r} is not one of {', '.join(ROTATION_ORDERS)}",
                         **at("rotationOrder"))
    labels = tuple(s.labels)
    if len(set(labels)) != len(labels):
        twice = sorted({l for l in labels if labels.count(l) > 1})
        raise AssetError(f"{name}: key points {', '.join(twice)} are listed twice", **at("keyPoints"))
    if keypoints is not None:
        unknown = [l for l in labels if l not in keypoints]
        if unknown:
            raise AssetError(f"{name}: names key points the rig does not have: {', '.join(unknown)}",
                             **at("keyPoints"))
        lacks = [l for l in keypoints if l not in labels]
        if lacks:
            raise AssetError(f"{name}: lacks key points of the rig: {', '.join(lacks)}",
                             **at("keyPoints", "re-measure or re-transfer the set"))
    p = np.asarray(s.parameters, dtype=np.float64)
    if not np.isfinite(p).all():
        raise AssetError(f"{name}: parameters not finite at {_items(labels, ~np.isfinite(p))}", **at("parameters"))
    big = np.abs(p) > tol.max_parameter
    if big.any():
        raise AssetError(f"{name}: parameters beyond {tol.max_parameter:g} at {_items(labels, big)}",
                         **at("parameters", "a smile moves key points by a fraction of the face"))
    r = np.asarray(s.rotation, dtype=np.float64).reshape(-1)
    if len(r) != 3 or not np.isfinite(r).all():
        raise AssetError(f"{name}: rotation {tuple(r.tolist())} is not finite", **at("rotation"))
    if np.abs(r).max() > tol.max_rotation_deg:
        raise AssetError(f"{name}: head rotation {tuple(r.tolist())} degrees exceeds {tol.max_rotation_deg:g} "
                         "degrees", **at("rotation", "rotation is in degrees"))
    if s.smiling is not None and not np.isfinite(np.asarray(s.smiling, dtype=np.float64)).all():
        raise AssetError(f"{name}: smiling positions are not finite", **at("smilingPositions"))


def check_frame(frame, *, file: str | None = None, prim: str | None = None,
                tol: Tolerances = TOLERANCES) -> np.ndarray:
    """The rig's face frame as a (4, 4) array, or :class:`AssetError` if it is not a rigid transform."""
    from usdsmile.core.frame import orthonormality_error

    f = np.asarray(frame, dtype=np.float64)
    if f.shape != (4, 4) or not np.isfinite(f).all():
        raise AssetError("the face frame is not a finite 4x4 matrix", file=file, prim=prim, attribute="faceFrame")
    if orthonormality_error(f) > tol.orthonormal or np.linalg.det(f[:3, :3]) <= 0 or \
            np.abs(f[:3, 3]).max() > 0 or f[3, 3] != 1:
        raise AssetError("the face frame is not a rigid transform (rotation and translation)",
                         file=file, prim=prim, attribute="faceFrame", hint="re-fit it with usdsmile author")
    return f
