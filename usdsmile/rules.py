"""The validation rules of ``usdsmile validate``: one class per check, with a stable name.

A rule has a stable ``name`` (an interface: CI configurations select rules by
it), a ``category``, a default ``severity`` and a one-line ``description``.
Tolerances come from :mod:`usdsmile.tolerances`, relative to the face ("ES": the
eye separation unit of :func:`usdsmile.params.face_units`).
"""

from __future__ import annotations

import datetime as _dt
import math
from typing import ClassVar, Iterable, Iterator

import numpy as np

from . import catalogue
from ._plugin import SCHEMA_TYPES
from .model import (BINDINGS, METHODS, MIRROR_PAIRS, MODES, ORIGIN, PAPER_LABELS, REGIONS,
                    ROTATION_ORDERS)
from .usdio import RIG_TYPE
from .assetview import Asset, RigView, SetView, _f
from .findings import CATEGORIES, Finding

# --------------------------------------------------------------------------- rules


class Rule:
    """Base of every rule: a stable ``name``, a ``category``, a ``severity``, a ``description``."""

    name: ClassVar[str] = ""
    category: ClassVar[str] = ""
    severity: ClassVar[str] = "error"
    description: ClassVar[str] = ""

    def check(self, asset: Asset) -> Iterator[Finding]:  # pragma: no cover - abstract
        raise NotImplementedError

    def finding(self, asset: Asset, message: str, *, prim: str | None = None,
                attribute: str | None = None, hint: str | None = None,
                severity: str | None = None) -> Finding:
        return Finding(self.name, severity or self.severity, asset.file, message, prim, attribute, hint)

    @classmethod
    def info(cls) -> dict:
        return {"name": cls.name, "category": cls.category, "severity": cls.severity,
                "description": cls.description}


class RigRule(Rule):
    def check(self, asset: Asset) -> Iterator[Finding]:
        for rig in asset.rigs:
            yield from self.check_rig(asset, rig)

    def check_rig(self, asset: Asset, rig: RigView) -> Iterator[Finding]:  # pragma: no cover
        raise NotImplementedError


class SetRule(Rule):
    def check(self, asset: Asset) -> Iterator[Finding]:
        for rig in asset.rigs:
            for s in rig.sets:
                yield from self.check_set(asset, rig, s)

    def check_set(self, asset: Asset, rig: RigView, s: SetView) -> Iterator[Finding]:  # pragma: no cover
        raise NotImplementedError


# ---- file


class Readable(Rule):
    name = "readable"
    category = "file"
    description = "the path is a USD file (.usd/.usda/.usdc/.usdz) that opens as a stage"

    def check(self, asset: Asset) -> Iterator[Finding]:
        return iter(())  # the runner reports unreadable files itself (there is no stage to check)


class Composition(Rule):
    name = "composition"
    category = "file"
    description = "every sublayer, reference and payload resolves (no composition errors)"

    def check(self, asset: Asset) -> Iterator[Finding]:
        for err in asset.stage.GetCompositionErrors():
            site = getattr(err, "rootSite", None)
            path = str(site.path) if site is not None and hasattr(site, "path") else None
            text = " ".join(str(err).split())
            yield self.finding(asset, text, prim=path if path and path != "/" else None,
                               hint="fix or remove the arc; CI machines must resolve every asset path")


# ---- schema


_known_types: dict[str, bool] = {}


def _type_known(name: str) -> bool:
    known = _known_types.get(name)
    if known is None:
        from pxr import Usd

        known = not Usd.SchemaRegistry.GetTypeFromSchemaTypeName(name).isUnknown
        if known:
            _known_types[name] = True  # a type never becomes unknown again
    return known


class SchemaRegistered(Rule):
    name = "schema-registered"
    category = "schema"
    description = "the usdSmile schema plugin is registered: SmileRig, SmileKeyPoint and SmileSetAPI are known types"

    def check(self, asset: Asset) -> Iterator[Finding]:
        missing = [t for t in SCHEMA_TYPES if not _type_known(t)]
        if missing:
            yield self.finding(
                asset, f"the usdSmile schema types {', '.join(missing)} are unknown to USD's schema registry",
                hint="put the folder `usdsmile schema-path` prints on PXR_PLUGINPATH_NAME, or import usdsmile "
                     "before anything opens a stage")


