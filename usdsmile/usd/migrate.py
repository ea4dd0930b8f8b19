"""The USD side of ``usdsmile upgrade``: migrate a rig's prims and sets to the current schema versions.

Each step edits the stage's edit target (the asset's root layer in place, or a new layer over
it) and loses nothing: where the old opinion lives in the edit layer its spec is changed in
place (renamed, made uniform, its apiSchemas item replaced), so its value, metadata and
position are kept; where it lives in a weaker layer the edit layer gets the new opinion
(and a ``delete`` of the old API schema). What changes, version by version, is in
docs/schema-versions.md; :func:`plan` lists it without editing anything.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from usdsmile.core.errors import AssetError
from usdsmile.usd import usdio
from usdsmile.usd.tokens import (
    CURRENT,
    KEYPOINT_FAMILY,
    RIG_FAMILY,
    SET_FAMILY,
    family_version,
    identifier,
    set_attr,
)
from usdsmile.usd.tokens import KeyPoint as K
from usdsmile.usd.tokens import Rig as R
from usdsmile.usd.tokens import Set as S


@dataclass
class RigPlan:
    """What upgrading one rig changes (identifiers before and after)."""

    path: str
    rig: tuple[str, str] | None = None  # (old, new) typeName, None: current already
    keypoints: list[str] = field(default_factory=list)  # labels of key points below the current version
    keypoint_types: tuple[str, ...] = ()  # their old identifiers
    sets: dict[str, str] = field(default_factory=dict)  # set name -> old SmileSetAPI identifier

    @property
    def empty(self) -> bool:
        return self.rig is None and not self.keypoints and not self.sets

    def changes(self) -> list[str]:
        out = []
        if self.rig:
            out.append(f"{self.path}: {self.rig[0]} -> {self.rig[1]}"
                       + (f" ({R.TOPOLOGY} renamed {R.BINDING_PROFILE})" if family_version(self.rig[0])[1] == 0 else ""))
        if self.keypoints:
            olds = ", ".join(sorted(set(self.keypoint_types)))
            out.append(f"{self.path}: {len(self.keypoints)} key points {olds} -> {identifier(KEYPOINT_FAMILY)} "
                       f"({K.NEUTRAL} uniform)")
        for name, old in sorted(self.sets.items()):
            out.append(f"{self.path}: set {name} {old} -> {identifier(SET_FAMILY)} ({S.UNITS_VERSION} = "
                       f"{units_of(old)})")
        return out


def units_of(old_set_schema: str) -> int:
    """The unit definitions a set of this SmileSetAPI version was measured with."""
    from usdsmile.core import params

    return params.UNITS_VERSION_V0 if family_version(old_set_schema)[1] == 0 else params.UNITS_VERSION


def plan(stage) -> list[RigPlan]:
    """What upgrading ``stage`` would change, per rig; raises :class:`AssetError` for a rig, key
    point or set of a version newer than this usdsmile (it cannot be migrated, nor read)."""
    file = usdio.stage_file(stage)
    plans = []
    for rig in usdio.find_rigs(stage):
        path = str(rig.GetPath())
        p = RigPlan(path)
        problem = usdio.version_problem(str(rig.GetTypeName()), file, path, "typeName")
        if problem is not None:
            raise problem
        if family_version(str(rig.GetTypeName()))[1] < CURRENT[RIG_FAMILY]:
            p.rig = (str(rig.GetTypeName()), identifier(RIG_FAMILY))
        types = []
        for kp in usdio.keypoint_prims(rig):
            name = str(kp.GetTypeName())
            problem = usdio.version_problem(name, file, str(kp.GetPath()), "typeName")
            if problem is not None:
                raise problem
            if family_version(name)[1] < CURRENT[KEYPOINT_FAMILY]:
                p.keypoints.append(kp.GetName())
                types.append(name)
        p.keypoint_types = tuple(types)
        for name, api in usdio.smile_set_schemas(rig).items():
            problem = usdio.version_problem(api, file, path, "apiSchemas")
            if problem is not None:
                raise problem
            if family_version(api)[1] < CURRENT[SET_FAMILY]:
                p.sets[name] = api
        if not p.empty:
            problem = usdio.instance_problem(rig, file)
            if problem is not None:
                raise problem
            plans.append(p)
    return plans


def apply(stage, p: RigPlan) -> None:
    """Carry out ``p`` on the stage's edit target."""
    layer = stage.GetEditTarget().GetLayer()
    rig = stage.GetPrimAtPath(p.path)
    if p.rig:
        rig.SetTypeName(p.rig[1])
        _rename(stage, layer, rig, R.TOPOLOGY, R.BINDING_PROFILE)
    for label in p.keypoints:
        kp = rig.GetChild(label)
        kp.SetTypeName(identifier(KEYPOINT_FAMILY))  # first: new opinions then follow the new definition
        _make_uniform(stage, layer, kp, K.NEUTRAL, file=usdio.stage_file(stage))
    for name, old in p.sets.items():
        _replace_api(layer, rig, old, identifier(SET_FAMILY), name)
        _author_units(rig, name, units_of(old))


