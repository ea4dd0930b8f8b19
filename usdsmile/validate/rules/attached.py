"""Validation rules for a rig's attached meshes (SmileAttachment prims).

* ``attachment-valid``: each attachment names an existing Mesh other than the skin, has a
  known mode; an eye attachment's pupil is bound to an Xformable eye prim that is the mesh or
  above it; a surface binding has one entry per point, indexes the skin and its barycentric
  weights sum to 1.
* ``attachment-follows``: a surface-attached mesh sits where its binding puts it on the
  neutral skin, and for every smile the skin has a BlendShape of, the mesh has one that
  follows the skin (within 5 % of the skin's local motion); a jaw-attached mesh has a shape
  for every such smile that opens the jaw (its J-K opening past the lips' own slack,
  ``usdsmile.mesh.jaw.jaw_drop``), and its shape is one rigid motion (where its jaw weight
  is 1).
"""

from __future__ import annotations

from typing import Iterator

import numpy as np

from usdsmile.mesh import attach
from usdsmile.usd.tokens import ATTACHMENT_TYPE
from usdsmile.validate.asset import Asset, RigFacts, _f
from usdsmile.validate.rules.base import RigRule

#: an attached point may be this fraction of its bound skin point's motion off it.
FOLLOW = 0.05


def _attachments(asset: Asset, rig: RigFacts) -> list:
    """The rig's attachment children (found once per rig: three rules ask)."""
    found = rig.shared.get("attachments")
    if found is None:
        found = rig.shared["attachments"] = [c for c in rig.children.values() if c.GetTypeName() == ATTACHMENT_TYPE]
    return found


def _mesh_target(prim) -> str | None:
    rel = prim.GetRelationship("mesh")
    targets = rel.GetTargets() if rel else []
    return str(targets[0]) if targets else None


def _surface_arrays(prim):
    get = lambda n: prim.GetAttribute(n).Get() if prim.GetAttribute(n) else None  # noqa: E731
    v, b, o = get("skinVertices"), get("barycentric"), get("offsets")
    return tuple(np.asarray(x if x is not None else [], dtype=t).reshape(-1, 3)
                 for x, t in ((v, np.int64), (b, np.float64), (o, np.float64)))


class AttachmentValid(RigRule, name="attachment-valid",
                      category="schema",
                      description=("every SmileAttachment names an existing Mesh (not the skin) and a known "
                                   "mode; eyes turn through an Xformable eye prim; surface bindings fit the "
                                   "mesh and the skin")):
    def check_rig(self, asset: Asset, rig: RigFacts) -> Iterator:
        from pxr import UsdGeom

        for prim in _attachments(asset, rig):
            path = str(prim.GetPath())
            mode = prim.GetAttribute("mode").Get() if prim.GetAttribute("mode") else None
            mode = "static" if mode is None else str(mode)
            if mode not in attach.MODES:
                yield self.finding(asset, f"unknown attachment mode {mode!r} (known: {', '.join(attach.MODES)})",
                                   prim=path, attribute="mode")
                continue
            mesh_path = _mesh_target(prim)
            mesh = asset.stage.GetPrimAtPath(mesh_path) if mesh_path else None
            if not mesh_path:
                yield self.finding(asset, "the attachment names no mesh", prim=path, attribute="mesh")
                continue
            if not mesh or not mesh.IsA(UsdGeom.Mesh):
                what = "does not exist" if not mesh else f"is a {mesh.GetTypeName() or 'typeless prim'}, not a Mesh"
                yield self.finding(asset, f"the attached mesh {mesh_path} {what}", prim=path, attribute="mesh")
                continue
            if mesh_path == rig.mesh_path:
                yield self.finding(asset, "attaches the rig's own skin mesh to itself", prim=path, attribute="mesh")
                continue
            if mode == "eye":
                yield from self._eye(asset, rig, prim, path, mesh_path)
            elif mode == "surface":
                yield from self._surface(asset, rig, prim, path, mesh)
            elif mode == "jaw" and prim.GetAttribute("jawWeights").HasAuthoredValue():
                w = np.asarray(prim.GetAttribute("jawWeights").Get() or [], dtype=np.float64)
                pts = mesh.GetAttribute("points").Get()
                n = 0 if pts is None else len(pts)
                if len(w) and len(w) != n:
                    yield self.finding(asset, f"{len(w)} jawWeights for the mesh's {n} points", prim=path,
                                       attribute="jawWeights", hint="re-author the rig (usdsmile author)")
                elif len(w) and not np.all(np.isfinite(w) & (w >= 0) & (w <= 1)):
                    yield self.finding(asset, "jawWeights must lie in [0, 1]", prim=path, attribute="jawWeights")

    def _eye(self, asset, rig, prim, path, mesh_path):
        from pxr import UsdGeom

        label = prim.GetAttribute("keyPoint").Get() if prim.GetAttribute("keyPoint") else ""
        kp = rig.keypoints.get(str(label or ""))
        if kp is None or kp.binding.kind != "eye" or not kp.binding.eye:
            yield self.finding(asset, f"an eye attachment needs a pupil key point bound to an eye prim; "
                                      f"{label or 'none'} is not", prim=path, attribute="keyPoint",
                               hint="usdsmile author --eyes LEFT,RIGHT")
            return
        eye = kp.binding.eye
        eye_prim = asset.stage.GetPrimAtPath(eye)
        if not eye_prim or not eye_prim.IsA(UsdGeom.Xformable):
            yield self.finding(asset, f"{label}'s eye prim {eye} is not Xformable: nothing can turn it",
                               prim=rig.kp_path(label), attribute="eye")
        elif not (mesh_path == eye or mesh_path.startswith(eye + "/")):
            yield self.finding(asset, f"the eye mesh {mesh_path} is not {label}'s eye prim {eye} nor under it: "
                                      "the gaze does not turn it", prim=path, attribute="mesh")

    def _surface(self, asset, rig, prim, path, mesh):
        pts = mesh.GetAttribute("points").Get()
        n = 0 if pts is None else len(pts)
        verts, bary, offs = _surface_arrays(prim)
        if not (len(verts) == len(bary) == len(offs) == n):
            yield self.finding(asset, f"the surface binding has {len(verts)} skinVertices, {len(bary)} barycentric "
                                      f"and {len(offs)} offsets for the mesh's {n} points", prim=path,
                               attribute="skinVertices", hint="re-author the rig (usdsmile author)")
            return
        skin_n = len(rig.mesh.points) if rig.mesh is not None else None
        if n and skin_n is not None and (verts.min() < 0 or verts.max() >= skin_n):
            yield self.finding(asset, f"skinVertices reach {int(verts.max())}, past the skin's {skin_n} points",
                               prim=path, attribute="skinVertices")
        elif n and np.abs(bary.sum(axis=1) - 1).max() > 1e-6:
            yield self.finding(asset, "barycentric weights do not sum to 1", prim=path, attribute="barycentric")


