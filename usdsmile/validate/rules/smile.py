"""Rules of category ``smile``: each smile parameter set is known, complete, finite, plausible and recorded.
"""

from __future__ import annotations

import datetime as _dt
from typing import Iterator

import numpy as np

from usdsmile.core import catalogue
from usdsmile.core.errors import SmileNameError
from usdsmile.core.model import METHODS, MODES, ROTATION_ORDERS, SmileSet
from usdsmile.usd.tokens import SET_API, SET_PREFIX
from usdsmile.usd.tokens import Set as S
from usdsmile.validate.asset import Asset, RigFacts, _f
from usdsmile.validate.findings import Finding
from usdsmile.validate.rules.base import SetRule

# ---- smile parameter sets


def _near_type(name: str) -> str | None:
    """The catalogue type a set name was probably meant to be, or None for a studio's own type.

    A spelling or adjective of a type (``Knowing smile``, ``conspiratorial``) means that type;
    a name within a typo of a type id (``knowng``) was probably meant as it. Any other name
    (``duchenne``, ``paper_table4``) is a custom type, which the schema allows.
    """
    import difflib

    try:
        return catalogue.resolve(name)
    except SmileNameError:
        near = difflib.get_close_matches(name.lower(), sorted(catalogue._ids()), n=1, cutoff=0.8)
        return near[0] if near else None


class SmileTypeKnown(SetRule, name="smile-type-known",
                     category="smile",
                     severity="warning",
                     description="each smile set is named by a Table 1 type id or is a custom type; "
                                 "names that mean a type or are a typo of one warn"):
    def check_set(self, asset: Asset, rig: RigFacts, s: SmileSet) -> Iterator[Finding]:
        if catalogue.is_known(s.name):
            return
        meant = _near_type(s.name)
        if meant is None:
            return  # a studio's own type (measure --custom): allowed
        yield self.finding(asset, f"smile set {s.name!r} is not a Table 1 type id; it looks like {meant!r}",
                           prim=rig.path, attribute=f"{SET_PREFIX}:{s.name}",
                           hint=f"name the set {meant} (usdsmile catalogue lists the ids), or keep it as a "
                                "custom type")


class SmileComplete(SetRule, name="smile-complete",
                    category="smile",
                    description="each smile set has exactly one parameter row for every key point of the rig, and a valid mode"):
    def check(self, asset: Asset) -> Iterator[Finding]:
        yield from super().check(asset)
        for rig in asset.rigs:  # attributes of a set whose API schema is not applied
            applied = {s.name for s in rig.sets}
            orphans = set()
            for name in rig.prim.GetAuthoredPropertyNames():
                parts = str(name).split(":")
                if len(parts) >= 3 and parts[0] == "smileSet" and parts[1] not in applied:
                    orphans.add(parts[1])
            for name in sorted(orphans):
                yield self.finding(asset, f"smileSet:{name}:* attributes are authored but {SET_API}:{name} is "
                                          "not applied", prim=rig.path,
                                   hint=f'add "{SET_API}:{name}" to the prim\'s apiSchemas, or remove them')

    def check_set(self, asset: Asset, rig: RigFacts, s: SmileSet) -> Iterator[Finding]:
        p = rig.path
        for attr in (S.PARAMETERS, S.SMILING):
            for problem in rig.problems(rig.set_attr(s, attr)):
                if problem.message == "not numeric":
                    yield self.finding(asset, f"set {s.name}: {attr} is not numeric", prim=p,
                                       attribute=rig.set_attr(s, attr))
        if s.mode not in MODES:
            yield self.finding(asset, f"mode {s.mode!r} is not one of {', '.join(MODES)}", prim=p,
                               attribute=rig.set_attr(s, S.MODE))
        if not s.labels:
            yield self.finding(asset, f"set {s.name} lists no keyPoints", prim=p, attribute=rig.set_attr(s, S.KEY_POINTS))
            return
        seen, dup = set(), []
        for l in s.labels:
            (dup if l in seen else seen).append(l) if l in seen else seen.add(l)
        if dup:
            yield self.finding(asset, f"set {s.name} lists {', '.join(sorted(set(dup)))} more than once",
                               prim=p, attribute=rig.set_attr(s, S.KEY_POINTS))
        foreign = [l for l in s.labels if l not in rig.keypoints]
        if foreign:
            yield self.finding(asset, f"set {s.name} has parameters for {', '.join(foreign)}, which the rig lacks",
                               prim=p, attribute=rig.set_attr(s, S.KEY_POINTS))
        missing = [l for l in rig.labels if l not in seen]
        if missing:
            yield self.finding(asset, f"set {s.name} has no parameters for {', '.join(missing)}", prim=p,
                               attribute=rig.set_attr(s, S.KEY_POINTS),
                               hint="re-measure or re-transfer the set onto this rig")
        if len(s.parameters) != len(s.labels):
            yield self.finding(asset, f"set {s.name} has {len(s.parameters)} parameter rows for "
                                      f"{len(s.labels)} keyPoints", prim=p, attribute=rig.set_attr(s, S.PARAMETERS))
        if s.smiling is not None and len(s.smiling) != len(s.labels):
            yield self.finding(asset, f"set {s.name} has {len(s.smiling)} smilingPositions for "
                                      f"{len(s.labels)} keyPoints", prim=p, attribute=rig.set_attr(s, S.SMILING))