class KnownTypes(Rule):
    name = "known-types"
    category = "schema"
    description = "every typed prim has a type some registered schema defines (no missing plugin)"

    def check(self, asset: Asset) -> Iterator[Finding]:
        for type_name, prims in asset.by_type.items():
            if type_name in SCHEMA_TYPES or _type_known(type_name):
                continue
            paths = [str(p.GetPath()) for p in prims]
            more = f" (and {len(paths) - 1} more)" if len(paths) > 1 else ""
            yield self.finding(asset, f"prim type {type_name} is not defined by any registered schema{more}",
                               prim=paths[0], hint="add the plugin that defines it to PXR_PLUGINPATH_NAME, "
                                                   "or fix the type name")


class RigPresent(Rule):
    name = "rig-present"
    category = "schema"
    description = "the asset has a SmileRig prim, and every SmileKeyPoint is a child of one"

    def check(self, asset: Asset) -> Iterator[Finding]:
        rigs = asset.rigs
        strays = asset.strays
        for parent, labels in strays.items():
            prim = asset.stage.GetPrimAtPath(parent)
            what = f"a {prim.GetTypeName()}" if prim and prim.GetTypeName() else "an untyped prim"
            yield self.finding(asset, f"{len(labels)} SmileKeyPoint prims ({', '.join(labels[:4])}"
                                      f"{', ...' if len(labels) > 4 else ''}) sit under {what}, not a SmileRig",
                               prim=parent, hint=f'make it a rig: def SmileRig "{parent.rsplit("/", 1)[-1]}"')
        if not rigs and not strays:
            yield self.finding(asset, "no SmileRig prim: the asset has no smile rig",
                               hint="usdsmile author adds one")


class KeypointsComplete(RigRule):
    name = "keypoints-complete"
    category = "schema"
    description = "the profile's key points are present once each as SmileKeyPoint children, with authored neutral positions"

    def check_rig(self, asset: Asset, rig: RigView) -> Iterator[Finding]:
        if rig.profile not in ("paper", "custom"):
            yield self.finding(asset, f"profile {rig.profile!r} is neither 'paper' nor 'custom'",
                               prim=rig.path, attribute="profile")
        if rig.profile == "paper":
            missing, mistyped = [], []
            for label in PAPER_LABELS:
                if label in rig.keypoints:
                    continue
                child = rig.children.get(label)
                if child is not None:
                    mistyped.append((label, child.GetTypeName() or "typeless prim"))
                else:
                    missing.append(label)
            if missing:
                yield self.finding(asset, f"key points missing: {', '.join(missing)}", prim=rig.path,
                                   hint="re-author the rig (usdsmile author) so every key point of the profile "
                                        "is bound")
            for label, what in mistyped:
                yield self.finding(asset, f"{label} is a {what}, not a SmileKeyPoint", prim=rig.kp_path(label))
            extra = [l for l in rig.keypoints if l not in PAPER_LABELS and l != ORIGIN]
            if extra:
                yield self.finding(asset, f"key points {', '.join(sorted(extra))} are not in the paper profile",
                                   prim=rig.path, attribute="profile", severity="warning",
                                   hint="set profile = \"custom\" for a studio key-point set")
        for label in rig.unauthored:
            if label == ORIGIN:
                continue  # origin-present reports O
            yield self.finding(asset, f"{label} has no authored neutralPosition (the fallback (0, 0, 0) would "
                                      "be read)", prim=rig.kp_path(label), attribute="neutralPosition")


class OriginPresent(RigRule):
    name = "origin-present"
    category = "schema"
    description = "the origin key point O (midpoint of the inner eye corners) is present with a neutral position"

    def check_rig(self, asset: Asset, rig: RigView) -> Iterator[Finding]:
        if ORIGIN not in rig.keypoints:
            child = rig.children.get(ORIGIN)
            what = f" (there is a {child.GetTypeName() or 'typeless prim'} named O)" if child is not None else ""
            yield self.finding(asset, f"the origin key point O is missing{what}", prim=rig.path,
                               hint="O is the midpoint of the inner eye corners LD and RD (binding 'weights')")
        elif ORIGIN in rig.unauthored:
            yield self.finding(asset, "O has no authored neutralPosition", prim=rig.kp_path(ORIGIN),
                               attribute="neutralPosition")


