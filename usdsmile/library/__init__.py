"""The smile library: a measured parameter set for each of the 32 smile types.

Each set was measured (usdsmile's own measure path, :mod:`usdsmile.library.build`) on the
ICT-FaceKit neutral posed by the ICT/ARKit expression shapes that the type's FACS recipe names
(:mod:`usdsmile.core.recipes`), and ships as package data: ``usdsmile/data/smile_library.json``
(read here, no pxr) and the same sets as a USD layer, ``usdsmile/data/smile_library.usda`` (a
SmileRig with the ICT neutral key points and one SmileSetAPI instance per type).

:func:`rig` is the library as a :class:`~usdsmile.core.model.FaceRig` (key points unbound, the
ICT neutral in its face frame, cm), the source of ``usdsmile transfer --library``; the
parameters are ``fapu`` (unit-free), so they fit any face. ``python -m usdsmile.library
--check`` regenerates the sets and compares them exactly with the shipped ones. See
docs/library.md.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

import numpy as np

from usdsmile.core.errors import InputError
from usdsmile.core.model import Binding, FaceRig, KeyPoint, Provenance, SmileSet

FORMAT = "usdsmile.smile_library"
VERSION = 1
JSON_NAME = "smile_library.json"
USDA_NAME = "smile_library.usda"
#: where the library's sets say they come from, in transferred sets' provenance
LABEL = "usdsmile smile library"
RIG_PATH = "/SmileLibrary/SmileRig"


def data_path(name: str):
    return resources.files("usdsmile.data").joinpath(name)


@lru_cache(maxsize=1)
def document() -> dict:
    """The shipped library document (``smile_library.json``)."""
    try:
        doc = json.loads(data_path(JSON_NAME).read_text("utf-8"))
    except FileNotFoundError:
        raise InputError("the smile library is not installed", file=f"usdsmile/data/{JSON_NAME}",
                         hint="python -m usdsmile.library --write builds it") from None
    if doc.get("format") != FORMAT or doc.get("version") != VERSION:
        raise InputError(f"not a {FORMAT} document of version {VERSION}", file=f"usdsmile/data/{JSON_NAME}")
    return doc


def smile_set(entry: dict, doc: dict) -> SmileSet:
    """One library entry as a :class:`SmileSet` (provenance ``measured``)."""
    return SmileSet(
        name=entry["type"], labels=tuple(doc["labels"]),
        parameters=np.array(entry["parameters"], dtype=np.float64).reshape(-1, 3), mode=doc["mode"],
        rotation=np.array(entry["rotation"], dtype=np.float64), rotation_order=doc["rotation_order"],
        units_version=int(doc["units_version"]),
        provenance=Provenance("measured", entry["source"], doc["created"], doc["tool"], entry["notes"]))


def source_label() -> str:
    """How the library names itself as a smile's source: ``usdsmile smile library vN``."""
    return f"{LABEL} v{document()['version']}"


@lru_cache(maxsize=1)
def rig() -> FaceRig:
    """The library as a rig: the ICT neutral key points (unbound) and the 32 sets."""
    doc = document()
    kps = {l: KeyPoint(l, np.array(p, dtype=np.float64), Binding()) for l, p in zip(doc["labels"], doc["neutral"])}
    smiles = {e["type"]: smile_set(e, doc) for e in doc["sets"]}
    return FaceRig(keypoints=kps, frame=np.eye(4), path=RIG_PATH, smiles=smiles,
                   file=source_label())


def types() -> tuple[str, ...]:
    """The type ids the library has sets for, in Table 1's order."""
    return tuple(e["type"] for e in document()["sets"])


def has(type_id: str) -> bool:
    """Whether the library has a set for ``type_id`` (a missing or broken library raises)."""
    return type_id in rig().smiles


def entry(type_id: str) -> dict | None:
    for e in document()["sets"]:
        if e["type"] == type_id:
            return e
    return None


def resolve(name: str) -> str:
    """The library type ``name`` means (any spelling or adjective), or :class:`InputError`."""
    from usdsmile.core import catalogue

    type_id = catalogue.resolve(name)
    if not has(type_id):
        raise InputError(f"the smile library has no set {type_id!r} (from {name!r})",
                         hint="usdsmile catalogue lists the types that have library data")
    return type_id
