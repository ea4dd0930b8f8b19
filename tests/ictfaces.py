"""ICT-FaceKit faces as rigged USD assets for tests: the sample's build with other identities.

    from ictfaces import ict_face, IDENTITIES, ict_data
    path = ict_face(tmp_path, "wide")            # neutral of that identity, rigged, with duchenne
    path = ict_face(tmp_path, {"identity003": 3}) # any identity weights (standard deviations)

Each identity is ICT's neutral plus several identity modes at +-3 standard deviations at once
(ICT's linear model); the asset is built by samples/build_ict.py (same prims, rig and
attachments as samples/ict_face.usda) and, with ``smile=True``, carries a ``duchenne`` set
measured from that identity's own AU6 + AU12 shape (the same expression deltas, as ICT adds
them to every identity). Data come from samples/source/ict/ only.
"""

from __future__ import annotations

import importlib.util
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
NPZ = ROOT / "samples" / "source" / "ict" / "ict_facekit.npz"

#: named identities: several modes at +-3 SD at once.
IDENTITIES = {
    "neutral": {},
    "wide": {"identity000": 3.0, "identity001": -3.0, "identity002": 3.0},
    "narrow": {"identity000": -3.0, "identity003": 3.0, "identity004": -3.0},
    "mixed": {"identity001": 3.0, "identity005": -3.0, "identity007": 3.0, "identity009": -3.0},
}


@lru_cache(maxsize=None)
def build_ict():
    """samples/build_ict.py as a module."""
    spec = importlib.util.spec_from_file_location("build_ict", ROOT / "samples" / "build_ict.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("build_ict", module)
    spec.loader.exec_module(module)
    return module


@lru_cache(maxsize=None)
def ict_data() -> dict:
    return build_ict().load(NPZ)


def identity_weights(identity) -> dict:
    return dict(IDENTITIES[identity]) if isinstance(identity, str) else dict(identity or {})


def ict_points(identity=None, expression=None) -> np.ndarray:
    """(26719, 3) points of an identity (a name of IDENTITIES or weights) with ``expression``
    weights ({name: w}) added."""
    return build_ict().face_points(ict_data(), identity_weights(identity), expression)


def ict_face(tmp_path, identity="neutral", *, smile: bool = True, name: str | None = None,
             blendshapes: bool = False) -> Path:
    """Write a rigged ICT face of ``identity`` to ``tmp_path`` and return its path; with
    ``blendshapes`` ICT's 53 expression shapes as UsdSkel BlendShapes, as on the sample."""
    b = build_ict()
    label = name or (identity if isinstance(identity, str) else "custom")
    path = Path(tmp_path) / f"ict_{label}.usda"
    weights = identity_weights(identity)
    smiling = ict_points(weights, {n: 1.0 for n in b.DUCHENNE}) if smile else None
    return b.write_asset(path, ict_data(), ict_points(weights), smile_points=smiling, blendshapes=blendshapes)


def skin_range() -> range:
    """The ICT point indices of the rig's skin mesh (its points, in order)."""
    return build_ict().parts(ict_data())[0]["points"]


def part_range(prim_name: str) -> range:
    """The ICT point indices of the mesh prim ``prim_name`` (its points, in order)."""
    for part in build_ict().parts(ict_data()):
        if part["name"] == prim_name:
            return part["points"]
    raise KeyError(prim_name)