# ---- geometry


class KeypointsFinite(RigRule):
    name = "keypoints-finite"
    category = "geometry"
    description = "every key point's neutral position is finite (no NaN or inf)"

    def check_rig(self, asset: Asset, rig: RigView) -> Iterator[Finding]:
        for label, kp in rig.keypoints.items():
            if label not in rig.unauthored and label not in rig.good:
                yield self.finding(asset, f"{label}'s neutral position {tuple(kp.neutral.tolist())} is not finite",
                                   prim=rig.kp_path(label), attribute="neutralPosition")


class OriginAtEyeCorners(RigRule):
    name = "origin-at-eye-corners"
    category = "geometry"
    description = "O is at the face frame's origin and within tolerance of the midpoint of LD and RD"

    def check_rig(self, asset: Asset, rig: RigView) -> Iterator[Finding]:
        o, ld, rd = rig.get(ORIGIN), rig.get("LD"), rig.get("RD")
        if o is None or ORIGIN in rig.unauthored:
            return
        size, tol = rig.size, rig.tol.origin
        d0 = float(np.linalg.norm(o)) / size
        if d0 > tol:
            yield self.finding(asset, f"O is {_f(d0)} ES from the face frame's origin (tolerance {tol:g} ES): "
                                      "positions are stored relative to O", prim=rig.kp_path(ORIGIN),
                               attribute="neutralPosition", hint="re-fit the face frame (usdsmile author)")
        if ld is not None and rd is not None:
            d = float(np.linalg.norm(o - (ld + rd) / 2)) / size
            if d > tol:
                yield self.finding(asset, f"O is {_f(d)} ES from the midpoint of the inner eye corners LD and RD "
                                          f"(tolerance {tol:g} ES)", prim=rig.kp_path(ORIGIN),
                                   attribute="neutralPosition",
                                   hint="bind O with weights 0.5/0.5 to LD's and RD's vertices")


_LEFT = tuple(l for l, _ in MIRROR_PAIRS)
_RIGHT = tuple(r for _, r in MIRROR_PAIRS)


class FaceFrame(RigRule):
    name = "face-frame"
    category = "geometry"
    description = ("the face frame is rigid and consistent: left key points on +X, brows above eyes above "
                   "lips, lips in front of the outer eye corners")

    def check_rig(self, asset: Asset, rig: RigView) -> Iterator[Finding]:
        from .frame import orthonormality_error

        f = rig.frame
        if not np.isfinite(f).all():
            yield self.finding(asset, "faceFrame is not finite", prim=rig.path, attribute="faceFrame")
            return
        err = orthonormality_error(f)
        if err > rig.tol.orthonormal:
            yield self.finding(asset, f"faceFrame's rotation is not orthonormal (error {_f(err)})",
                               prim=rig.path, attribute="faceFrame",
                               hint="the frame must be rigid: scale belongs to the mesh, not the frame")
        elif np.linalg.det(f[:3, :3]) < 0:
            yield self.finding(asset, "faceFrame is a reflection (left-handed)", prim=rig.path,
                               attribute="faceFrame")
        if np.abs(f[:3, 3]).max() > rig.tol.orthonormal or abs(f[3, 3] - 1) > rig.tol.orthonormal:
            yield self.finding(asset, "faceFrame is not an affine transform (last column must be 0, 0, 0, 1)",
                               prim=rig.path, attribute="faceFrame")
        if not rig.finite:
            return  # keypoints-finite / keypoints-complete report those
        g = rig.good_xyz.get  # plain floats: these checks compare single coordinates
        wrong_side = [l for l in _LEFT if g(l) is not None and g(l)[0] <= 0]
        wrong_side += [r for r in _RIGHT if g(r) is not None and g(r)[0] >= 0]
        if wrong_side:
            yield self.finding(asset, f"key points on the wrong side of the face: {', '.join(wrong_side)} "
                                      "(left points must have x > 0, right points x < 0)", prim=rig.path,
                               attribute="faceFrame", hint="+X is the subject's left: check the frame's X axis")
        order: list[str] = []
        mean_y = {}
        for region in ("brows", "eyelids", "lips"):
            ys = [g(l)[1] for l in REGIONS[region] if g(l) is not None]
            if ys:
                mean_y[region] = sum(ys) / len(ys)
        for hi, lo in (("brows", "eyelids"), ("eyelids", "lips")):
            if hi in mean_y and lo in mean_y and not mean_y[hi] > mean_y[lo]:
                order.append(f"the {hi} are not above the {lo}")
        for side in "LR":
            e, lo = g(f"{side}E"), g(f"{side}G")
            if e is not None and lo is not None and not e[1] > lo[1]:
                order.append(f"{side}E (upper eyelid) is not above {side}G")
        j, k = g("J"), g("K")
        if j is not None and k is not None and j[1] < k[1]:
            order.append("J (upper lip) is below K")
        fz = [g(l) for l in ("J", "K", "LF", "RF")]
        if all(p is not None for p in fz) and not (fz[0][2] + fz[1][2]) / 2 > (fz[2][2] + fz[3][2]) / 2:
            order.append("the lips are not in front of the outer eye corners (+Z must point out of the face)")
        if order:
            yield self.finding(asset, "the face frame does not fit the face: " + "; ".join(order),
                               prim=rig.path, attribute="faceFrame",
                               hint="+Y is up and +Z out of the face: upside down? a Z-up asset read as Y-up? "
                                    "re-fit the frame (usdsmile author)")
        found_order = bool(order)
        if not wrong_side and not found_order and rig.units is None and rig.units_error:
            yield self.finding(asset, rig.units_error, prim=rig.path)


