"""Generate the ``usdsmile validate`` fixtures: tests/data/valid/ and tests/data/invalid/.

    python tests/data/make_fixtures.py [--obj FACE.obj] [--out tests/data]

Every fixture is a real rigged face: MediaPipe's canonical 468-vertex face
(``--obj``, default samples/source/mediapipe_canonical_face.obj, or the mesh
of the committed ``valid/hero.usda`` when the OBJ is not there), rigged the way
``usdsmile author`` rigs it (the built-in ``mediapipe468`` binding profile: key
points bound to vertices, O the midpoint of vertices 362 and 133, pupils unbound
at the centre of their lids; face frame fitted with :func:`usdsmile.core.frame.fit`),
with a smile set measured from a synthetic smiling pose.

Each invalid fixture is a valid asset with exactly one defect, seeded by the
function named in ``DEFECTS`` below; ``invalid/EXPECTED.json`` lists, per file,
the rule(s) ``usdsmile validate`` must report for it (and the tests check it
reports nothing else). Output is deterministic: re-running it leaves git clean.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Callable

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
if str(ROOT) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(ROOT))

from usdsmile.usd import rigwrite  # noqa: E402

DEFAULT_OBJ = ROOT / "samples" / "source" / "mediapipe_canonical_face.obj"
CREATED = "2024-01-01T00:00:00Z"  # fixed, so the fixtures are reproducible
TOOL = "usdsmile tests/data/make_fixtures.py"


# ------------------------------------------------------------------ the face


def load_face(obj: Path | None = None):
    """(points (468, 3) float64, counts, indices) of the canonical face, rounded to 1e-4."""
    obj = obj or DEFAULT_OBJ
    if obj.is_file():
        from usdsmile.mesh.obj import read_obj

        m = read_obj(obj)
        # the float32 values a .usda holds, so the OBJ and hero.usda give the same fixtures
        return (np.round(m.points, 4).astype(np.float32).astype(np.float64), m.face_vertex_counts,
                m.face_vertex_indices)
    return load_face_from_usd(HERE / "valid" / "hero.usda")


def load_face_from_usd(path: Path):
    """The mesh of a committed fixture (so the bench needs no OBJ)."""
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(os.fspath(path))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Face/Head"))
    return (np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64),
            np.asarray(mesh.GetFaceVertexCountsAttr().Get(), dtype=np.int64),
            np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64))


def place(points, *, scale: float = 1.0, rotate_x_deg: float = 0.0, yaw_deg: float = 0.0,
          translate=(0.0, 0.0, 0.0)) -> np.ndarray:
    """points (n, 3) scaled, turned (yaw about Y, then about X) and moved."""
    from usdsmile.core.rotation import matrix

    r = matrix((rotate_x_deg, yaw_deg, 0.0), "YXZ")
    return np.asarray(points, dtype=np.float64) * scale @ r.T + np.asarray(translate, dtype=np.float64)


def smiling_pose(labels, neutral) -> np.ndarray:
    """A knowing-ish smile on ``neutral`` (face frame): lip corners up and out, lower lids up."""
    from usdsmile.core import params

    u = params.face_units(labels, neutral)
    s = np.array(neutral, dtype=np.float64)
    i = {l: k for k, l in enumerate(labels)}
    for label, sign in (("LI", 1), ("RI", -1)):
        s[i[label]] += (sign * 0.07 * u["MW"], 0.10 * u["EMS"], 0.02 * u["FD"])
    for label in ("LG", "RG"):
        s[i[label], 1] += 0.15 * u["IRISD"]
    for label in ("LE", "RE"):
        s[i[label], 1] -= 0.05 * u["IRISD"]
    s[i["J"], 1] += 0.03 * u["EMS"]
    s[i["K"], 1] -= 0.02 * u["EMS"]
    for label in ("LB", "RB"):
        s[i[label], 1] += 0.01 * u["EMS"]
    return s


def make_set(rig, name: str, *, mode: str = "fapu", rotation=(4.0, -3.0, 1.5)):
    """A measured :class:`SmileSet` on ``rig`` with smiling positions and full provenance."""
    from usdsmile.author import refit
    from usdsmile.core import params
    from usdsmile.core.model import Provenance, SmileSet

    labels = rig.labels
    neutral = rig.neutral(labels)
    m = params.measure(labels, neutral, smiling_pose(labels, neutral), mode=mode)
    smile = SmileSet(name=name, labels=labels, parameters=m.parameters, mode=mode,
                     rotation=np.asarray(rotation, dtype=np.float64), paper_fallbacks=m.paper_fallbacks,
                     provenance=Provenance("measured", "make_fixtures.py synthetic smiling pose", CREATED,
                                           TOOL, f"{name} smile for the validate fixtures"))
    return refit(rig, smile)


def build_rig(points, counts, indices, mesh_path="/Face/Head"):
    from usdsmile.author import build_rig as author_build_rig
    from usdsmile.author import topology_profile
    from usdsmile.usd.usdio import MeshData

    mesh = MeshData(mesh_path, np.asarray(points, dtype=np.float64), counts, indices)
    return author_build_rig(mesh, topology_profile("mediapipe468"), binding_profile="mediapipe468")


class Asset:
    """An asset being written: the stage, its rig model and the mesh points."""

    def __init__(self, path: Path, points, counts, indices, *, up_axis="Y", meters_per_unit=0.01,
                 sets=(("knowing", "fapu"),)):
        from pxr import Sdf, Usd, UsdGeom, Vt


        self.path = Path(path)
        if self.path.exists():
            self.path.unlink()
        self.stage = Usd.Stage.CreateNew(os.fspath(self.path))
        self.points = np.asarray(points, dtype=np.float64)
        self.counts, self.indices = counts, indices
        UsdGeom.SetStageUpAxis(self.stage, UsdGeom.Tokens.y if up_axis == "Y" else UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(self.stage, meters_per_unit)
        root = UsdGeom.Xform.Define(self.stage, "/Face")
        self.stage.SetDefaultPrim(root.GetPrim())
        self.mesh = UsdGeom.Mesh.Define(self.stage, "/Face/Head")
        self.mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(self.points.astype(np.float32)))
        self.mesh.CreateFaceVertexCountsAttr(Vt.IntArray(list(map(int, counts))))
        self.mesh.CreateFaceVertexIndicesAttr(Vt.IntArray(list(map(int, indices))))
        self.mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        # the rig is fitted on the float32 points the file actually holds
        rig = build_rig(self.points.astype(np.float32).astype(np.float64), counts, indices)
        self.rig = rig.with_(smiles={n: make_set(rig, n, mode=m) for n, m in sets})
        self.rig_path = "/Face/SmileRig"
        self.rig_prim = rigwrite.define_rig(self.stage, self.rig, self.rig_path)
        self.Sdf = Sdf

    def keypoint(self, label: str):
        return self.stage.GetPrimAtPath(f"{self.rig_path}/{label}")

    def set_mesh_point(self, index: int, value) -> None:
        from pxr import Gf

        pts = self.mesh.GetPointsAttr().Get()
        pts[index] = Gf.Vec3f(*map(float, value))
        self.mesh.GetPointsAttr().Set(pts)

    def rewrite_set(self, smile) -> None:

        rigwrite.remove_smile_set(self.rig_prim, smile.name)
        rigwrite.write_smile_set(self.rig_prim, smile, check=False)  # invalid sets on purpose

    def save(self, doc: str) -> None:
        layer = self.stage.GetRootLayer()
        layer.documentation = doc
        self.stage.Save()


def add_blend_shape(asset: Asset, smile, *, name: str | None = None, error_row: str | None = None) -> None:
    """A BlendShape under the mesh that bakes ``smile`` at the rig's bound vertices.

    offsets are mesh-local (smiling - neutral) of each vertex-bound key point;
    ``error_row`` shifts one key point's offset to seed a bake mismatch.
    """
    from usdsmile.core.frame import vectors_to_mesh

    labels = list(smile.labels)
    delta = vectors_to_mesh(smile.smiling - asset.rig.neutral(labels), asset.rig.frame)
    idx, off = [], []
    for label, d in zip(labels, delta):
        b = asset.rig.keypoints[label].binding
        if b.kind == "vertex":
            idx.append(b.vertex_indices[0])
            d = d.copy()
            if label == error_row:
                d[1] += 0.3  # mesh units (cm): a quarter of an eye width
            off.append(d)
    from usdsmile.mesh import shapes
    from usdsmile.usd import skel as skelio

    dense = np.zeros_like(asset.points)
    dense[idx] = off
    skelio.write_blend_shape(asset.stage, "/Face/Head", name or smile.name, dense, shapes.face_size(asset.rig))


# ------------------------------------------------------------------ valid assets


def valid_hero(out: Path, face) -> None:
    a = Asset(out, *face)
    a.save("Valid: the canonical face, Y-up, centimetres, one measured fapu set (knowing).")


def valid_placed(out: Path, face) -> None:
    pts, counts, idx = face
    placed = place(pts, scale=0.01, rotate_x_deg=90.0, yaw_deg=20.0, translate=(0.3, -0.2, 1.6))
    a = Asset(out, placed, counts, idx, up_axis="Z", meters_per_unit=1.0,
              sets=(("knowing", "fapu"), ("warm", "paper")))
    a.save("Valid: Z-up, metres, turned 20 degrees and moved off the origin; a fapu and a paper set.")


def valid_baked(out: Path, face) -> None:
    a = Asset(out, *face)
    add_blend_shape(a, a.rig.smiles["knowing"])
    a.save("Valid: a baked BlendShape (Smile_knowing) whose key-point offsets match the set.")


VALID: dict[str, Callable] = {"hero.usda": valid_hero, "placed_zup_metres.usda": valid_placed,
                              "baked.usda": valid_baked}


# ------------------------------------------------------------------ one defect each


def _es(asset: Asset) -> float:
    from usdsmile.core import params

    return params.face_units(asset.rig.labels, asset.rig.neutral())["ES"]


def d_no_rig(a: Asset):
    a.stage.RemovePrim(a.rig_path)
    return "the mesh is there but the SmileRig prim was never authored"


def d_untyped_rig(a: Asset):
    a.rig_prim.SetTypeName("")
    return "the rig prim lost its type (def \"SmileRig\" with no SmileRig_1 type): its key points float"


def d_unknown_type(a: Asset):
    a.stage.DefinePrim("/Face/Extra", "FooBarUnknown")
    return "a prim of type FooBarUnknown, which no registered schema defines (a missing plugin)"


def d_units_version_missing(a: Asset):
    a.rig_prim.RemoveProperty("smileSet:knowing:unitsVersion")
    return "a SmileSetAPI_1 set records no unitsVersion (which unit definitions its parameters use)"


def d_future_version(a: Asset):
    a.rig_prim.SetTypeName("SmileRig_2")
    return "the rig is a SmileRig_2, a schema version newer than this usdsmile reads"


def d_missing_keypoint(a: Asset):
    a.stage.RemovePrim(f"{a.rig_path}/LC")
    for smile in a.rig.smiles.values():  # keep the set consistent with the rig
        keep = [i for i, l in enumerate(smile.labels) if l != "LC"]
        a.rewrite_set(smile.with_(labels=tuple(smile.labels[i] for i in keep),
                                  parameters=smile.parameters[keep], smiling=smile.smiling[keep]))
    return "key point LC (left eyebrow, outer) is missing from the rig and its set"


def d_unauthored_neutral(a: Asset):
    a.keypoint("RB").RemoveProperty("neutralPosition")
    return "RB has no authored neutralPosition (a key point's position has no fallback)"


def d_missing_origin(a: Asset):
    a.stage.RemovePrim(f"{a.rig_path}/O")
    return "the origin key point O is missing"


def d_nan_keypoint(a: Asset):
    from pxr import Gf

    a.keypoint("LB").GetAttribute("neutralPosition").Set(Gf.Vec3d(float("nan"), 1.0, 0.0))
    return "LB's neutral position is NaN"


def d_origin_off(a: Asset):
    from pxr import Gf, Vt

    ld, rd = a.rig.keypoints["LD"].neutral, a.rig.keypoints["RD"].neutral
    o = 0.6 * ld + 0.4 * rd  # O bound and placed at 60/40 of the inner corners, consistently
    o_prim = a.keypoint("O")
    o_prim.GetAttribute("neutralPosition").Set(Gf.Vec3d(*map(float, o)))
    o_prim.GetAttribute("weights").Set(Vt.DoubleArray([0.6, 0.4]))
    return "O sits at 60/40 between the inner eye corners, not at their midpoint"


def d_jaw_pivot(a: Asset):
    from pxr import Gf

    lips_z = max(a.rig.keypoints[l].neutral[2] for l in ("LI", "RI", "J", "K"))
    pivot = (0.0, float(a.rig.keypoints["K"].neutral[1]), float(lips_z) + 3.0)
    a.rig_prim.GetAttribute("jawPivot").Set(Gf.Vec3d(*pivot))
    return "the jaw pivot is 3 cm in front of the lips (a hinge inside out)"


def d_upside_down(a: Asset):
    from pxr import Gf

    from usdsmile.core.frame import to_face

    flip = np.diag([1.0, -1.0, -1.0, 1.0])  # 180 degrees about X: still a rotation
    frame = flip @ a.rig.frame
    a.rig_prim.GetAttribute("faceFrame").Set(Gf.Matrix4d(*frame.reshape(16).tolist()))
    for label, kp in a.rig.keypoints.items():  # every key point re-expressed in the flipped frame
        local = kp.neutral @ a.rig.frame[:3, :3] + a.rig.frame[3, :3]
        a.keypoint(label).GetAttribute("neutralPosition").Set(
            Gf.Vec3d(*map(float, to_face(local[None], frame)[0])))
    rigwrite.remove_smile_set(a.rig_prim, "knowing")
    return "the face frame is upside down (+Y points to the chin): brows below the lips"


def d_index_out_of_range(a: Asset):
    from pxr import Vt

    a.keypoint("LA").GetAttribute("vertexIndices").Set(Vt.IntArray([5000]))
    return "LA is bound to vertex 5000 of a 468-point mesh"


def d_resculpted(a: Asset):
    from usdsmile.core.frame import vectors_to_mesh

    v = a.rig.keypoints["LI"].binding.vertex_indices[0]
    shift = vectors_to_mesh(np.array([[0.0, 0.08 * _es(a), 0.0]]), a.rig.frame)[0]
    a.set_mesh_point(v, a.points[v] + shift)
    return "the mesh was re-sculpted: LI's vertex 291 moved up 0.08 ES, the key point stayed"


def d_mesh_nan(a: Asset):
    a.set_mesh_point(1, (float("nan"), 0.0, 0.0))  # the nose tip, bound to no key point
    return "mesh point 1 (the nose tip) is NaN"


def e_asymmetric_brow(points, counts, indices):
    """Move the left outer brow's vertex 0.15 ES out and 0.1 ES up, before rigging."""
    from usdsmile.core import params
    from usdsmile.core.frame import vectors_to_mesh

    rig = build_rig(points, counts, indices)
    es = params.face_units(rig.labels, rig.neutral())["ES"]
    pts = np.array(points, dtype=np.float64)
    v = rig.keypoints["LC"].binding.vertex_indices[0]
    pts[v] += vectors_to_mesh(np.array([[0.15 * es, 0.1 * es, 0.0]]), rig.frame)[0]
    return pts