class SmileFinite(SetRule, name="smile-finite",
                  category="smile",
                  description="parameters, rotation and smiling positions are finite"):
    def check_set(self, asset: Asset, rig: RigFacts, s: SmileSet) -> Iterator[Finding]:
        for attr, arr in ((S.PARAMETERS, s.parameters), (S.SMILING, s.smiling)):
            if arr is None or np.isfinite(arr).all():
                continue
            bad = [f"{s.labels[i] if i < len(s.labels) else i}.{'xyz'[a]}" for i, a in np.argwhere(~np.isfinite(arr))]
            yield self.finding(asset, f"set {s.name}: {attr} not finite at {', '.join(bad[:6])}",
                               prim=rig.path, attribute=rig.set_attr(s, attr))
        if not np.isfinite(s.rotation).all():
            yield self.finding(asset, f"set {s.name}: rotation {tuple(s.rotation.tolist())} is not finite",
                               prim=rig.path, attribute=rig.set_attr(s, S.ROTATION))


class PaperDenominators(SetRule, name="paper-denominators",
                        category="smile",
                        description=("paper-mode sets never divide by a neutral coordinate near zero: such components are listed "
                                     "in paperFallbacks")):
    def check_set(self, asset: Asset, rig: RigFacts, s: SmileSet) -> Iterator[Finding]:
        if s.mode != "paper":
            return
        pos = {l: i for i, l in enumerate(rig.labels)}
        fallbacks = set()
        for item in s.paper_fallbacks:
            label, _, axis = item.rpartition(".")
            if label not in pos or axis not in "xyz" or len(axis) != 1:
                yield self.finding(asset, f"set {s.name}: paper fallback {item!r} names no key-point axis",
                                   prim=rig.path, attribute=rig.set_attr(s, S.PAPER_FALLBACKS))
            else:
                fallbacks.add(item)
        units = rig.unit_rows
        if units is None or not rig.finite:
            return
        rows = [pos[l] for l in s.labels if l in pos]
        labels = [l for l in s.labels if l in pos]
        x0 = rig.neutral[rows]
        mask = np.abs(x0) < rig.tol.paper_near_zero * units[rows]
        near = [f"{labels[i]}.{'xyz'[a]} = {_f(x0[i, a])}" for i, a in np.argwhere(mask)
                if f"{labels[i]}.{'xyz'[a]}" not in fallbacks]
        if near:
            yield self.finding(asset, f"set {s.name} (mode 'paper') divides by neutral coordinates within "
                                      f"{rig.tol.paper_near_zero:g} face units of zero: {', '.join(near)}; "
                                      "(Xi - X0) / X0 is undefined or amplifies noise there",
                               prim=rig.path, attribute=rig.set_attr(s, S.PAPER_FALLBACKS),
                               hint="re-measure (usdsmile measure records fallbacks), or use mode 'fapu'")


class SmileMagnitude(SetRule, name="smile-magnitude",
                     category="smile",
                     severity="warning",
                     description="no parameter is implausibly large (the paper's printed LD.y = 5.64 is one)"):
    def check_set(self, asset: Asset, rig: RigFacts, s: SmileSet) -> Iterator[Finding]:
        p = s.parameters
        limit = rig.tol.implausible_parameter
        with np.errstate(invalid="ignore"):
            big = np.argwhere(np.abs(p) > limit)
        if len(big):
            items = [f"{s.labels[i] if i < len(s.labels) else i}.{'xyz'[a]} = {_f(p[i, a])}" for i, a in big]
            with np.errstate(invalid="ignore"):
                absurd = bool((np.abs(p) > rig.tol.max_parameter).any())
            yield self.finding(asset, f"set {s.name}: implausibly large parameters (|p| > "
                                      f"{rig.tol.max_parameter if absurd else limit:g}): "
                                      f"{', '.join(items[:6])}", prim=rig.path, attribute=rig.set_attr(s, S.PARAMETERS),
                               hint="a misprint or a unit slip? a smile moves key points by a fraction of "
                                    "the face", severity="error" if absurd else None)