_REFLECT_X = np.array((-1.0, 1.0, 1.0))
_MIRROR_ROWS: dict[tuple, tuple] = {}


def _mirror_rows(labels: tuple, index: dict) -> tuple[list, list, list]:
    """The mirror pairs a rig's labels have, and their rows (cached per profile)."""
    found = _MIRROR_ROWS.get(labels)
    if found is None:
        pairs = [(l, r) for l, r in MIRROR_PAIRS if l in index and r in index]
        found = (pairs, [index[l] for l, _ in pairs], [index[r] for _, r in pairs])
        if len(_MIRROR_ROWS) < 64:
            _MIRROR_ROWS[labels] = found
    return found


class MirrorSymmetry(RigRule):
    name = "mirror-symmetry"
    category = "geometry"
    severity = "warning"
    description = "left/right key-point pairs mirror each other about the face's YZ plane within tolerance"

    def check_rig(self, asset: Asset, rig: RigView) -> Iterator[Finding]:
        if not rig.finite:
            return
        size, tol = rig.size, rig.tol.mirror
        pairs, il, ir = _mirror_rows(rig.labels, rig.index)
        if not pairs:
            return
        d = np.linalg.norm(rig.neutral[il] - rig.neutral[ir] * _REFLECT_X, axis=1) / size
        for k in np.nonzero(d > tol)[0]:
            l, r = pairs[k]
            yield self.finding(asset, f"{l} and {r} do not mirror each other: {_f(d[k])} ES apart after "
                                      f"reflection (tolerance {tol:g} ES)", prim=rig.kp_path(l),
                               attribute="neutralPosition")