def d_asymmetric_brow(a: Asset):
    return "the left outer brow is 0.18 ES off the mirror of the right one (a warning)"


def d_custom_type(a: Asset):

    smile = a.rig.smiles["knowing"]
    rigwrite.remove_smile_set(a.rig_prim, "knowing")
    rigwrite.write_smile_set(a.rig_prim, smile.with_(name="knowng"))
    return "a set named knowng: a typo of the type id knowing (a warning; a studio's own type name would pass)"


def d_set_missing_row(a: Asset):
    smile = a.rig.smiles["knowing"]
    keep = [i for i, l in enumerate(smile.labels) if l != "K"]
    a.rewrite_set(smile.with_(labels=tuple(smile.labels[i] for i in keep),
                              parameters=smile.parameters[keep], smiling=smile.smiling[keep]))
    return "set knowing has no parameters for K"


def d_set_nan(a: Asset):
    smile = a.rig.smiles["knowing"]
    p = smile.parameters.copy()
    p[smile.labels.index("RI"), 0] = np.nan
    a.rewrite_set(smile.with_(parameters=p))
    return "set knowing: RI.x is NaN"


def d_paper_no_fallback(a: Asset):
    smile = a.rig.smiles["warm"]
    assert "J.x" in smile.paper_fallbacks, smile.paper_fallbacks
    p = smile.parameters.copy()
    for item in ("J.x", "K.x"):
        label, _, axis = item.partition(".")
        p[smile.labels.index(label), "xyz".index(axis)] = 0.0  # J and K do not move sideways
    a.rewrite_set(smile.with_(parameters=p, paper_fallbacks=tuple(
        f for f in smile.paper_fallbacks if f not in ("J.x", "K.x"))))
    return "paper-mode set warm divides by J.x = K.x = 0 (no paperFallbacks for them)"


