"""FACS recipes of the 32 smile types and the FACS -> ICT/ARKit shape table (pure, no pxr).

``usdsmile/data/smile_recipes.json`` (format ``usdsmile.smile_recipes``, versioned) holds, per
type of Li et al.'s Table 1, the action units with their intensities on the subject's left and
right, the head rotation, the reasoning and the references, and whether Table 1's adjectives
alone decide it (``table1_only``) or which parts of a literature-based recipe they decide
(``from_adjectives``). Its ``au_shapes`` is the ICT-FaceKit README's table of the expression
shapes closest to each action unit. :func:`shape_weights` turns a recipe into ICT/ARKit shape
weights; :func:`gaze` into the eyes' turn. See docs/library.md.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

from usdsmile.core.errors import InputError

FORMAT = "usdsmile.smile_recipes"
VERSIONS = (1,)
DATA = "smile_recipes.json"
WHERE = f"usdsmile/data/{DATA}"


@dataclass(frozen=True)
class Recipe:
    type_id: str
    aus: dict  # AU -> (left, right) intensities in [0, 1]
    head: tuple[float, float, float]  # (Rx, Ry, Rz) degrees, XYZ
    reasoning: str
    references: tuple[str, ...]
    table1_only: bool
    from_adjectives: tuple[str, ...]

    def to_json(self, doc: dict | None = None) -> dict:
        doc = doc or document()
        return {"type": self.type_id, "version": doc["version"],
                "aus": {au: {"left": l, "right": r} for au, (l, r) in self.aus.items()},
                "head": list(self.head), "reasoning": self.reasoning,
                "references": {k: doc["references"][k] for k in self.references},
                "table1_only": self.table1_only, "from_adjectives": list(self.from_adjectives),
                "shapes": shape_weights(self)}

    def describe(self) -> str:
        """``AU6 1 + AU12 L0.7/R0.4``: the action units, one-sided ones with both sides."""
        parts = []
        for au, (l, r) in self.aus.items():
            parts.append(f"{au} {l:g}" if l == r else f"{au} L{l:g}/R{r:g}")
        return " + ".join(parts)


@lru_cache(maxsize=1)
def document() -> dict:
    """The recipe file as read (checked: format, version, every AU known, intensities in [0, 1])."""
    doc = json.loads(resources.files("usdsmile.data").joinpath(DATA).read_text("utf-8"))
    if doc.get("format") != FORMAT or doc.get("version") not in VERSIONS:
        raise InputError(f"not a {FORMAT} document of version {', '.join(map(str, VERSIONS))}", file=WHERE)
    table = doc["au_shapes"]
    for type_id, r in doc["types"].items():
        for au, value in r["aus"].items():
            if au not in table:
                raise InputError(f"recipe {type_id}: unknown action unit {au}", file=WHERE)
            sides = (value, value) if isinstance(value, (int, float)) else (value["left"], value["right"])
            if not all(0.0 <= float(v) <= 1.0 for v in sides):
                raise InputError(f"recipe {type_id}: {au} intensity outside [0, 1]", file=WHERE)
            if "both" in table[au] and sides[0] != sides[1]:
                raise InputError(f"recipe {type_id}: {au} has one shape for both sides; give one intensity", file=WHERE)
        missing = [k for k in r["references"] if k not in doc["references"]]
        if missing:
            raise InputError(f"recipe {type_id}: unknown references {', '.join(missing)}", file=WHERE)
    return doc


def version() -> int:
    return int(document()["version"])


def au_shapes() -> dict:
    """AU -> {"name", "left"/"right" or "both": [shape names]} (the ICT README's FACS table)."""
    return document()["au_shapes"]


def has(type_id: str) -> bool:
    return type_id in document()["types"]


def get(type_id: str) -> Recipe:
    doc = document()
    if type_id not in doc["types"]:
        raise InputError(f"no recipe for smile type {type_id!r}", file=WHERE)
    r = doc["types"][type_id]
    aus = {}
    for au, value in r["aus"].items():
        aus[au] = (float(value), float(value)) if isinstance(value, (int, float)) \
            else (float(value["left"]), float(value["right"]))
    return Recipe(type_id, aus, tuple(float(a) for a in r["head"]), r["reasoning"], tuple(r["references"]),
                  bool(r["table1_only"]), tuple(r["from_adjectives"]))


def type_ids() -> tuple[str, ...]:
    return tuple(document()["types"])


def shape_weights(recipe: Recipe) -> dict[str, float]:
    """ICT/ARKit shape -> weight: each AU's shapes at its intensity (the left side's shapes at the
    left intensity, ...), summed where two AUs share a shape, clipped to 1; sorted by name."""
    table = au_shapes()
    out: dict[str, float] = {}
    for au, (left, right) in recipe.aus.items():
        entry = table[au]
        pairs = [(s, left) for s in entry.get("both", [])] + \
            [(s, left) for s in entry.get("left", [])] + [(s, right) for s in entry.get("right", [])]
        for shape, w in pairs:
            if w > 0.0:
                out[shape] = min(1.0, out.get(shape, 0.0) + w)
    return dict(sorted(out.items()))


def gaze(recipe: Recipe) -> tuple[float, float]:
    """(yaw, pitch) of both eyes in degrees from the gaze AUs (AU61/62 left/right, AU63/64 up/down)
    at the file's ``gaze_degrees`` per unit intensity: yaw > 0 towards the subject's left, pitch > 0 up.
    ICT's eyeLook shapes move only the lids; the eyeballs are turned by this."""
    deg = document()["gaze_degrees"]
    au = lambda k: max(recipe.aus.get(k, (0.0, 0.0)))  # noqa: E731
    yaw = au("AU61") * deg["AU61"] - au("AU62") * deg["AU62"]
    pitch = au("AU63") * deg["AU63"] - au("AU64") * deg["AU64"]
    return float(yaw), float(pitch)
