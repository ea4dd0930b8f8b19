"""Smile parameters: key-point displacements made proportional to the face.

Two modes, both pure numpy and both exactly equivariant under per-axis scaling
of a face about O (so one smile fits "both Shrek and the princess"):

``paper``
    Li et al.'s ratio per axis, ``p = (Xi - X0) / X0`` with coordinates in the
    face frame (O at the origin). It is undefined where a neutral coordinate is
    zero (J and K lie on x = 0) and amplifies noise where it is nearly so
    (LD.y = -0.04 in Table 4). A component whose ``|X0|`` is below
    ``Tolerances.paper_near_zero`` times the ``fapu`` unit of its axis is
    measured as in ``fapu`` mode instead, and the set records it in
    ``paperFallbacks`` (``"J.x"``); ``on_near_zero="error"`` raises instead.

``fapu`` (default)
    Each displacement divided by a facial distance unit measured on the
    neutral face along the same axis, in the spirit of MPEG-4's facial
    animation parameter units. A unit measured along one axis scales exactly
    with that axis, which a Euclidean distance would not: so each unit is a
    coordinate difference, and each region uses the distance that its motion
    is naturally a fraction of.

    ======  ==========================================  =====================
    unit    definition (face frame, neutral face)       used for
    ======  ==========================================  =====================
    ES      x between the eye centres, eye centre =     brows, eyelids,
            midpoint of inner and outer corner          pupils (x)
            ``((LD+LF)/2 - (RD+RF)/2).x``
    MW      mouth width ``LI.x - RI.x``                 lips (x)
    IRISD   eyelid opening, mean of ``(LE-LG).y`` and   eyelids, pupils (y)
            ``(RE-RG).y``
    EMS     eye-mouth separation ``O.y - mean(LI, RI,   brows, lips (y)
            J, K).y`` (MPEG-4's ENS0 and MNS0 need a
            nose, which the paper's key points lack)
    FD      face depth ``mean(J, K).z - mean(LF,        every key point (z)
            RF).z``: lips in front of the outer eye
            corners
    ======  ==========================================  =====================

    Key points outside the paper's set (a studio's custom profile) use the
    extent of all key points along the axis. Every unit must be positive: a
    face with coincident key points, closed eyes or lips behind the eyes is
    degenerate and raises :class:`DegenerateFaceError`.

Measured poses may carry a head rotation: :func:`measure` removes it first
(``posed=True``) and the set keeps it as its rotation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from usdsmile.core.errors import DegenerateFaceError, KeyPointError, UsageError
from usdsmile.core.model import MODES, as_points, region_of
from usdsmile.core.rotation import unpose
from usdsmile.core.tolerances import TOLERANCES, Tolerances

AXES = "xyz"

#: The version of the unit definitions below (UNIT_DEFINITIONS, and which unit each region's axes
#: use): every smile set records it (SmileSetAPI_1's ``unitsVersion``), so stored ``fapu``
#: parameters never change meaning silently. Changing a definition means a new version here,
#: in UNITS_VERSIONS, and in docs/schema-versions.md.
UNITS_VERSION = 1
#: the unit-definition versions this usdsmile reads (a set that records another is refused)
UNITS_VERSIONS = (1,)
#: what a version-0 smile set (SmileSetAPI, which recorded none) was measured with
UNITS_VERSION_V0 = 1

UNIT_DEFINITIONS = {
    "ES": "x distance between the eye centres ((LD+LF)/2 - (RD+RF)/2)",
    "MW": "mouth width LI.x - RI.x",
    "IRISD": "eyelid opening, mean of (LE-LG).y and (RE-RG).y",
    "EMS": "eye-mouth separation O.y - mean(LI, RI, J, K).y",
    "FD": "face depth mean(J, K).z - mean(LF, RF).z",
    "EXTX": "extent of the key points along x",
    "EXTY": "extent of the key points along y",
    "EXTZ": "extent of the key points along z",
}

_REGION_UNITS = {
    "brows": ("ES", "EMS", "FD"),
    "eyelids": ("ES", "IRISD", "FD"),
    "pupils": ("ES", "IRISD", "FD"),
    "lips": ("MW", "EMS", "FD"),
    None: ("EXTX", "EXTY", "EXTZ"),
}

_UNIT_NEEDS = {
    "ES": ("LD", "LF", "RD", "RF"), "MW": ("LI", "RI"), "IRISD": ("LE", "LG", "RE", "RG"),
    "EMS": ("LI", "RI", "J", "K"), "FD": ("J", "K", "LF", "RF"),
}


def _index(labels: Sequence[str]) -> dict[str, int]:
    idx: dict[str, int] = {}
    for i, label in enumerate(labels):
        if label in idx:
            raise KeyPointError(f"key point {label} is given twice")
        idx[label] = i
    return idx


def face_units(labels: Sequence[str], neutral, tol: Tolerances = TOLERANCES) -> dict[str, float]:
    """The facial distance units of a neutral face (face frame, O at the origin).

    labels : n key-point labels; neutral : (n, 3) float64.
    Returns every unit of :data:`UNIT_DEFINITIONS` that the labels allow.
    """
    p = as_points(neutral, len(labels), name="neutral key points")
    if not np.all(np.isfinite(p)):
        bad = [labels[i] for i in np.nonzero(~np.isfinite(p).all(axis=1))[0]]
        raise KeyPointError(f"neutral key points are not finite: {', '.join(bad)}")
    i = _index(labels)
    g = lambda l: p[i[l]]  # noqa: E731
    units: dict[str, float] = {}
    extent = np.ptp(p, axis=0) if len(p) else np.zeros(3)
    have = lambda u: all(l in i for l in _UNIT_NEEDS[u])  # noqa: E731
    if have("ES"):
        units["ES"] = float(((g("LD") + g("LF")) / 2 - (g("RD") + g("RF")) / 2)[0])
    if have("MW"):
        units["MW"] = float(g("LI")[0] - g("RI")[0])
    if have("IRISD"):
        units["IRISD"] = float(((g("LE") - g("LG"))[1] + (g("RE") - g("RG"))[1]) / 2)
    if have("EMS"):
        units["EMS"] = float(-np.mean([g(l)[1] for l in ("LI", "RI", "J", "K")]))
    if have("FD"):
        units["FD"] = float((g("J")[2] + g("K")[2]) / 2 - (g("LF")[2] + g("RF")[2]) / 2)
    units.update(EXTX=float(extent[0]), EXTY=float(extent[1]), EXTZ=float(extent[2]))
    scale = float(extent.max()) if len(p) else 0.0
    for name, value in units.items():
        if not np.isfinite(value) or value <= tol.degenerate_unit * scale or scale == 0.0:
            needs = ", ".join(_UNIT_NEEDS.get(name, ("all key points",)))
            raise DegenerateFaceError(
                f"degenerate face: unit {name} ({UNIT_DEFINITIONS[name]}) is {value:.6g}, "
                f"it must be positive (check {needs})"
            )
    return units


def unit_table(labels: Sequence[str], neutral, tol: Tolerances = TOLERANCES) -> np.ndarray:
    """Per key point and axis, the unit its displacement is divided by: (n, 3) float64."""
    units = face_units(labels, neutral, tol)
    rows = []
    for label in labels:
        names = _REGION_UNITS[region_of(label)]
        rows.append([units.get(n, units[f"EXT{AXES[a].upper()}"]) for a, n in enumerate(names)])
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


def face_size(units: dict[str, float] | None, neutral=None) -> float:
    """The scale of every tolerance: the eye separation ES when the face has one, else the
    larger of the key points' X and Y extents, else (no usable units) the largest extent of
    the finite ``neutral`` points, else 1."""
    if units:
        if units.get("ES", 0.0) > 0:
            return float(units["ES"])
        ext = max(units.get("EXTX", 0.0), units.get("EXTY", 0.0))
        if ext > 0:
            return float(ext)
    if neutral is not None:
        pts = np.asarray(neutral, dtype=np.float64).reshape(-1, 3)
        pts = pts[np.isfinite(pts).all(axis=1)]
        extent = float(np.ptp(pts, axis=0).max()) if len(pts) > 1 else 0.0
        if extent > 0:
            return extent
    return 1.0


def unit_names(labels: Sequence[str]) -> list[tuple[str, str, str]]:
    """The unit names :func:`unit_table` uses for each label (for reports)."""
    return [_REGION_UNITS[region_of(l)] for l in labels]


@dataclass(frozen=True)
class Measurement:
    parameters: np.ndarray  # (n, 3)
    paper_fallbacks: tuple[str, ...] = ()


def _near_zero(labels, neutral, units, tol: Tolerances) -> np.ndarray:
    return np.abs(neutral) < tol.paper_near_zero * units


def measure(labels: Sequence[str], neutral, smiling, *, mode: str = "fapu",
            rotation=None, rotation_order: str = "XYZ", posed: bool = False,
            on_near_zero: str = "fallback", tol: Tolerances = TOLERANCES) -> Measurement:
    """Smile parameters from a neutral and a smiling pose.

    labels : n labels; neutral, smiling : (n, 3) float64 in the face frame.
    posed : the smiling pose still carries the head ``rotation`` (degrees,
        ``rotation_order``); it is removed before measuring.
    on_near_zero : paper mode only: ``"fallback"`` (recorded) or ``"error"``.
    """
    if mode not in MODES:
        raise UsageError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    n = len(labels)
    neutral = as_points(neutral, n, name="neutral key points")
    smiling = as_points(smiling, n, name="smiling key points")
    if not np.all(np.isfinite(smiling)):
        bad = [labels[i] for i in np.nonzero(~np.isfinite(smiling).all(axis=1))[0]]
        raise KeyPointError(f"smiling key points are not finite: {', '.join(bad)}")
    if posed:
        if rotation is None:
            raise UsageError("a posed smiling face needs its head rotation")
        smiling = unpose(smiling, rotation, rotation_order)
    units = unit_table(labels, neutral, tol)
    delta = smiling - neutral
    if mode == "fapu":
        return Measurement(delta / units)
    near = _near_zero(labels, neutral, units, tol)
    if near.any() and on_near_zero == "error":
        i, a = map(int, np.argwhere(near)[0])
        raise KeyPointError(
            f"paper mode: neutral {labels[i]}.{AXES[a]} = {neutral[i, a]:.6g} is within "
            f"{tol.paper_near_zero:g} x {units[i, a]:.6g} of zero: (Xi-X0)/X0 is undefined there",
            hint="use --mode fapu, or allow the recorded fallback",
        )
    safe = np.where(near, units, neutral)
    fallbacks = tuple(f"{labels[i]}.{AXES[a]}" for i, a in np.argwhere(near))
    return Measurement(delta / safe, fallbacks)


def near_zero(labels: Sequence[str], neutral, tol: Tolerances = TOLERANCES) -> np.ndarray:
    """(n, 3) bool: the components paper mode cannot divide by on this neutral face
    (``|X0| < paper_near_zero`` x the axis's ``fapu`` unit)."""
    neutral = as_points(neutral, len(labels), name="neutral key points")
    return _near_zero(labels, neutral, unit_table(labels, neutral, tol), tol)


def with_target_fallbacks(labels: Sequence[str], source_neutral, parameters, paper_fallbacks: Sequence[str],
                          target_neutral, tol: Tolerances = TOLERANCES) -> tuple[np.ndarray, tuple[str, ...]]:
    """A paper-mode set made safe for a target face: ``(parameters, paper_fallbacks)``.

    A component whose neutral coordinate is near zero on the *target* (LD.z, RD.y on a rig
    whose O is exactly the inner corners' midpoint) would keep ``X0 * (1 + p) = 0`` there and
    lose its motion.  Each such component that is not yet a fallback is re-expressed as one:
    the source's displacement ``p * X0_src`` over the source's ``fapu`` unit of that axis, so
    it moves on the target as it does in ``fapu`` mode.  Other components are unchanged.
    labels : n; source_neutral, parameters, target_neutral : (n, 3).
    """
    n = len(labels)
    src = as_points(source_neutral, n, name="source neutral key points")
    out = as_points(parameters, n, name="smile parameters").copy()
    near = near_zero(labels, target_neutral, tol)
    have = set(paper_fallbacks)
    units = unit_table(labels, src, tol)
    added = []
    for i, a in np.argwhere(near):
        item = f"{labels[i]}.{AXES[a]}"
        if item not in have:
            out[i, a] = out[i, a] * src[i, a] / units[i, a]
            added.append(item)
    if not added:
        return out, tuple(paper_fallbacks)
    keep = set(have) | set(added)
    order = tuple(f"{l}.{x}" for l in labels for x in AXES if f"{l}.{x}" in keep)
    return out, order + tuple(f for f in paper_fallbacks if f not in order)


def apply(labels: Sequence[str], neutral, parameters, *, mode: str = "fapu",
          paper_fallbacks: Sequence[str] = (), tol: Tolerances = TOLERANCES) -> np.ndarray:
    """The smiling key points (n, 3), head rotation not applied, of ``neutral`` under ``parameters``."""
    n = len(labels)
    neutral = as_points(neutral, n, name="neutral key points")
    return apply_units(labels, neutral, parameters, unit_table(labels, neutral, tol), mode=mode,
                       paper_fallbacks=paper_fallbacks)


def apply_units(labels: Sequence[str], neutral, parameters, units, *, mode: str = "fapu",
                paper_fallbacks: Sequence[str] = ()) -> np.ndarray:
    """:func:`apply` with the face's units already measured (``units`` as :func:`unit_table` gives).

    labels : n; neutral, parameters, units : (n, 3) float64 each.
    """
    if mode not in MODES:
        raise UsageError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    n = len(labels)
    neutral = as_points(neutral, n, name="neutral key points")
    parameters = as_points(parameters, n, name="smile parameters")
    units = as_points(units, n, name="facial units")
    if not np.all(np.isfinite(parameters)):
        bad = [labels[i] for i in np.nonzero(~np.isfinite(parameters).all(axis=1))[0]]
        raise KeyPointError(f"smile parameters are not finite: {', '.join(bad)}")
    if mode == "fapu":
        return neutral + parameters * units
    fallback = np.zeros((n, 3), dtype=bool)
    idx = {l: i for i, l in enumerate(labels)}
    for item in paper_fallbacks:
        label, _, axis = str(item).rpartition(".")
        if label not in idx or axis not in AXES:
            raise KeyPointError(f"paper fallback {item!r} names no key point axis")
        fallback[idx[label], AXES.index(axis)] = True
    return np.where(fallback, neutral + parameters * units, neutral * (1.0 + parameters))


def align(source_labels: Sequence[str], target_labels: Sequence[str], *, common: bool = False) -> tuple[str, ...]:
    """The labels a transfer uses: all of the source's, or with ``common`` those both have."""
    missing = [l for l in source_labels if l not in target_labels]
    extra = [l for l in target_labels if l not in source_labels]
    if (missing or extra) and not common:
        parts = []
        if missing:
            parts.append("target lacks " + ", ".join(missing))
        if extra:
            parts.append("source lacks " + ", ".join(extra))
        raise KeyPointError("key-point profiles differ: " + "; ".join(parts),
                            hint="--common transfers the key points both have")
    return tuple(l for l in source_labels if l in target_labels)