class BindingIndices(RigRule):
    name = "binding-indices"
    category = "geometry"
    description = "every binding is well formed and its vertex indices exist on the rig's mesh"

    def check_rig(self, asset: Asset, rig: RigView) -> Iterator[Finding]:
        on_mesh = rig.on_mesh
        for label, kp in rig.keypoints.items():
            b = kp.binding
            if b.kind not in BINDINGS:
                yield self.finding(asset, f"{label}: unknown binding {b.kind!r} (one of {', '.join(BINDINGS)})",
                                   prim=rig.kp_path(label), attribute="binding")
            elif b.kind == "eye":
                if not b.eye or not asset.stage.GetPrimAtPath(b.eye):
                    yield self.finding(asset, f"{label}: binding 'eye' but the eye relationship targets "
                                              f"{'nothing' if not b.eye else 'a missing prim ' + b.eye}",
                                       prim=rig.kp_path(label), attribute="eye")
        if not on_mesh:
            return
        mesh = rig.mesh
        if mesh.points is None:
            if mesh.attribute is None:  # no mesh at all; mesh-finite reports an empty one
                yield self.finding(asset, f"{mesh.problem}, yet {len(on_mesh)} key points are bound to it",
                                   prim=rig.path, attribute="mesh")
            return
        n = len(mesh.points)
        nfaces = len(mesh.counts) if mesh.counts is not None else 0
        for label in on_mesh:
            b = rig.keypoints[label].binding
            p, a = rig.kp_path(label), "vertexIndices"
            idx = b.vertex_indices
            if not idx:
                yield self.finding(asset, f"{label}: binding '{b.kind}' with no vertexIndices", prim=p, attribute=a)
                continue
            bad = [i for i in idx if not 0 <= i < n]
            if bad:
                yield self.finding(asset, f"{label}: vertex {bad[0]} is past the mesh's {n} points", prim=p,
                                   attribute=a, hint="the mesh was re-topologised: re-author the rig")
                continue
            want = {"vertex": 1, "barycentric": 3}.get(b.kind)
            if want is not None and len(idx) != want:
                yield self.finding(asset, f"{label}: binding '{b.kind}' needs {want} vertexIndices, has {len(idx)}",
                                   prim=p, attribute=a)
            if len(b.weights) != len(idx):
                yield self.finding(asset, f"{label}: {len(b.weights)} weights for {len(idx)} vertexIndices",
                                   prim=p, attribute="weights")
            elif not all(map(math.isfinite, b.weights)) or abs(sum(b.weights) - 1.0) > 1e-6:
                yield self.finding(asset, f"{label}: weights sum to {_f(sum(b.weights))}, not 1", prim=p,
                                   attribute="weights")
            if b.kind == "barycentric" and not 0 <= b.face_index < max(nfaces, 0):
                yield self.finding(asset, f"{label}: faceIndex {b.face_index} is not a face of the mesh "
                                          f"({nfaces} faces)", prim=p, attribute="faceIndex")


class BindingDrift(RigRule):
    name = "binding-drift"
    category = "geometry"
    description = ("every bound key point still sits on its mesh position (a re-sculpted mesh must not leave "
                   "its key points behind)")

    def check_rig(self, asset: Asset, rig: RigView) -> Iterator[Finding]:
        if not rig.on_mesh:
            return
        bound = rig.bound_positions()
        if not bound:
            return
        size, tol = rig.size, rig.tol.binding
        labels = [l for l in bound if l not in rig.unauthored and l in rig.good]
        if not labels:
            return
        got = np.array([bound[l] for l in labels])
        want = np.array([rig.keypoints[l].neutral for l in labels])
        dist = np.linalg.norm(got - want, axis=1)
        for i in np.nonzero(dist > tol * size)[0]:
            label = labels[i]
            b = rig.keypoints[label].binding
            on = f"vertex {b.vertex_indices[0]}" if len(b.vertex_indices) == 1 else \
                f"vertices {', '.join(map(str, b.vertex_indices))}"
            yield self.finding(asset, f"{label} has drifted off its bound {on}: the mesh position is "
                                      f"{_f(dist[i] / size)} ES ({_f(dist[i])} mesh units) from its neutral "
                                      f"position (tolerance {tol:g} ES); the mesh was re-sculpted under the rig",
                               prim=rig.kp_path(label), attribute="neutralPosition",
                               hint="re-author the rig on the new mesh (usdsmile author), or restore the mesh")


class MeshFinite(RigRule):
    name = "mesh-finite"
    category = "geometry"
    description = "the rig's mesh has points, all finite, and faces that index them"

    def check_rig(self, asset: Asset, rig: RigView) -> Iterator[Finding]:
        if not rig.mesh_path:
            return
        mesh = rig.mesh
        if mesh.points is None:
            if mesh.attribute:
                yield self.finding(asset, mesh.problem, prim=mesh.path, attribute=mesh.attribute)
            return
        ok = np.isfinite(mesh.points).all(axis=1)
        if not ok.all():
            bad = np.nonzero(~ok)[0]
            yield self.finding(asset, f"{len(bad)} mesh points are not finite (first: point {int(bad[0])})",
                               prim=mesh.path, attribute="points")
        counts, idx = mesh.counts, mesh.indices
        if counts is not None and idx is not None:
            if int(counts.sum()) != len(idx):
                yield self.finding(asset, f"faceVertexCounts add up to {int(counts.sum())}, but there are "
                                          f"{len(idx)} faceVertexIndices", prim=mesh.path,
                                   attribute="faceVertexCounts")
            elif len(idx) and (idx.min() < 0 or idx.max() >= len(mesh.points)):
                yield self.finding(asset, f"faceVertexIndices reach {int(idx.max())}, past the "
                                          f"{len(mesh.points)} points", prim=mesh.path,
                                   attribute="faceVertexIndices")


