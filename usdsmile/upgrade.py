"""``usdsmile upgrade``: migrate a face asset to the current usdSmile schema versions, losing nothing.

In place (the asset's edit lock, an atomic rename: :func:`usdsmile.usd.edit.editing`) or, with
``out``, into a new layer that sublayers the asset. Each rig, its key points and its smile sets
are moved to the current version of their family (docs/schema-versions.md) by
:mod:`usdsmile.usd.migrate`; guide prims, if the rig has them, are refreshed. Before anything is
written the upgraded stage is compared with the original, prim by prim under every rig: every
authored attribute and relationship (renamed where the schema renamed it), every piece of prim
metadata but the type and API schemas, and the rig as the reader reads it (the numbers every
command uses) must be the same, or nothing is written. An asset already current is left as it
is (upgrading twice is a no-op); a version newer than this usdsmile is refused.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from usdsmile.core.errors import AssetError

FORMAT = "usdsmile.upgrade"
FORMAT_VERSION = 1


@dataclass
class UpgradeResult:
    asset: str
    target: str | None  # the file written (or that would be), None when nothing needed doing
    dry_run: bool
    changes: list[str] = field(default_factory=list)
    edit: object = None  # the usdsmile.usd.edit.Edit, for a dry run's diff

    @property
    def written(self) -> str | None:
        return self.target if self.changes and not self.dry_run else None

    def summary(self) -> dict:
        from usdsmile.usd.tokens import CURRENT, identifier

        return {"format": FORMAT, "version": FORMAT_VERSION, "asset": self.asset, "written": self.written,
                "dry_run": self.dry_run, "changes": self.changes,
                "current": {f: identifier(f) for f in CURRENT}}


def upgrade(face: str | os.PathLike, out: str | os.PathLike | None = None, *, dry_run: bool = False) -> UpgradeResult:
    """Upgrade ``face`` to the current schema versions (see the module doc)."""
    from usdsmile.usd import guides, migrate, usdio
    from usdsmile.usd.edit import editing

    face = os.fspath(face)
    original = usdio.open_stage(face)
    plans = migrate.plan(original)
    result = UpgradeResult(face, None, dry_run, [c for p in plans for c in p.changes()])
    if not plans:
        return result
    before = {p.path: snapshot(original, p.path) for p in plans}
    with editing(face, out, dry_run=dry_run) as edit:
        for p in migrate.plan(edit.stage):
            migrate.apply(edit.stage, p)
            if guides.present(edit.stage, p.path):
                guides.write(edit.stage, usdio.read_rig_prim(edit.stage.GetPrimAtPath(p.path), face, tolerant=True))
        for path, was in before.items():
            check_same(was, snapshot(edit.stage, path), file=face, prim=path)
        result.target, result.edit = str(edit.target), edit
    return result


#: how the schema renamed properties, old -> new, when an asset is upgraded
RENAMED = {"topology": "bindingProfile"}  # tokens.Rig.TOPOLOGY -> tokens.Rig.BINDING_PROFILE
_SKIP_METADATA = {"typeName", "apiSchemas", "specifier", "variability"}


def snapshot(stage, rig_path: str) -> dict:
    """What must survive an upgrade of the rig at ``rig_path``: per prim at or under it, its
    authored properties' values and metadata (names as the current schema spells them; the
    unitsVersion an upgrade adds left out) and its metadata, and the rig as the reader reads it."""
    from pxr import Usd

    from usdsmile.usd import guides, usdio
    from usdsmile.usd.tokens import Set as S

    rig = stage.GetPrimAtPath(rig_path)
    out: dict = {}
    for prim in Usd.PrimRange(rig, Usd.TraverseInstanceProxies()):
        path = str(prim.GetPath())
        if guides.is_guide(prim):
            continue  # refreshed from the key points, not kept
        meta = {k: v for k, v in prim.GetAllAuthoredMetadata().items() if k not in _SKIP_METADATA}
        out[(path, "")] = meta
        for prop in prim.GetAuthoredProperties():
            name = RENAMED.get(prop.GetName(), prop.GetName()) if prim == rig else prop.GetName()
            if name.endswith(":" + S.UNITS_VERSION):
                continue
            value = prop.GetTargets() if hasattr(prop, "GetTargets") else (prop.Get(), prop.GetTimeSamples())
            pmeta = {k: v for k, v in prop.GetAllAuthoredMetadata().items() if k not in _SKIP_METADATA}
            out[(path, name)] = (value, pmeta)
    model = usdio.read_rig_prim(rig, usdio.stage_file(stage), tolerant=True)
    out[(rig_path, "<model>")] = _model(model)
    return out


def _model(rig) -> dict:
    """The numbers a command reads from a rig (the FaceRig, problems aside)."""
    kps = {l: (np.asarray(k.neutral, float), k.binding) for l, k in rig.keypoints.items()}
    sets = {n: (s.labels, np.asarray(s.parameters, float), s.mode, np.asarray(s.rotation, float), s.rotation_order,
                s.paper_fallbacks, None if s.smiling is None else np.asarray(s.smiling, float), s.units_version,
                s.provenance) for n, s in rig.smiles.items()}
    return {"keypoints": kps, "frame": np.asarray(rig.frame, float), "mesh": rig.mesh, "profile": rig.profile,
            "binding_profile": rig.binding_profile, "jaw_pivot": rig.jaw_pivot, "sets": sets}


def same(a, b) -> bool:
    """Deep equality that takes NaN for NaN and compares USD arrays by value."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if a is None or b is None or isinstance(a, (str, bytes, bool)) or isinstance(b, (str, bytes, bool)):
        return a == b
    try:
        x, y = np.asarray(a), np.asarray(b)
        if x.dtype.kind in "fiucb" and y.dtype.kind in "fiucb":
            return x.shape == y.shape and bool(np.array_equal(x, y, equal_nan=x.dtype.kind == "f"))
    except (TypeError, ValueError):
        pass
    return bool(a == b)


def check_same(before: dict, after: dict, *, file: str, prim: str) -> None:
    """Raise :class:`AssetError` (nothing is written) if the upgrade lost or changed anything."""
    lost = [k for k in before if k not in after]
    changed = [k for k in before if k in after and not same(before[k], after[k])]
    if lost or changed:
        what = ", ".join(f"{p}{'.' + n if n else ''}" for p, n in (lost + changed)[:3])
        raise AssetError(f"upgrading would {'lose' if lost else 'change'} {what}; nothing was written",
                         file=file, prim=prim, hint="please report it, with the asset")