def _eyeballs(asset, rig) -> list:
    """The rig's eyeballs (what transfer keeps the films off), none where they cannot be read
    (the eye rules report it)."""
    from usdsmile.usd.anatomy import eyeballs

    try:
        return eyeballs(asset.stage, rig.model)
    except Exception:  # noqa: BLE001 - attachment-valid / the eye rules report a broken eye prim
        return []


#: attachment-follows, as validate lists it
FOLLOWS = ("a surface-attached mesh sits where its binding puts it on the skin, and every smile shape of "
           "the skin has a shape on it that follows the skin; a jaw-attached mesh rides rigidly on the jaw "
           "of every smile that opens it")


class AttachmentFollows(RigRule, name="attachment-follows", category="geometry", description=FOLLOWS):
    def check_rig(self, asset: Asset, rig: RigFacts) -> Iterator:
        from usdsmile.mesh.topology import triangulate
        from usdsmile.usd import skel as skelio
        from usdsmile.usd.attachments import to_skin

        mode = lambda p: p.GetAttribute("mode").Get() if p.GetAttribute("mode") else None  # noqa: E731
        prims = [p for p in _attachments(asset, rig) if mode(p) == "surface"]
        jaws = [p for p in _attachments(asset, rig) if mode(p) == "jaw"]
        skin = rig.mesh
        if not (prims or jaws) or skin is None or not rig.frame_ok:
            return
        try:
            tris = triangulate(skin.face_vertex_counts, skin.face_vertex_indices)[0]
        except Exception:  # noqa: BLE001 - mesh-finite reports a broken skin
            return
        size, tol = rig.size, asset.tol.binding
        shapes = {}
        for s in rig.sets:
            try:
                shape = skelio.read_blend_shape(asset.stage, rig.mesh_path, s.name, len(skin.points))
            except Exception:  # noqa: BLE001 - a malformed skin shape is bake-consistent's to report
                shape = None
            if shape is not None:
                shapes[s.name] = shape
        yield from self._jaw(asset, rig, jaws, [s for s in rig.sets if s.name in shapes])
        balls = _eyeballs(asset, rig) if prims and shapes else ()
        for prim in prims:
            path, mesh_path = str(prim.GetPath()), _mesh_target(prim)
            mesh = asset.stage.GetPrimAtPath(mesh_path) if mesh_path else None
            pts = mesh.GetAttribute("points").Get() if mesh else None
            verts, bary, offs = _surface_arrays(prim)
            if pts is None or len(pts) != len(verts) or (len(verts) and verts.max() >= len(skin.points)):
                continue  # attachment-valid reports it
            m = to_skin(asset.stage, rig.mesh_path, mesh_path)
            local = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
            rest = local @ m[:3, :3] + m[3, :3]
            binding = attach.SurfaceBinding(verts, bary, offs, np.zeros(len(verts)))
            put = attach.evaluate_surface(binding, skin.points)
            dist = np.linalg.norm(put - rest, axis=1)
            if len(dist) and dist.max() > tol * size:
                i = int(dist.argmax())
                yield self.finding(asset, f"{mesh_path} does not follow its surface: point {i} is {_f(dist[i] / size)} "
                                          f"ES from where its binding puts it on the skin (tolerance {tol:g} ES); the "
                                          "mesh or the skin moved after the rig was authored", prim=path,
                                   attribute="offsets", hint="re-author the rig (usdsmile author)")
                continue
            for name, skin_off in shapes.items():
                shape = yield from self._shape(asset, mesh_path, name, len(local), "the skin smiles")
                if shape is None:
                    continue
                want = attach.surface_offsets(binding, skin.points, skin_off, balls, rig.frame,
                                              attach.ROOT_DISTANCE * size)
                got = shape @ m[:3, :3]
                foot = np.linalg.norm(np.einsum("mk,mkc->mc", bary, skin_off[verts]), axis=1)
                err = np.linalg.norm(got - want, axis=1)
                bad = err > FOLLOW * foot + asset.tol.consistency * size
                if bad.any():
                    i = int(np.argmax(np.where(bad, err, -1)))
                    yield self.finding(asset, f"{mesh_path}'s shape for smile {name} does not follow the skin: "
                                              f"point {i} is {_f(err[i] / size)} ES off (the skin there moves "
                                              f"{_f(foot[i] / size)} ES)", prim=f"{mesh_path}/{skelio.SHAPE_PREFIX}{name}",
                                       attribute="offsets", hint="transfer the smile again (usdsmile transfer)")

    def _shape(self, asset, mesh_path: str, name: str, n: int, while_: str) -> Iterator:
        """The mesh's dense shape for smile ``name`` (the generator's return value), or None
        after yielding the finding: malformed, or missing while ``while_``."""
        from usdsmile.usd import skel as skelio

        try:
            shape = skelio.read_blend_shape(asset.stage, mesh_path, name, n)
        except Exception as exc:  # noqa: BLE001 - reported as a finding
            yield self.finding(asset, f"{mesh_path}'s shape for smile {name} is malformed: {exc}",
                               prim=f"{mesh_path}/{skelio.SHAPE_PREFIX}{name}", attribute="offsets")
            return None
        if shape is None:
            yield self.finding(asset, f"{mesh_path} has no BlendShape for smile {name}: it stays behind "
                                      f"while {while_}", prim=mesh_path, attribute="skel:blendShapes",
                               hint="transfer the smile again (usdsmile transfer)")
        return shape

    def _jaw(self, asset, rig, prims, sets) -> Iterator:
        """Jaw-attached meshes: a shape for every smile that opens the jaw, each a rigid motion."""
        from usdsmile.mesh import jaw, shapes
        from usdsmile.usd import skel as skelio

        kp = {l: rig.keypoints[l].neutral for l in rig.labels}
        if not prims or not jaw.has_jaw(kp):
            return
        ems = -float(np.mean([kp[l][1] for l in jaw.LIPS]))
        opens = []
        for s in sets:
            try:
                at = shapes.smiling_positions(rig.model, s)
                dj, dk = at["J"] - kp["J"], at["K"] - kp["K"]
            except Exception:  # noqa: BLE001 - the smile rules report a broken set
                continue
            if np.all(np.isfinite([dj[1], dk[1]])) and jaw.jaw_drop(float(dj[1] - dk[1]), max(ems, 1e-12)) > 0:
                opens.append(s.name)
        for prim in prims:
            path, mesh_path = str(prim.GetPath()), _mesh_target(prim)
            mesh = asset.stage.GetPrimAtPath(mesh_path) if mesh_path else None
            pts = mesh.GetAttribute("points").Get() if mesh else None
            if pts is None:
                continue  # attachment-valid reports it
            local = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
            w = prim.GetAttribute("jawWeights").Get() if prim.GetAttribute("jawWeights") else None
            w = np.ones(len(local)) if w is None or len(w) != len(local) else np.asarray(w, dtype=np.float64)
            full = w >= attach.JAW_FULL
            for name in opens:
                shape = yield from self._shape(asset, mesh_path, name, len(local), "the jaw opens")
                if shape is None:
                    continue
                if full.sum() >= 3:  # shape = w (R p + t - p): one rigid motion, scaled per point
                    a = local[full]
                    r, t = attach.rigid_fit(a, a + shape[full] / w[full, None])
                    err = np.linalg.norm(attach.jaw_offsets(local, (r, t), w) - shape, axis=1)
                    if err.max() > asset.tol.consistency * rig.size:
                        i = int(err.argmax())
                        yield self.finding(asset, f"{mesh_path}'s shape for smile {name} does not ride on the jaw: "
                                                  f"it is no rigid motion (point {i} is {_f(err.max() / rig.size)} ES "
                                                  "off the best one)", prim=f"{mesh_path}/{skelio.SHAPE_PREFIX}{name}",
                                           attribute="offsets", hint="transfer the smile again (usdsmile transfer)")