class SmileRotation(SetRule, name="smile-rotation",
                    category="smile",
                    description="the head rotation is within a plausible range and its order is valid"):
    def check_set(self, asset: Asset, rig: RigFacts, s: SmileSet) -> Iterator[Finding]:
        limit = rig.tol.max_rotation_deg
        if len(s.rotation) != 3:
            yield self.finding(asset, f"set {s.name}: rotation has {len(s.rotation)} components",
                               prim=rig.path, attribute=rig.set_attr(s, S.ROTATION))
        elif np.isfinite(s.rotation).all() and np.abs(s.rotation).max() > limit:
            yield self.finding(asset, f"set {s.name}: head rotation {tuple(s.rotation.tolist())} degrees exceeds "
                                      f"{limit:g} degrees", prim=rig.path, attribute=rig.set_attr(s, S.ROTATION),
                               hint="rotation is in degrees (radians stored as degrees look tiny, not huge)")
        if s.rotation_order not in ROTATION_ORDERS:
            yield self.finding(asset, f"set {s.name}: rotationOrder {s.rotation_order!r} is not one of "
                                      f"{', '.join(ROTATION_ORDERS)}", prim=rig.path,
                               attribute=rig.set_attr(s, S.ROTATION_ORDER))


def _iso8601(text: str) -> bool:
    try:
        _dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
        return True
    except ValueError:
        return False


class SmileProvenance(SetRule, name="smile-provenance",
                      category="smile",
                      description="each set says how it was made: provenance method, tool, ISO 8601 creation time (and source)"):
    def check_set(self, asset: Asset, rig: RigFacts, s: SmileSet) -> Iterator[Finding]:
        prov = s.provenance
        stored = {"method": prov.method, "tool": prov.tool, "created": prov.created}
        missing = [n for n in stored if not stored[n].strip()
                   or not rig.prim.GetAttribute(rig.set_attr(s, f"provenance:{n}")).HasAuthoredValue()]
        if prov.method in ("measured", "transferred") and not prov.source.strip():
            missing.append("source")
        if missing:
            yield self.finding(asset, f"set {s.name}: provenance incomplete, missing "
                                      f"{', '.join('provenance:' + m for m in missing)}", prim=rig.path,
                               attribute=rig.set_attr(s, f"provenance:{missing[0]}"),
                               hint="sets written by usdsmile measure/transfer carry it; authored by hand, "
                                    "fill in tool, created and source")
        if prov.method not in METHODS:
            yield self.finding(asset, f"set {s.name}: provenance:method {prov.method!r} is not one of "
                                      f"{', '.join(METHODS)}", prim=rig.path, attribute=rig.set_attr(s, S.METHOD))
        if prov.created and not _iso8601(prov.created):
            yield self.finding(asset, f"set {s.name}: provenance:created {prov.created!r} is not an ISO 8601 time",
                               prim=rig.path, attribute=rig.set_attr(s, S.CREATED))


class SmileConsistent(SetRule, name="smile-consistent",
                      category="smile",
                      description="stored smilingPositions equal the parameters applied to the rig's neutral face"):
    def check_set(self, asset: Asset, rig: RigFacts, s: SmileSet) -> Iterator[Finding]:
        if s.smiling is None or not np.isfinite(s.smiling).all():
            return
        expected = rig.expected_smiling(s)
        if expected is None:
            return
        size, tol = rig.size, rig.tol.consistency
        with np.errstate(over="ignore", invalid="ignore"):
            dist = np.linalg.norm(expected - s.smiling, axis=1)
        if not np.isfinite(dist).all():
            return  # parameters beyond float range: smile-magnitude reports them
        bad = np.nonzero(dist > tol * size)[0]
        if len(bad):
            items = [f"{s.labels[i]} by {_f(dist[i] / size)} ES" for i in bad]
            yield self.finding(asset, f"set {s.name}: smilingPositions differ from the parameters applied to the "
                                      f"neutral face: {', '.join(items[:6])} (tolerance {tol:g} ES)",
                               prim=rig.path, attribute=rig.set_attr(s, S.SMILING),
                               hint="the neutral face or the parameters changed after the set was written: "
                                    "re-fit the set")
