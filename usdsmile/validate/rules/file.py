"""Rules of categories ``file`` and ``schema``: the asset reads and composes, the usdSmile types are known, the rig is there.
"""

from __future__ import annotations

from typing import Iterator

from usdsmile.core.model import ORIGIN, PAPER_LABELS
from usdsmile.usd import usdio
from usdsmile.usd.plugin import SCHEMA_TYPES
from usdsmile.usd.tokens import CURRENT, FAMILIES, RIG_TYPE, family_version, identifier, usdsmile_version
from usdsmile.usd.tokens import KeyPoint as K
from usdsmile.usd.tokens import Set as S
from usdsmile.usd.tokens import Rig as R
from usdsmile.validate.asset import Asset, RigFacts
from usdsmile.validate.findings import Finding
from usdsmile.validate.rules.base import RigRule, Rule

# ---- file


class Readable(Rule, name="readable",
               category="file",
               description="the path is a USD file (.usd/.usda/.usdc/.usdz) that opens as a stage"):
    def check(self, asset: Asset) -> Iterator[Finding]:
        return iter(())  # the runner reports unreadable files itself (there is no stage to check)


class Composition(Rule, name="composition",
                  category="file",
                  description="every sublayer, reference and payload resolves (no composition errors)"):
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


class SchemaRegistered(Rule, name="schema-registered",
                       category="schema",
                       description="the usdSmile schema plugin is registered: SmileRig, SmileKeyPoint and SmileSetAPI are known types"):
    def check(self, asset: Asset) -> Iterator[Finding]:
        missing = [t for t in SCHEMA_TYPES if not _type_known(t)]
        if missing:
            yield self.finding(
                asset, f"the usdSmile schema types {', '.join(missing)} are unknown to USD's schema registry",
                hint="put the folder `usdsmile schema-path` prints on PXR_PLUGINPATH_NAME, or import usdsmile.usd "
                     "before anything opens a stage")


class KnownTypes(Rule, name="known-types",
                 category="schema",
                 description="every typed prim has a type some registered schema defines (no missing plugin)"):
    def check(self, asset: Asset) -> Iterator[Finding]:
        for type_name, prims in asset.by_type.items():
            if type_name in SCHEMA_TYPES or usdsmile_version(type_name) or _type_known(type_name):
                continue  # a newer usdSmile version is schema-version's to report
            paths = [str(p.GetPath()) for p in prims]
            more = f" (and {len(paths) - 1} more)" if len(paths) > 1 else ""
            yield self.finding(asset, f"prim type {type_name} is not defined by any registered schema{more}",
                               prim=paths[0], hint="add the plugin that defines it to PXR_PLUGINPATH_NAME, "
                                                   "or fix the type name")


class RigPresent(Rule, name="rig-present",
                 category="schema",
                 description=("the asset has a SmileRig prim, one per face mesh, outside any instance, and every "
                              "SmileKeyPoint is a child of one")):
    def check(self, asset: Asset) -> Iterator[Finding]:
        rigs = asset.rigs
        strays = asset.strays
        for parent, labels in strays.items():
            prim = asset.stage.GetPrimAtPath(parent)
            what = f"a {prim.GetTypeName()}" if prim and prim.GetTypeName() else "an untyped prim"
            yield self.finding(asset, f"{len(labels)} SmileKeyPoint prims ({', '.join(labels[:4])}"
                                      f"{', ...' if len(labels) > 4 else ''}) sit under {what}, not a SmileRig",
                               prim=parent, hint=f'make it a rig: def {RIG_TYPE} "{parent.rsplit("/", 1)[-1]}"')
        if not rigs and not strays:
            yield self.finding(asset, "no SmileRig prim: the asset has no smile rig",
                               hint="usdsmile author adds one")
        by_mesh: dict[str, list] = {}
        for rig in rigs:  # a shot's characters have a rig each (commands take --rig); one mesh, one rig
            if rig.mesh_path:
                by_mesh.setdefault(rig.mesh_path, []).append(rig.path)
        for mesh, paths in by_mesh.items():
            if len(paths) > 1:
                yield self.finding(asset, f"several SmileRig prims ({', '.join(paths)}) bind one mesh", prim=mesh,
                                   hint="one rig per face mesh: remove the others (their shapes would collide)")
        for rig in rigs:  # the commands that edit it refuse it, with this message
            mesh = asset.stage.GetPrimAtPath(rig.mesh_path) if rig.mesh_path else None
            problem = usdio.instance_problem(rig.prim, asset.file) or usdio.instance_problem(mesh, asset.file, "Mesh")
            if problem is not None:
                yield self.finding(asset, problem.message, prim=problem.prim, hint=problem.hint)