# ---- smile parameter sets


_KNOWN_TYPES: frozenset[str] | None = None


def _known_smile(name: str) -> bool:
    global _KNOWN_TYPES
    if _KNOWN_TYPES is None:
        _KNOWN_TYPES = frozenset(t.id for t in catalogue.types())
    return name in _KNOWN_TYPES


class SmileTypeKnown(SetRule):
    name = "smile-type-known"
    category = "smile"
    severity = "warning"
    description = "each smile set is named for one of the 32 types of Li et al.'s Table 1 (custom types warn)"

    def check_set(self, asset: Asset, rig: RigView, s: SetView) -> Iterator[Finding]:
        if not _known_smile(s.name):
            yield self.finding(asset, f"smile set {s.name!r} is a custom type, not one of Table 1's 32",
                               prim=rig.path, attribute=f"smileSet:{s.name}",
                               hint="usdsmile catalogue lists the known type ids")


class SmileComplete(SetRule):
    name = "smile-complete"
    category = "smile"
    description = "each smile set has exactly one parameter row for every key point of the rig, and a valid mode"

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
                yield self.finding(asset, f"smileSet:{name}:* attributes are authored but SmileSetAPI:{name} is "
                                          "not applied", prim=rig.path,
                                   hint=f'add "SmileSetAPI:{name}" to the prim\'s apiSchemas, or remove them')

    def check_set(self, asset: Asset, rig: RigView, s: SetView) -> Iterator[Finding]:
        p = rig.path
        if s.mode not in MODES:
            yield self.finding(asset, f"mode {s.mode!r} is not one of {', '.join(MODES)}", prim=p,
                               attribute=s.attr("mode"))
        if not s.labels:
            yield self.finding(asset, f"set {s.name} lists no keyPoints", prim=p, attribute=s.attr("keyPoints"))
            return
        seen, dup = set(), []
        for l in s.labels:
            (dup if l in seen else seen).append(l) if l in seen else seen.add(l)
        if dup:
            yield self.finding(asset, f"set {s.name} lists {', '.join(sorted(set(dup)))} more than once",
                               prim=p, attribute=s.attr("keyPoints"))
        foreign = [l for l in s.labels if l not in rig.keypoints]
        if foreign:
            yield self.finding(asset, f"set {s.name} has parameters for {', '.join(foreign)}, which the rig lacks",
                               prim=p, attribute=s.attr("keyPoints"))
        missing = [l for l in rig.labels if l not in seen]
        if missing:
            yield self.finding(asset, f"set {s.name} has no parameters for {', '.join(missing)}", prim=p,
                               attribute=s.attr("keyPoints"),
                               hint="re-measure or re-transfer the set onto this rig")
        if len(s.parameters) != len(s.labels):
            yield self.finding(asset, f"set {s.name} has {len(s.parameters)} parameter rows for "
                                      f"{len(s.labels)} keyPoints", prim=p, attribute=s.attr("parameters"))
        if s.smiling is not None and len(s.smiling) != len(s.labels):
            yield self.finding(asset, f"set {s.name} has {len(s.smiling)} smilingPositions for "
                                      f"{len(s.labels)} keyPoints", prim=p, attribute=s.attr("smilingPositions"))


class SmileFinite(SetRule):
    name = "smile-finite"
    category = "smile"
    description = "parameters, rotation and smiling positions are finite"

    def check_set(self, asset: Asset, rig: RigView, s: SetView) -> Iterator[Finding]:
        for attr, arr in (("parameters", s.parameters), ("smilingPositions", s.smiling)):
            if arr is None or np.isfinite(arr).all():
                continue
            bad = [f"{s.labels[i] if i < len(s.labels) else i}.{'xyz'[a]}" for i, a in np.argwhere(~np.isfinite(arr))]
            yield self.finding(asset, f"set {s.name}: {attr} not finite at {', '.join(bad[:6])}",
                               prim=rig.path, attribute=s.attr(attr))
        if not np.isfinite(s.rotation).all():
            yield self.finding(asset, f"set {s.name}: rotation {tuple(s.rotation.tolist())} is not finite",
                               prim=rig.path, attribute=s.attr("rotation"))