def d_implausible(a: Asset):
    from usdsmile.core import params

    smile = a.rig.smiles["knowing"]
    p = smile.parameters.copy()
    p[smile.labels.index("LD"), 1] = 5.64  # the paper's printed LD.y
    smiling = params.apply(smile.labels, a.rig.neutral(smile.labels), p, mode=smile.mode)
    a.rewrite_set(smile.with_(parameters=p, smiling=smiling))
    return "set knowing: LD.y = 5.64, the paper's misprint, consistently applied (a warning)"


def d_rotation(a: Asset):
    smile = a.rig.smiles["knowing"]
    a.rewrite_set(smile.with_(rotation=np.array([0.0, 95.0, 0.0])))
    return "set knowing turns the head 95 degrees"


def d_no_provenance(a: Asset):
    for name in ("created", "tool"):
        a.rig_prim.RemoveProperty(f"smileSet:knowing:provenance:{name}")
    return "set knowing has no provenance:created and no provenance:tool"


def d_inconsistent(a: Asset):
    from pxr import Vt

    smile = a.rig.smiles["knowing"]
    s = smile.smiling.copy()
    s[smile.labels.index("LI"), 1] += 0.1 * _es(a)
    a.rig_prim.GetAttribute("smileSet:knowing:smilingPositions").Set(Vt.Vec3dArray.FromNumpy(s))
    return "set knowing: LI's smilingPosition is 0.1 ES off the parameters applied to the neutral face"


