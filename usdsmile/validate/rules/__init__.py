"""The validation rules of ``usdsmile validate``: one class per check, with a stable name.

One module per category (file and schema, geometry, smile, stage); this package lists them
in report order (``RULES``) and selects them by name or category (``select_rules``).

A rule has a stable ``name`` (an interface: CI configurations select rules by
it), a ``category``, a default ``severity`` and a one-line ``description``.
Tolerances come from :mod:`usdsmile.core.tolerances`, relative to the face ("ES": the
eye separation unit of :func:`usdsmile.core.params.face_units`).
"""


from __future__ import annotations

from typing import Iterable

from usdsmile.validate.findings import CATEGORIES
from usdsmile.validate.rules.base import RigRule, Rule, SetRule
from usdsmile.validate.rules.file import (
    Composition,
    KeypointsComplete,
    KnownTypes,
    OriginPresent,
    Readable,
    RigPresent,
    SchemaRegistered,
    SchemaVersion,
)
from usdsmile.validate.rules.geometry import (
    BindingDrift,
    BindingIndices,
    FaceFrame,
    KeypointsFinite,
    MeshFinite,
    MirrorSymmetry,
    OriginAtEyeCorners,
)
from usdsmile.validate.rules.smile import (
    PaperDenominators,
    SmileComplete,
    SmileConsistent,
    SmileFinite,
    SmileMagnitude,
    SmileProvenance,
    SmileRotation,
    SmileTypeKnown,
)
from usdsmile.validate.rules.stage import BakeConsistent, DefaultPrim, StageMetadata
from usdsmile.validate.rules.attached import AttachmentFollows, AttachmentValid
from usdsmile.validate.rules.anatomy import JawPivot

__all__ = ["Rule", "RigRule", "SetRule", "RULES", "RULES_BY_NAME", "select_rules"]

#: Every rule, in report order. Names are an interface: never rename one.
RULES: tuple[type[Rule], ...] = (
    Readable, Composition,
    SchemaRegistered, KnownTypes, SchemaVersion, RigPresent, KeypointsComplete, OriginPresent,
    KeypointsFinite, OriginAtEyeCorners, FaceFrame, JawPivot, MirrorSymmetry, BindingIndices, BindingDrift,
    MeshFinite,
    SmileTypeKnown, SmileComplete, SmileFinite, PaperDenominators, SmileMagnitude, SmileRotation,
    SmileProvenance, SmileConsistent,
    StageMetadata, DefaultPrim, BakeConsistent,
    AttachmentValid, AttachmentFollows,
)
RULES_BY_NAME: dict[str, type[Rule]] = {r.name: r for r in RULES}


def select_rules(spec: Iterable[str] | None = None) -> tuple[type[Rule], ...]:
    """Rules named by ``spec``: rule names or categories, comma-separated; ``-name`` excludes.

    ``None`` or empty: every rule. Only exclusions: every rule but those. ``readable``
    always runs (a file that cannot be read cannot pass). Unknown names raise
    :class:`ValueError` listing the known ones.
    """
    items = [x.strip() for part in (spec or ()) for x in str(part).split(",") if x.strip()]
    include, exclude = [], []
    for item in items:
        neg = item.startswith("-")
        key = item[1:] if neg else item
        if key in RULES_BY_NAME:
            names = [key]
        elif key in CATEGORIES:
            names = [r.name for r in RULES if r.category == key]
        else:
            import difflib

            near = difflib.get_close_matches(key, list(RULES_BY_NAME) + list(CATEGORIES), n=3)
            raise ValueError(f"unknown rule {key!r}" + (f" (did you mean {', '.join(near)}?)" if near else
                                                        "; --list-rules lists them"))
        (exclude if neg else include).extend(names)
    chosen = set(include) if include else set(RULES_BY_NAME)
    chosen -= set(exclude)
    chosen.add(Readable.name)
    return tuple(r for r in RULES if r.name in chosen)