class PaperDenominators(SetRule):
    name = "paper-denominators"
    category = "smile"
    description = ("paper-mode sets never divide by a neutral coordinate near zero: such components are listed "
                   "in paperFallbacks")

    def check_set(self, asset: Asset, rig: RigView, s: SetView) -> Iterator[Finding]:
        if s.mode != "paper":
            return
        pos = {l: i for i, l in enumerate(rig.labels)}
        fallbacks = set()
        for item in s.fallbacks:
            label, _, axis = item.rpartition(".")
            if label not in pos or axis not in "xyz" or len(axis) != 1:
                yield self.finding(asset, f"set {s.name}: paper fallback {item!r} names no key-point axis",
                                   prim=rig.path, attribute=s.attr("paperFallbacks"))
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
                               prim=rig.path, attribute=s.attr("paperFallbacks"),
                               hint="re-measure (usdsmile measure records fallbacks), or use mode 'fapu'")


class SmileMagnitude(SetRule):
    name = "smile-magnitude"
    category = "smile"
    severity = "warning"
    description = "no parameter is implausibly large (the paper's printed LD.y = 5.64 is one)"

    def check_set(self, asset: Asset, rig: RigView, s: SetView) -> Iterator[Finding]:
        p = s.parameters
        limit = rig.tol.implausible_parameter
        with np.errstate(invalid="ignore"):
            big = np.argwhere(np.abs(p) > limit)
        if len(big):
            items = [f"{s.labels[i] if i < len(s.labels) else i}.{'xyz'[a]} = {_f(p[i, a])}" for i, a in big]
            yield self.finding(asset, f"set {s.name}: implausibly large parameters (|p| > {limit:g}): "
                                      f"{', '.join(items[:6])}", prim=rig.path, attribute=s.attr("parameters"),
                               hint="a misprint or a unit slip? a smile moves key points by a fraction of "
                                    "the face")


class SmileRotation(SetRule):
    name = "smile-rotation"
    category = "smile"
    description = "the head rotation is within a plausible range and its order is valid"

    def check_set(self, asset: Asset, rig: RigView, s: SetView) -> Iterator[Finding]:
        limit = rig.tol.max_rotation_deg
        if len(s.rotation) != 3:
            yield self.finding(asset, f"set {s.name}: rotation has {len(s.rotation)} components",
                               prim=rig.path, attribute=s.attr("rotation"))
        elif np.isfinite(s.rotation).all() and np.abs(s.rotation).max() > limit:
            yield self.finding(asset, f"set {s.name}: head rotation {tuple(s.rotation.tolist())} degrees exceeds "
                                      f"{limit:g} degrees", prim=rig.path, attribute=s.attr("rotation"),
                               hint="rotation is in degrees (radians stored as degrees look tiny, not huge)")
        if s.rotation_order not in ROTATION_ORDERS:
            yield self.finding(asset, f"set {s.name}: rotationOrder {s.rotation_order!r} is not one of "
                                      f"{', '.join(ROTATION_ORDERS)}", prim=rig.path,
                               attribute=s.attr("rotationOrder"))


def _iso8601(text: str) -> bool:
    try:
        _dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
        return True
    except ValueError:
        return False


class SmileProvenance(SetRule):
    name = "smile-provenance"
    category = "smile"
    description = "each set says how it was made: provenance method, tool, ISO 8601 creation time (and source)"

    def check_set(self, asset: Asset, rig: RigView, s: SetView) -> Iterator[Finding]:
        prov, authored = s.provenance, s.authored
        missing = [n for n in ("method", "tool", "created") if f"provenance:{n}" not in authored
                   or not str(s.attrs.get(f"provenance:{n}") or "").strip()]
        if prov.method in ("measured", "transferred") and not prov.source.strip():
            missing.append("source")
        if missing:
            yield self.finding(asset, f"set {s.name}: provenance incomplete, missing "
                                      f"{', '.join('provenance:' + m for m in missing)}", prim=rig.path,
                               attribute=s.attr(f"provenance:{missing[0]}"),
                               hint="sets written by usdsmile measure/transfer carry it; authored by hand, "
                                    "fill in tool, created and source")
        if prov.method not in METHODS:
            yield self.finding(asset, f"set {s.name}: provenance:method {prov.method!r} is not one of "
                                      f"{', '.join(METHODS)}", prim=rig.path, attribute=s.attr("provenance:method"))
        if prov.created and not _iso8601(prov.created):
            yield self.finding(asset, f"set {s.name}: provenance:created {prov.created!r} is not an ISO 8601 time",
                               prim=rig.path, attribute=s.attr("provenance:created"))