def d_no_metadata(a: Asset):
    a.stage.ClearMetadata("upAxis")
    a.stage.ClearMetadata("metersPerUnit")
    return "no upAxis and no metersPerUnit"


def d_no_default_prim(a: Asset):
    a.stage.ClearDefaultPrim()
    return "no defaultPrim: a reference to this file would bring nothing"


def d_bake_mismatch(a: Asset):
    add_blend_shape(a, a.rig.smiles["knowing"], error_row="LI")
    return "the baked BlendShape Smile_knowing moves LI's vertex 0.3 cm more than the set says"


def d_missing_reference(a: Asset):
    a.stage.GetPrimAtPath("/Face").GetReferences().AddReference("./no_such_layer.usda", "/Hair")
    return "a reference to a layer that does not exist"


def d_two_vertex_face(a: Asset):
    counts = list(map(int, a.counts))
    counts[0], counts[1] = counts[0] - 1, counts[1] + 1  # same index count: only face 0 is degenerate
    a.mesh.GetFaceVertexCountsAttr().Set(counts)
    return "face 0 of the mesh has 2 vertices (face 1 took its third)"


def d_two_rigs(a: Asset):
    a.Sdf.CopySpec(a.stage.GetRootLayer(), a.rig_path, a.stage.GetRootLayer(), a.rig_path + "2")
    return "a second SmileRig (/Face/SmileRig2, a copy of the first): no command knows which to use"