class SchemaVersion(Rule, name="schema-version",
                    category="schema",
                    description=("every usdSmile prim and smile set is a schema version this usdsmile reads, each set "
                                 "records known unit definitions (unitsVersion), and older versions warn "
                                 "(usdsmile upgrade migrates them)")):
    def check(self, asset: Asset) -> Iterator[Finding]:
        for family in FAMILIES:
            # a version problem is the type name's: look at the prims only when one of the
            # family's type names on this stage has one (~50 us a rig of 21 key points otherwise)
            names = [t for t in asset.by_type if family_version(t)[0] == family]
            if all(usdio.version_problem(t, asset.file, "", "typeName") is None for t in names):
                continue
            for prim in asset.family(family):
                problem = usdio.version_problem(str(prim.GetTypeName()), asset.file, str(prim.GetPath()), "typeName")
                if problem is not None:
                    yield self.finding(asset, problem.message, prim=problem.prim, attribute=problem.attribute,
                                       hint=problem.hint)
        for rig in asset.rigs:
            older = set()
            for name, kind in ((str(rig.prim.GetTypeName()), "typeName"),
                               *((api, "apiSchemas") for api in usdio.smile_set_schemas(rig.prim).values()),
                               *((str(rig.children[l].GetTypeName()), "typeName") for l in rig.keypoints
                                 if l in rig.children)):
                family, version = family_version(name)
                problem = usdio.version_problem(name, asset.file, rig.path, kind) if kind == "apiSchemas" else None
                if problem is not None:
                    yield self.finding(asset, problem.message, prim=rig.path, attribute=kind, hint=problem.hint)
                elif version < CURRENT[family]:
                    older.add(name)
            for problem in rig.model.problems:
                if str(problem.attribute or "").endswith(":" + S.UNITS_VERSION):
                    yield self.finding(asset, problem.message, prim=rig.path, attribute=problem.attribute,
                                       hint=problem.hint)
            if older:
                newer = sorted({identifier(family_version(n)[0]) for n in older})
                yield self.finding(asset, f"the rig is written in older schema versions ({', '.join(sorted(older))}); "
                                          f"the current ones are {', '.join(newer)}", prim=rig.path,
                                   severity="warning", hint="usdsmile upgrade migrates the asset, losing nothing")


class KeypointsComplete(RigRule, name="keypoints-complete",
                        category="schema",
                        description="the profile's key points are present once each as SmileKeyPoint children, with authored neutral positions"):
    def check_rig(self, asset: Asset, rig: RigFacts) -> Iterator[Finding]:
        if rig.profile not in ("paper", "custom"):
            yield self.finding(asset, f"profile {rig.profile!r} is neither 'paper' nor 'custom'",
                               prim=rig.path, attribute=R.PROFILE)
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
                                   prim=rig.path, attribute=R.PROFILE, severity="warning",
                                   hint="set profile = \"custom\" for a studio key-point set")
        for label in rig.unauthored:
            if label == ORIGIN:
                continue  # origin-present reports O
            yield self.finding(asset, f"{label} has no authored neutralPosition (a key point's position has no "
                                      "fallback)", prim=rig.kp_path(label), attribute=K.NEUTRAL)


class OriginPresent(RigRule, name="origin-present",
                    category="schema",
                    description="the origin key point O (midpoint of the inner eye corners) is present with a neutral position"):
    def check_rig(self, asset: Asset, rig: RigFacts) -> Iterator[Finding]:
        if ORIGIN not in rig.keypoints:
            child = rig.children.get(ORIGIN)
            what = f" (there is a {child.GetTypeName() or 'typeless prim'} named O)" if child is not None else ""
            yield self.finding(asset, f"the origin key point O is missing{what}", prim=rig.path,
                               hint="O is the midpoint of the inner eye corners LD and RD (binding 'weights')")
        elif ORIGIN in rig.unauthored:
            yield self.finding(asset, "O has no authored neutralPosition", prim=rig.kp_path(ORIGIN),
                               attribute=K.NEUTRAL)