def _spec(layer, prim, name: str):
    prim_spec = layer.GetPrimAtPath(prim.GetPath())
    return prim_spec.properties.get(name) if prim_spec else None


def _rename(stage, layer, prim, old: str, new: str) -> None:
    """Rename attribute ``old`` to ``new``: the edit layer's spec itself (value, metadata kept), or a
    new opinion over a weaker layer's."""
    from pxr import Sdf

    spec = _spec(layer, prim, old)
    if spec is not None and _spec(layer, prim, new) is None:
        spec.name = new
        return
    attr = prim.GetAttribute(old)
    if attr and attr.HasAuthoredValue() and not prim.GetAttribute(new).HasAuthoredValue():
        prim.CreateAttribute(new, Sdf.ValueTypeNames.String, custom=False,
                             variability=Sdf.VariabilityUniform).Set(attr.Get())


def _make_uniform(stage, layer, prim, name: str, *, file: str) -> None:
    """Make attribute ``name`` uniform, keeping its value (a neutral position is one value: an
    animated one is refused)."""
    from pxr import Sdf

    attr = prim.GetAttribute(name)
    if not attr or not attr.IsAuthored():
        return  # nothing to carry over (validate reports the missing position)
    if attr.GetNumTimeSamples():
        raise AssetError("is animated (time samples): a neutral position is one value, and version 1 holds it "
                         "uniform", file=file, prim=str(prim.GetPath()), attribute=name,
                         hint="keep the neutral frame's value as its default and remove the samples")
    spec = _spec(layer, prim, name)
    if spec is not None:
        spec.SetInfo("variability", Sdf.VariabilityUniform)
    elif attr.HasAuthoredValue():
        prim.CreateAttribute(name, Sdf.ValueTypeNames.Point3d, custom=False,
                             variability=Sdf.VariabilityUniform).Set(attr.Get())


_LISTS = ("explicitItems", "prependedItems", "appendedItems", "addedItems", "orderedItems")


def _replace_api(layer, prim, old: str, new: str, instance: str) -> None:
    """Apply ``new:instance`` where ``old:instance`` was: in the edit layer's own apiSchemas list op
    item for item (order kept), else by deleting the weaker layer's and prepending the new one."""
    a, b = f"{old}:{instance}", f"{new}:{instance}"
    prim_spec = layer.GetPrimAtPath(prim.GetPath())
    ops = prim_spec.GetInfo("apiSchemas") if prim_spec and prim_spec.HasInfo("apiSchemas") else None
    if ops is not None and any(a in getattr(ops, n) for n in _LISTS):
        for n in _LISTS:
            items = list(getattr(ops, n))
            if a in items:
                setattr(ops, n, [b if t == a else t for t in items if t != b])
        prim_spec.SetInfo("apiSchemas", ops)
    if a in [str(t) for t in prim.GetAppliedSchemas()]:  # still applied by a weaker layer
        prim.RemoveAPI(old, instance)
        prim.ApplyAPI(new, instance)


def _author_units(prim, name: str, version: int) -> None:
    from pxr import Sdf

    attr_name = set_attr(S.UNITS_VERSION, name)
    if not prim.GetAttribute(attr_name).HasAuthoredValue():
        prim.CreateAttribute(attr_name, Sdf.ValueTypeNames.Int, custom=False,
                             variability=Sdf.VariabilityUniform).Set(int(version))