def d_instanced(a: Asset):
    """The face, rig and mesh as an instanceable internal reference to a class prim."""
    layer = a.stage.GetRootLayer()
    a.Sdf.CopySpec(layer, "/Face", layer, "/FaceProto")
    layer.GetPrimAtPath("/FaceProto").specifier = a.Sdf.SpecifierClass
    face = layer.GetPrimAtPath("/Face")
    for child in list(face.nameChildren):
        del face.nameChildren[child.name]
    prim = a.stage.GetPrimAtPath("/Face")
    prim.GetReferences().AddInternalReference("/FaceProto")
    prim.SetInstanceable(True)
    return "the rig comes in through an instanceable reference: USD cannot edit it there"


def _card(a: Asset, mode: str, *, bind: bool):
    """A lash card: the skin triangles around LE, lifted off the lid by 0.01 ES, as its own mesh
    with a SmileAttachment of ``mode`` (bound to the skin when ``bind``)."""
    from pxr import Sdf, UsdGeom, Vt

    from usdsmile.mesh import attach
    from usdsmile.mesh.topology import triangulate, vertex_normals
    from usdsmile.usd import attachments

    tris = triangulate(a.counts, a.indices)[0]
    le = a.rig.keypoints["LE"].binding.vertex_indices[0]
    ring = tris[(tris == le).any(axis=1)]
    used, local = np.unique(ring, return_inverse=True)
    skin = a.points.astype(np.float32).astype(np.float64)
    normals = vertex_normals(skin, tris)
    pts = (skin[used] + 0.01 * _es(a) * normals[used]).astype(np.float32)
    card = UsdGeom.Mesh.Define(a.stage, "/Face/Card")
    card.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
    card.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(ring)))
    card.CreateFaceVertexIndicesAttr(Vt.IntArray(list(map(int, local.ravel()))))
    binding = None
    if bind:
        binding = attach.bind_surface(skin, tris, pts.astype(np.float64), local.reshape(-1, 3),
                                      root_distance=0.02 * _es(a), max_distance=0.1 * _es(a))
    att = attach.Attachment("/Face/Card", "surface" if bind else "static", binding=binding)
    prim = attachments.write_attachment(a.stage, a.rig_path, "Card", att)
    prim.GetAttribute("mode").Set(mode)
    return card


