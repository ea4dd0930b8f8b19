"""The intermediate model between USD and the maths: key points, rigs, smile sets.

Read USD -> model -> compute -> write USD. Nothing here imports ``pxr``.
Positions are in the face frame: origin O at the midpoint of the inner eye
corners, +X the subject's left, +Y up, +Z out of the face, in mesh units.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence

import numpy as np

ORIGIN = "O"

#: The paper's 20 key points (Li et al., Table 2), in the paper's order.
PAPER_LABELS: tuple[str, ...] = (
    "LA", "LB", "LC", "RA", "RB", "RC",
    "LD", "LE", "LF", "LG", "RD", "RE", "RF", "RG",
    "LH", "RH",
    "LI", "RI", "J", "K",
)

#: What each key point is, for messages, docs and pictures.
MEANINGS: Mapping[str, str] = {
    "O": "origin: midpoint of the inner eye corners",
    "LA": "left eyebrow, inner", "LB": "left eyebrow, middle", "LC": "left eyebrow, outer",
    "RA": "right eyebrow, inner", "RB": "right eyebrow, middle", "RC": "right eyebrow, outer",
    "LD": "left eye, inner corner", "LE": "left upper eyelid, centre",
    "LF": "left eye, outer corner", "LG": "left lower eyelid, centre",
    "RD": "right eye, inner corner", "RE": "right upper eyelid, centre",
    "RF": "right eye, outer corner", "RG": "right lower eyelid, centre",
    "LH": "left pupil", "RH": "right pupil",
    "LI": "left lip corner", "RI": "right lip corner",
    "J": "upper lip, middle (inner edge)", "K": "lower lip, middle (inner edge)",
}

#: Facial regions (the paper's five items; head rotation is the fifth).
REGIONS: Mapping[str, tuple[str, ...]] = {
    "brows": ("LA", "LB", "LC", "RA", "RB", "RC"),
    "eyelids": ("LD", "LE", "LF", "LG", "RD", "RE", "RF", "RG"),
    "pupils": ("LH", "RH"),
    "lips": ("LI", "RI", "J", "K"),
}

#: Left/right mirror pairs.
MIRROR_PAIRS: tuple[tuple[str, str], ...] = tuple(
    (l, "R" + l[1:]) for l in PAPER_LABELS if l.startswith("L") and "R" + l[1:] in PAPER_LABELS
)

MODES = ("fapu", "paper")
DEFAULT_MODE = "fapu"
ROTATION_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
BINDINGS = ("none", "vertex", "barycentric", "weights", "eye")
METHODS = ("measured", "authored", "transferred")


def region_of(label: str) -> str | None:
    for region, labels in REGIONS.items():
        if label in labels:
            return region
    return None


def as_points(values, n: int | None = None, *, name: str = "points") -> np.ndarray:
    """Coerce to a finite-agnostic ``(n, 3) float64`` array, or raise :class:`InputError`
    (a ValueError) naming the shape."""
    from usdsmile.core.errors import InputError

    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} are not numbers") from None
    if arr.ndim != 2 or arr.shape[1] != 3 or (n is not None and arr.shape[0] != n):
        want = f"({n}, 3)" if n is not None else "(n, 3)"
        if arr.size == 0 and n in (None, 0):
            return arr.reshape(0, 3)
        raise InputError(f"{name} must have shape {want}, got {arr.shape}")
    return arr


@dataclass(frozen=True)
class Binding:
    """Where a key point lies on the mesh: ``sum(weights[i] * points[indices[i]])``."""

    kind: str = "none"
    vertex_indices: tuple[int, ...] = ()
    weights: tuple[float, ...] = ()
    face_index: int = -1
    eye: str | None = None

    @property
    def on_mesh(self) -> bool:
        return self.kind in ("vertex", "barycentric", "weights") and len(self.vertex_indices) > 0

    @classmethod
    def vertex(cls, index: int) -> "Binding":
        return cls("vertex", (int(index),), (1.0,))

    def position(self, points: np.ndarray) -> np.ndarray:
        """The bound position on ``points`` ((n, 3)), shape (3,)."""
        idx = np.asarray(self.vertex_indices, dtype=np.int64)
        w = np.asarray(self.weights, dtype=np.float64)
        return w @ points[idx]


@dataclass(frozen=True)
class KeyPoint:
    label: str
    neutral: np.ndarray  # (3,) in the face frame
    binding: Binding = field(default_factory=Binding)


@dataclass(frozen=True)
class Provenance:
    method: str = "authored"
    source: str = ""
    created: str = ""
    tool: str = ""
    notes: str = ""


@dataclass(frozen=True)
class SmileSet:
    """One smile parameter set (a SmileSetAPI instance)."""

    name: str
    labels: tuple[str, ...]
    parameters: np.ndarray  # (n, 3)
    mode: str = DEFAULT_MODE
    rotation: np.ndarray = field(default_factory=lambda: np.zeros(3))  # degrees
    rotation_order: str = "XYZ"
    paper_fallbacks: tuple[str, ...] = ()  # "J.x", ...
    smiling: np.ndarray | None = None  # (n, 3), face frame, rotation removed
    #: the version of the unit definitions the parameters use (params.UNITS_VERSION); None: the current one
    units_version: int | None = None
    provenance: Provenance = field(default_factory=Provenance)

    def with_(self, **changes) -> "SmileSet":
        return replace(self, **changes)


@dataclass(frozen=True)
class FaceRig:
    """A SmileRig read from (or to be written to) a face asset."""

    keypoints: Mapping[str, KeyPoint]  # includes O when known
    frame: np.ndarray = field(default_factory=lambda: np.eye(4))  # face -> mesh local, row vectors
    mesh: str | None = None  # prim path of the Mesh
    path: str | None = None  # prim path of the SmileRig
    profile: str = "paper"
    #: the built-in binding profile the key points were bound with ("mediapipe468"), or ""
    binding_profile: str = ""
    smiles: Mapping[str, SmileSet] = field(default_factory=dict)
    file: str | None = None  # the asset it was read from
    jaw_pivot: np.ndarray | None = None  # (3,) face frame: the jaw's hinge (authored), or None
    #: what a tolerant read found wrong (the errors a strict read raises first), in reading order
    problems: tuple = ()

    @property
    def labels(self) -> tuple[str, ...]:
        """Key-point labels other than O, in profile order."""
        order = [l for l in PAPER_LABELS if l in self.keypoints]
        order += [l for l in self.keypoints if l not in PAPER_LABELS and l != ORIGIN]
        return tuple(order)

    def neutral(self, labels: Sequence[str] | None = None) -> np.ndarray:
        """Neutral positions (n, 3) for ``labels`` (default: all but O)."""
        labels = self.labels if labels is None else labels
        return np.array([self.keypoints[l].neutral for l in labels], dtype=np.float64).reshape(-1, 3)

    def with_(self, **changes) -> "FaceRig":
        return replace(self, **changes)