class SmileConsistent(SetRule):
    name = "smile-consistent"
    category = "smile"
    description = "stored smilingPositions equal the parameters applied to the rig's neutral face"

    def check_set(self, asset: Asset, rig: RigView, s: SetView) -> Iterator[Finding]:
        if s.smiling is None or not np.isfinite(s.smiling).all():
            return
        expected = s.expected_smiling()
        if expected is None:
            return
        size, tol = rig.size, rig.tol.consistency
        dist = np.linalg.norm(expected - s.smiling, axis=1)
        bad = np.nonzero(dist > tol * size)[0]
        if len(bad):
            items = [f"{s.labels[i]} by {_f(dist[i] / size)} ES" for i in bad]
            yield self.finding(asset, f"set {s.name}: smilingPositions differ from the parameters applied to the "
                                      f"neutral face: {', '.join(items[:6])} (tolerance {tol:g} ES)",
                               prim=rig.path, attribute=s.attr("smilingPositions"),
                               hint="the neutral face or the parameters changed after the set was written: "
                                    "re-fit the set")


# ---- stage


class StageMetadata(Rule):
    name = "stage-metadata"
    category = "stage"
    description = "the stage authors upAxis and metersPerUnit"

    def check(self, asset: Asset) -> Iterator[Finding]:
        stage = asset.stage
        missing = [k for k in ("upAxis", "metersPerUnit") if not stage.HasAuthoredMetadata(k)]
        if missing:
            yield self.finding(asset, f"the stage does not author {' or '.join(missing)}",
                               attribute=missing[0], hint="UsdGeom.SetStageUpAxis / SetStageMetersPerUnit")


class DefaultPrim(Rule):
    name = "default-prim"
    category = "stage"
    description = "the stage has a default prim, and every rig lives under it (so references carry the rig)"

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
        for rig in asset.prims(RIG_TYPE):
            if not rig.GetPath().HasPrefix(root):
                yield self.finding(asset, f"the rig is outside the default prim {root}: a reference to the asset "
                                          "drops it", prim=str(rig.GetPath()))


class BakeConsistent(SetRule):
    name = "bake-consistent"
    category = "stage"
    description = ("the BlendShape transfer/bake write for a smile set (<mesh>/Smile_<set>) moves the key "
                   "points' vertices as the set says (skipped when there is none)")

    def check(self, asset: Asset) -> Iterator[Finding]:
        if not asset.prims("BlendShape"):
            return iter(())
        return super().check(asset)

    def check_set(self, asset: Asset, rig: RigView, s: SetView) -> Iterator[Finding]:
        from .skelio import shape_path

        mine = shape_path(rig.mesh_path, s.name) if rig.mesh_path else None
        shapes = [p for p in asset.prims("BlendShape")
                  if str(p.GetPath()) == mine or p.GetCustomDataByKey("usdsmile:smileSet") == s.name]
        if not shapes:
            return
        smiling = s.smiling if s.smiling is not None else s.expected_smiling()
        if smiling is None or not s.shaped or not rig.finite or not rig.frame_ok:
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


from .validate.attached import AttachmentFollows, AttachmentValid  # noqa: E402 - they subclass RigRule

#: Every rule, in report order. Names are an interface: never rename one.
RULES: tuple[type[Rule], ...] = (
    Readable, Composition,
    SchemaRegistered, KnownTypes, RigPresent, KeypointsComplete, OriginPresent,
    KeypointsFinite, OriginAtEyeCorners, FaceFrame, MirrorSymmetry, BindingIndices, BindingDrift, MeshFinite,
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


