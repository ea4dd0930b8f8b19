"""The 32 smile types of Li et al.'s Table 1 and the resolution of smile names.

Every ``--smile`` of every command resolves its argument here:

* a type in any reasonable spelling: ``knowing``, ``Knowing smile``,
  ``knowing-smile``, ``KNOWING_SMILE``, its number ``17``;
* an adjective of Table 1: ``conspiratorial`` -> knowing;
* an adjective that Table 1 puts under several groups (``forced``, ``weak``,
  ``happy``, ``supercilious``...) is ambiguous: :class:`SmileNameError` listing
  the candidates; spelling the group out (``supercilious smile``) picks one;
* a studio's own type that an asset carries (``extra`` names) resolves to itself;
* anything else is unknown: :class:`SmileNameError` suggesting the nearest names.
"""

from __future__ import annotations

import difflib
import json
import re
import unicodedata
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Iterable

from usdsmile.core.errors import SmileNameError


@dataclass(frozen=True)
class SmileType:
    number: int
    id: str  # a USD identifier: the SmileSetAPI instance name
    name: str  # as printed in Table 1
    adjectives: tuple[str, ...]

    def to_json(self) -> dict:
        return {"number": self.number, "id": self.id, "name": self.name,
                "adjectives": list(self.adjectives)}


def normalise(text: str) -> str:
    """Fold case, accents, apostrophes and separators: ``"Naïve-Smile"`` -> ``"naive_smile"``."""
    text = unicodedata.normalize("NFKD", str(text)).encode("ascii", "ignore").decode()
    text = text.lower().replace("'", "").replace("\u2019", "")
    return re.sub(r"[^a-z0-9]+", "_", text).strip("_")


def _strip_smile(key: str) -> str:
    for suffix in ("_smile", "_smiles"):
        if key.endswith(suffix) and len(key) > len(suffix):
            return key[: -len(suffix)]
    return key


@lru_cache(maxsize=1)
def types() -> tuple[SmileType, ...]:
    """All 32 types, in Table 1's order."""
    doc = json.loads(resources.files("usdsmile.data").joinpath("catalogue.json").read_text("utf-8"))
    return tuple(SmileType(t["number"], t["id"], t["name"], tuple(t["adjectives"])) for t in doc["types"])


@lru_cache(maxsize=1)
def _indexes():
    by_type: dict[str, str] = {}  # explicit type spellings -> id (unambiguous)
    by_adjective: dict[str, set[str]] = {}
    for t in types():
        for key in {t.id, normalise(t.name), _strip_smile(normalise(t.name)), str(t.number),
                    f"{t.number:02d}"}:
            by_type[key] = t.id
        for adj in t.adjectives:
            by_adjective.setdefault(normalise(adj), set()).add(t.id)
    return by_type, by_adjective


def get(type_id: str) -> SmileType:
    for t in types():
        if t.id == type_id:
            return t
    raise SmileNameError(f"unknown smile type id {type_id!r}")


def is_known(type_id: str) -> bool:
    """True if ``type_id`` is one of the 32 type ids (what ``usdsmile catalogue`` prints)."""
    return type_id in _ids()


@lru_cache(maxsize=1)
def _ids() -> frozenset[str]:
    return frozenset(t.id for t in types())


def resolve(name: str, extra: Iterable[str] = ()) -> str:
    """The type id (or custom set name from ``extra``) that ``name`` means."""
    extra = tuple(extra)
    raw = str(name).strip()
    key = normalise(raw)
    if not key:
        raise SmileNameError("empty smile name")
    if raw in extra:
        return raw
    by_type, by_adjective = _indexes()
    said_smile = key != _strip_smile(key)
    bare = _strip_smile(key)
    adjective_groups = by_adjective.get(bare, set()) | by_adjective.get(key, set())
    # "supercilious smile", "knowing-smile", "17": the type itself. A type's id (what
    # `usdsmile catalogue` prints, what sets are named) always means that type, even where
    # Table 1 also lists the word as another group's adjective ("forced" under bitter).
    if said_smile and bare in by_type:
        return by_type[bare]
    if is_known(key):
        return key
    if len(adjective_groups) > 1:
        cands = tuple(sorted(adjective_groups, key=lambda i: get(i).number))
        raise SmileNameError(
            f"smile name {raw!r} is ambiguous: Table 1 lists it under {', '.join(cands)}",
            candidates=cands, hint="name the group, e.g. " + repr(get(cands[0]).name),
        )
    if key in by_type:
        return by_type[key]
    if bare in by_type:
        return by_type[bare]
    if len(adjective_groups) == 1:
        return next(iter(adjective_groups))
    for e in extra:
        if normalise(e) == key:
            return e
    vocabulary = sorted({t.id for t in types()} | set(by_adjective) | {normalise(e) for e in extra})
    near = difflib.get_close_matches(bare, vocabulary, n=4, cutoff=0.6)
    suggestions = []
    for n in near:
        ids = sorted(by_adjective.get(n, ())) or ([n] if n in by_type else [])
        suggestions.append(n if n in by_type or not ids else f"{n} ({'/'.join(ids)})")
    raise SmileNameError(
        f"unknown smile name {raw!r}",
        candidates=tuple(near),
        hint=("did you mean " + ", ".join(suggestions) + "?") if suggestions
        else "usdsmile catalogue lists the 32 types",
    )


def find(name: str, extra: Iterable[str] = ()) -> SmileType | None:
    """The catalogue type for ``name``, or None for a custom name from ``extra``."""
    rid = resolve(name, extra)
    return get(rid) if is_known(rid) else None


def select(name: str, available: Iterable[str], *, file: str | None = None,
           prim: str | None = None) -> str:
    """Resolve ``name`` among the smile sets an asset has; say which it has if not there."""
    from usdsmile.core.errors import AssetError

    available = sorted(available)
    have = ", ".join(a if a.isprintable() else repr(a) for a in available) if available else "none"
    try:
        chosen = resolve(name, extra=available)
    except SmileNameError as exc:
        raise SmileNameError(f"{exc.message}; the asset has: {have}", candidates=exc.candidates,
                             file=file, prim=prim, hint=exc.hint) from None
    if chosen not in available:
        raise AssetError(f"no smile set {chosen!r} (from {name!r}); the asset has: {have}",
                         file=file, prim=prim,
                         hint="--library takes it from the smile library" if is_known(chosen) else None)
    return chosen