def d_attachment_mode(a: Asset):
    _card(a, "glued", bind=False)
    return "a lash card's SmileAttachment has the unknown mode 'glued'"


def d_attachment_left_behind(a: Asset):
    from pxr import Vt

    card = _card(a, "surface", bind=True)
    pts = np.asarray(card.GetPointsAttr().Get()) + np.float32(0.05 * _es(a))
    card.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
    return "a surface-attached lash card was moved 0.05 ES off the lid after it was bound"


#: file -> (seeding function, rules validate must report, extra Asset options)
DEFECTS: dict[str, tuple[Callable, list[str], dict]] = {
    "no_rig.usda": (d_no_rig, ["rig-present"], {}),
    "untyped_rig.usda": (d_untyped_rig, ["rig-present"], {}),
    "unknown_prim_type.usda": (d_unknown_type, ["known-types"], {}),
    "units_version_missing.usda": (d_units_version_missing, ["schema-version"], {}),
    "future_schema_version.usda": (d_future_version, ["schema-version"], {}),
    "missing_keypoint.usda": (d_missing_keypoint, ["keypoints-complete"], {}),
    "unauthored_neutral.usda": (d_unauthored_neutral, ["keypoints-complete"], {}),
    "missing_origin.usda": (d_missing_origin, ["origin-present"], {}),
    "nan_keypoint.usda": (d_nan_keypoint, ["keypoints-finite"], {}),
    "origin_off_eye_corners.usda": (d_origin_off, ["origin-at-eye-corners"], {}),
    "upside_down_frame.usda": (d_upside_down, ["face-frame"], {}),
    "jaw_pivot_inside_out.usda": (d_jaw_pivot, ["jaw-pivot"], {}),
    "asymmetric_brow.usda": (d_asymmetric_brow, ["mirror-symmetry"], {"edit_points": e_asymmetric_brow}),
    "binding_index_out_of_range.usda": (d_index_out_of_range, ["binding-indices"], {}),
    "resculpted_mesh.usda": (d_resculpted, ["binding-drift"], {}),
    "mesh_nan.usda": (d_mesh_nan, ["mesh-finite"], {}),
    "custom_smile_type.usda": (d_custom_type, ["smile-type-known"], {}),
    "set_missing_keypoint.usda": (d_set_missing_row, ["smile-complete"], {}),
    "set_nan_parameter.usda": (d_set_nan, ["smile-finite"], {}),
    "paper_zero_denominator.usda": (d_paper_no_fallback, ["paper-denominators"],
                                    {"sets": (("warm", "paper"),)}),
    "implausible_magnitude.usda": (d_implausible, ["smile-magnitude"], {}),
    "rotation_out_of_range.usda": (d_rotation, ["smile-rotation"], {}),
    "no_provenance.usda": (d_no_provenance, ["smile-provenance"], {}),
    "inconsistent_smiling_positions.usda": (d_inconsistent, ["smile-consistent"], {}),
    "no_stage_metadata.usda": (d_no_metadata, ["stage-metadata"], {}),
    "no_default_prim.usda": (d_no_default_prim, ["default-prim"], {}),
    "bake_mismatch.usda": (d_bake_mismatch, ["bake-consistent"], {}),
    "missing_reference.usda": (d_missing_reference, ["composition"], {}),
    "two_vertex_face.usda": (d_two_vertex_face, ["mesh-finite"], {}),
    "two_rigs.usda": (d_two_rigs, ["rig-present"], {}),
    "instanced_rig.usda": (d_instanced, ["rig-present"], {}),
    "attachment_unknown_mode.usda": (d_attachment_mode, ["attachment-valid"], {}),
    "attachment_left_behind.usda": (d_attachment_left_behind, ["attachment-follows"], {}),
}

