"""Rules of category stage: stage metadata, the default prim, and bakes that match their sets.
"""

from __future__ import annotations

from typing import Iterator

import numpy as np

from usdsmile.core.model import SmileSet
from usdsmile.usd.tokens import RIG_FAMILY
from usdsmile.validate.asset import Asset, RigFacts, _f
from usdsmile.validate.findings import Finding
from usdsmile.validate.rules.base import Rule, SetRule

# ---- stage


class StageMetadata(Rule, name="stage-metadata",
                    category="stage",
                    description="the stage authors upAxis and metersPerUnit"):
    def check(self, asset: Asset) -> Iterator[Finding]:
        stage = asset.stage
        missing = [k for k in ("upAxis", "metersPerUnit") if not stage.HasAuthoredMetadata(k)]
        if missing:
            yield self.finding(asset, f"the stage does not author {' or '.join(missing)}",
                               attribute=missing[0], hint="UsdGeom.SetStageUpAxis / SetStageMetersPerUnit")


class DefaultPrim(Rule, name="default-prim",
                  category="stage",
                  description="the stage has a default prim, and every rig lives under it (so references carry the rig)"):
    def check(self, asset: Asset) -> Iterator[Finding]:
        stage = asset.stage
        layer = stage.GetRootLayer()
        if not layer.HasDefaultPrim():
            yield self.finding(asset, "no defaultPrim: a reference to this asset brings in nothing",
                               hint="set the layer's defaultPrim to the asset's root prim")
            return
        prim = stage.GetDefaultPrim()
        if not prim:
            yield self.finding(asset, f"defaultPrim {layer.defaultPrim!r} names no prim", attribute="defaultPrim")
            return
        root = prim.GetPath()
        for rig in asset.family(RIG_FAMILY):
            if not rig.GetPath().HasPrefix(root):
                yield self.finding(asset, f"the rig is outside the default prim {root}: a reference to the asset "
                                          "drops it", prim=str(rig.GetPath()))


class BakeConsistent(SetRule, name="bake-consistent",
                     category="stage",
                     description=("the BlendShape transfer/bake write for a smile set (<mesh>/Smile_<set>) moves the key "
                                  "points' vertices as the set says (skipped when there is none)")):
    def check(self, asset: Asset) -> Iterator[Finding]:
        if not asset.prims("BlendShape"):
            return iter(())
        return super().check(asset)

    def check_set(self, asset: Asset, rig: RigFacts, s: SmileSet) -> Iterator[Finding]:
        from usdsmile.usd.skel import shape_path

        mine = shape_path(rig.mesh_path, s.name) if rig.mesh_path else None
        shapes = [p for p in asset.prims("BlendShape")
                  if str(p.GetPath()) == mine or p.GetCustomDataByKey("usdsmile:smileSet") == s.name]
        if not shapes:
            return
        smiling = s.smiling if s.smiling is not None else rig.expected_smiling(s)
        if smiling is None or not rig.shaped(s) or not rig.finite or not rig.frame_ok:
            return
        pos = {l: i for i, l in enumerate(s.labels)}
        r = rig.frame[:3, :3]
        size, tol = rig.size, rig.tol.consistency
        for shape in shapes:
            offsets = shape.GetAttribute("offsets").Get()
            if offsets is None:
                yield self.finding(asset, "BlendShape has no offsets", prim=str(shape.GetPath()),
                                   attribute="offsets")
                continue
            off = np.asarray(offsets, dtype=np.float64).reshape(-1, 3)
            pidx = shape.GetAttribute("pointIndices").Get()
            row_of = ({int(v): i for i, v in enumerate(pidx)} if pidx else
                      {i: i for i in range(len(off))})
            bad = []
            for label in s.labels:
                b = rig.keypoints[label].binding
                if not b.on_mesh or len(b.weights) != len(b.vertex_indices):
                    continue
                rows = [row_of.get(int(v)) for v in b.vertex_indices]
                if any(x is None or x >= len(off) for x in rows):
                    continue  # the shape does not move those vertices: nothing to compare
                moved = (np.asarray(b.weights) @ off[rows]) @ r.T  # mesh-local -> face frame
                want = smiling[pos[label]] - rig.keypoints[label].neutral
                d = float(np.linalg.norm(moved - want))
                if d > tol * size:
                    bad.append(f"{label} by {_f(d / size)} ES")
            if bad:
                yield self.finding(asset, f"BlendShape {shape.GetName()} does not match set {s.name}: "
                                          f"{', '.join(bad[:6])} (tolerance {tol:g} ES)",
                                   prim=str(shape.GetPath()), attribute="offsets",
                                   hint="re-bake the set (usdsmile bake)")