#: bad input that is not an asset at all, written as text
RAW: dict[str, tuple[str, list[str], str]] = {
    "empty_file.usda": ("", ["readable"], "an empty file"),
    "truncated.usda": ("#usda 1.0\n(\n    defaultPrim = \"Face\"\n)\n\ndef Xform \"Face\"\n{\n"
                       "    double3 xformOp:translate = (1, 2", ["readable"], "a layer cut off mid-value"),
    "not_usd.usda": ("This is a README that someone saved as .usda.\n", ["readable"],
                     "text that is not USD"),
    "empty_stage.usda": ("#usda 1.0\n(\n    metersPerUnit = 0.01\n    upAxis = \"Y\"\n)\n",
                         ["rig-present", "default-prim"], "a valid layer with no prims at all"),
}


def write_invalid(out: Path, face) -> dict:
    expected = {}
    for name, (seed, rules, options) in DEFECTS.items():
        options = dict(options)
        points = face[0]
        edit = options.pop("edit_points", None)
        if edit:  # a defect in the mesh itself, made before rigging
            points = edit(*face)
        asset = Asset(out / name, points, face[1], face[2], **options)
        why = seed(asset)
        asset.save(f"Invalid ({', '.join(rules)}): {why}.")
        expected[name] = {"rules": rules, "defect": why, "seeded_by": seed.__name__}
    for name, (text, rules, why) in RAW.items():
        (out / name).write_text(text)
        expected[name] = {"rules": rules, "defect": why, "seeded_by": "RAW"}
    return expected


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--obj", type=Path, default=None, help="the canonical face OBJ")
    parser.add_argument("--out", type=Path, default=HERE, help="folder that gets valid/ and invalid/")
    args = parser.parse_args(argv)
    import usdsmile.usd  # noqa: F401  (registers the schema)

    face = load_face(args.obj)
    (args.out / "valid").mkdir(parents=True, exist_ok=True)
    (args.out / "invalid").mkdir(parents=True, exist_ok=True)
    for name, build in VALID.items():
        build(args.out / "valid" / name, face)
    expected = write_invalid(args.out / "invalid", face)
    doc = {"format": "usdsmile.fixtures", "version": 1,
           "note": "one defect per file; rules = what usdsmile validate must report (and nothing else)",
           "files": expected}
    (args.out / "invalid" / "EXPECTED.json").write_text(json.dumps(doc, indent=2) + "\n")
    print(f"wrote {len(VALID)} valid and {len(expected)} invalid fixtures under {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
