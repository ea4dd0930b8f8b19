#!/usr/bin/env python3
"""Build the production-style sample samples/ict_face.usda from ICT-FaceKit (MIT, see NOTICE).

    python samples/build_ict.py [--out samples/ict_face.usda]

The ICT Face Model Light (samples/source/ict/ict_facekit.npz) as a studio would ship it:
Y-up, centimetres, kind=component, every part a prim with its UVs (faceVarying ``st``) and
its quads kept as quads:

* ``Skin``: the one connected skin surface of ICT's parts 0-4 (Face, Head and Neck, Mouth
  socket, Eye sockets, which share their seam points), with a GeomSubset per part
  (family ``part``) -- split into separate meshes, the seams at the lips and lids would tear
  as soon as the skin moved;
* the other 12 parts as their own meshes (``GumsAndTongue``, ``EyeballLeft``, ...,
  ``EyelashesRight``), but ICT's ``Teeth``, which holds both rows, as two: ``UpperTeeth`` and
  ``LowerTeeth`` (the 16 teeth ICT's own ``jawOpen`` leaves still and the 16 it turns with the
  jaw; they share no points, so nothing tears) -- 14 meshes for ICT's 17 parts; an eyeball's
  origin is its centre (a sphere fitted to its sclera), so its eye prim turns about it;
* a SmileRig on the skin with the paper's 20 key points from ICT's Multi-PIE 68 landmarks,
  the pupils bound to the eyeball prims at the iris centres, and a SmileAttachment per part
  as ``usdsmile author`` proposes it (lashes, occlusion, lacrimal fluid: surface; eyeballs:
  eye; upper teeth: rigid; lower teeth: jaw), but for the eye blend meshes (rigid) and the
  gums and tongue (jaw, with ICT's own ``jawOpen`` as the jaw weights; see OVERRIDES);
* a ``duchenne`` smile set measured with usdsmile's own measure path from ICT's FACS shapes
  AU6 + AU12 (cheekSquint_L/R + mouthSmile_L/R at weight 1);
* ICT's 53 ARKit-named expression shapes as UsdSkel BlendShapes on every mesh they move (the
  skin; lashes, occlusion and lacrimal films; teeth, gums and tongue for the jaw shapes; ICT's
  eyeballs move in none: its eyeLook* shapes move the lids), sparse (the points that move more
  than 1 micron), bound rigidly to a one-joint Skeleton ``FaceSkel`` under the root, which is a
  SkelRoot. They are 6 MB of arrays, so they live in a binary sublayer beside the asset
  (``ict_face_arkit.usdc``, :func:`arkit_layer`), which the asset's root layer sublayers.

``write_asset`` also builds other ICT identities (tests/ictfaces.py).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

NPZ = HERE / "source" / "ict" / "ict_facekit.npz"
ROOT = "ICTFace"
SKIN = "Skin"
SKIN_PARTS = 5  # parts 0-4: one connected surface
DUCHENNE = ("cheekSquint_L", "cheekSquint_R", "mouthSmile_L", "mouthSmile_R")

#: the paper's key points on ICT's Multi-PIE 68 landmarks (0-based): a vertex, or the midpoint
#: of two (snapped onto the skin). +X is the subject's left: landmarks 22-26 and 42-47 are
#: the subject's left brow and eye, 54 the left lip corner.
KEYPOINT_LANDMARKS = {
    "LA": (22,), "LB": (24,), "LC": (26,), "RA": (21,), "RB": (19,), "RC": (17,),
    "LD": (42,), "LE": (43, 44), "LF": (45,), "LG": (46, 47),
    "RD": (39,), "RE": (37, 38), "RF": (36,), "RG": (40, 41),
    "LI": (54,), "RI": (48,), "J": (62,), "K": (66,),
}
#: where the sample overrides author's proposal (as ``--attach PATH=MODE`` would): ICT's eye
#: blend meshes sit at the eye corners and ICT's own lid shapes leave them where they are
#: (eyeBlink moves the lid 0.7 cm under them, them not at all), so they go with the head.
#: ICT's one gums-and-tongue mesh holds the upper gums (still in ICT's own ``jawOpen``) and
#: the lower gums and tongue (turned with the lower teeth), so it rides on the jaw with jaw
#: weights read off ``jawOpen`` (:func:`gum_jaw_weights`: 0 or 1 per point there).
OVERRIDES = {"EyeBlendLeft": "rigid", "EyeBlendRight": "rigid", "GumsAndTongue": "jaw"}
TEETH = "Teeth"
JAW_SHAPE = "jawOpen"
EYES = {"LH": ("EyeballLeft", "iris left", "sclera left"), "RH": ("EyeballRight", "iris right", "sclera right")}


def load(npz: Path = NPZ) -> dict:
    with np.load(npz) as d:
        return {k: d[k] for k in d.files}


def prim_name(part: str) -> str:
    return "".join(w[:1].upper() + w[1:] for w in part.split())


def face_points(data: dict, identity=None, expression=None) -> np.ndarray:
    """(26719, 3) float64 points: the neutral plus identity and expression deltas, each a
    {name: weight} dict (ICT's linear model)."""
    pts = data["neutral"].astype(np.float64)
    for names, deltas, table in ((identity, data["identities"], data["identity_names"]),
                                 (expression, data["expressions"], data["expression_names"])):
        for name, w in (names or {}).items():
            pts = pts + float(w) * deltas[list(table).index(name)].astype(np.float64)
    return pts


def _corners(data: dict, faces: range) -> tuple[np.ndarray, np.ndarray, slice]:
    counts = data["face_vertex_counts"]
    starts = np.r_[0, np.cumsum(counts)]
    span = slice(int(starts[faces.start]), int(starts[faces.stop]))
    return counts[faces.start:faces.stop], data["face_vertex_indices"][span], span


def parts(data: dict) -> list[dict]:
    """Mesh prims to write: name, the ICT point range, the face range, subsets."""
    vr, fr, names = data["part_vertex_ranges"], data["part_face_ranges"], data["part_names"]
    out = [{"name": SKIN, "points": range(0, int(vr[SKIN_PARTS - 1][1])),
            "faces": range(0, int(fr[SKIN_PARTS - 1][1])),
            "subsets": [(prim_name(names[i]), range(*map(int, fr[i]))) for i in range(SKIN_PARTS)]}]
    for i in range(SKIN_PARTS, len(names)):
        points, faces = range(*map(int, vr[i])), range(*map(int, fr[i]))
        if prim_name(names[i]) == TEETH:
            cut_v, cut_f = _lower_teeth(data, points, faces)
            out.append({"name": "UpperTeeth", "points": range(points.start, cut_v),
                        "faces": range(faces.start, cut_f), "subsets": []})
            out.append({"name": "LowerTeeth", "points": range(cut_v, points.stop),
                        "faces": range(cut_f, faces.stop), "subsets": []})
            continue
        out.append({"name": prim_name(names[i]), "points": points, "faces": faces, "subsets": []})
    return out


def _jaw_delta(data: dict) -> np.ndarray:
    return data["expressions"][list(data["expression_names"]).index(JAW_SHAPE)].astype(np.float64)


def _lower_teeth(data: dict, points: range, faces: range) -> tuple[int, int]:
    """(first point, first polygon) of the lower row in ICT's Teeth part: ICT stores the 16
    upper teeth first, then the 16 lower ones its ``jawOpen`` turns (checked here)."""
    moves = np.linalg.norm(_jaw_delta(data)[points.start:points.stop], axis=1) > 1e-3
    cut_v = points.start + int(np.argmax(moves))
    counts, idx, _ = _corners(data, faces)
    first = idx[np.r_[0, np.cumsum(counts)[:-1]]]
    cut_f = faces.start + int(np.argmax(first >= cut_v))
    lower = np.repeat(np.arange(faces.start, faces.stop) >= cut_f, counts)
    if moves[: cut_v - points.start].any() or not moves[cut_v - points.start:].all() \
            or np.any((idx >= cut_v) != lower):
        raise ValueError("ICT's Teeth part is not an upper row followed by a lower row")
    return cut_v, cut_f


def gum_jaw_weights(data: dict, gums: range, lower_teeth: range) -> np.ndarray:
    """(m,) jaw weights of the gums and tongue: how much of the lower teeth's rigid motion in
    ICT's ``jawOpen`` each point makes on ICT's generic neutral, where the kit defines its
    shapes (least squares, in [0, 1], to 0.001; ICT's own are 0 for the upper gums, 0.99-1 for
    the lower gums and the tongue); every identity gets the same weights."""
    from usdsmile.mesh.attach import rigid_fit

    delta, points = _jaw_delta(data), data["neutral"].astype(np.float64)
    teeth = points[lower_teeth.start:lower_teeth.stop]
    r, t = rigid_fit(teeth, teeth + delta[lower_teeth.start:lower_teeth.stop])
    p = points[gums.start:gums.stop]
    rigid = p @ r.T + t - p
    got = delta[gums.start:gums.stop]
    w = (got * rigid).sum(axis=1) / np.maximum((rigid * rigid).sum(axis=1), 1e-300)
    return np.round(np.clip(w, 0.0, 1.0), 3)


def eye_centres(data: dict, points: np.ndarray) -> dict[str, np.ndarray]:
    """Eyeball prim name -> centre (a sphere fitted to its sclera)."""
    from usdsmile.mesh.attach import sphere_centre

    detail = {str(n).lower(): range(*map(int, r)) for n, r in
              zip(data["eyeball_detail_names"], data["eyeball_detail_vertex_ranges"])}
    out = {}
    for prim, _, sclera in EYES.values():
        out[prim] = sphere_centre(points[detail[_detail_key(detail, sclera)]])[0]
    return out


def _detail_key(detail: dict, want: str) -> str:
    key = want.replace(" ", "")
    for name in detail:
        if name.replace(" ", "").replace("_", "") == key:
            return name
    raise KeyError(f"{want} not in {sorted(detail)}")


def iris_centres(data: dict, points: np.ndarray) -> dict[str, np.ndarray]:
    detail = {str(n).lower(): range(*map(int, r)) for n, r in
              zip(data["eyeball_detail_names"], data["eyeball_detail_vertex_ranges"])}
    return {label: points[detail[_detail_key(detail, iris)]].mean(axis=0) for label, (_, iris, _) in EYES.items()}


def arkit_layer(path) -> Path:
    """The binary sublayer holding the ARKit BlendShapes of the asset at ``path``."""
    path = Path(path)
    return path.with_name(f"{path.stem}_arkit.usdc")


def write_asset(path, data: dict, points: np.ndarray, *, smile_points: np.ndarray | None = None,
                notes: str = "", doc: str = "", blendshapes: bool = False) -> Path:
    """Write a rigged ICT face with ``points`` (26719, 3) to ``path``; with ``smile_points``
    (the same face smiling) a ``duchenne`` set measured from the two poses; with
    ``blendshapes`` ICT's expression shapes as UsdSkel BlendShapes (in :func:`arkit_layer`)."""
    from pxr import Gf, Kind, Sdf, Usd, UsdGeom, Vt

    from usdsmile import author
    from usdsmile.core.atomic import export_layer
    from usdsmile.core.frame import to_face
    from usdsmile.core.keypoints_io import KeyPointTable
    from usdsmile.core.model import Binding, KeyPoint
    from usdsmile.mesh import attach, shapes
    from usdsmile.usd import attachments, rigwrite, spaces, usdio

    path = Path(path)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = UsdGeom.Xform.Define(stage, f"/{ROOT}")
    if blendshapes:  # UsdSkel reads bindings only below a SkelRoot (an Xformable: the transform is kept)
        root.GetPrim().SetTypeName("SkelRoot")
    stage.SetDefaultPrim(root.GetPrim())
    Usd.ModelAPI(root).SetKind(Kind.Tokens.component)
    Usd.ModelAPI(root).SetAssetName(ROOT)
    stage.GetRootLayer().documentation = doc or (
        "usdsmile production-style sample: ICT-FaceKit light (MIT, Copyright (c) 2020 USC Institute "
        "for Creative Technologies; see samples/NOTICE), all parts, rigged; built by samples/build_ict.py.")
    centres = eye_centres(data, points)
    uv = data["uv"]
    for part in parts(data):
        counts, idx, span = _corners(data, part["faces"])
        first = part["points"].start
        local = points[part["points"].start:part["points"].stop]
        mesh = UsdGeom.Mesh.Define(stage, f"/{ROOT}/{part['name']}")
        if part["name"] in centres:  # the eye prim turns about its origin: the eyeball's centre
            mesh.AddTranslateOp().Set(Gf.Vec3d(*map(float, centres[part["name"]])))
            local = local - centres[part["name"]]
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(local, dtype=np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(counts, dtype=np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(idx - first, dtype=np.int32)))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
        lo, hi = local.min(axis=0), local.max(axis=0)
        mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))
        uv_idx = data["face_uv_indices"][span]
        used, compact = np.unique(uv_idx, return_inverse=True)
        st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                     UsdGeom.Tokens.faceVarying)
        st.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(uv[used], dtype=np.float32)))
        st.SetIndices(Vt.IntArray.FromNumpy(compact.astype(np.int32)))
        for sub_name, faces in part["subsets"]:
            UsdGeom.Subset.CreateGeomSubset(mesh, sub_name, UsdGeom.Tokens.face,
                                            Vt.IntArray(list(range(faces.start - part["faces"].start,
                                                                   faces.stop - part["faces"].start))),
                                            "part", UsdGeom.Tokens.partition)
    # the rig: key points from the landmarks, pupils on the eyeballs
    skin_path = f"/{ROOT}/{SKIN}"
    skin = usdio.read_mesh(stage, skin_path)
    lm = data["landmarks68"]
    table = KeyPointTable(file="<ICT landmarks68>",
                          vertices={l: int(lm[v[0]]) for l, v in KEYPOINT_LANDMARKS.items() if len(v) == 1},
                          positions={l: skin.points[[int(lm[i]) for i in v]].mean(axis=0)
                                     for l, v in KEYPOINT_LANDMARKS.items() if len(v) == 2})
    table.vertices.update(LH=None, RH=None)
    rig = author.build_rig(skin, table)
    keypoints = dict(rig.keypoints)
    for label, iris in iris_centres(data, points).items():
        keypoints[label] = KeyPoint(label, to_face(iris[None], rig.frame)[0],
                                    Binding("eye", eye=f"/{ROOT}/{EYES[label][0]}"))
    rig = rig.with_(keypoints=keypoints, file=str(path), path=f"/{ROOT}/SmileRig")
    rigwrite.define_rig(stage, rig, rig.path)
    # attachments, as author proposes them
    size = shapes.face_size(rig)
    lip_y = float(np.mean([rig.keypoints[l].neutral[1] for l in ("J", "K")]))
    cache = spaces.xform_cache()
    by_name = {part["name"]: part for part in parts(data)}
    for part in parts(data)[1:]:
        mesh_path = f"/{ROOT}/{part['name']}"
        _, pts = attachments.skin_space_points(stage, rig, mesh_path, topology=False, cache=cache)
        mode, key_point, _ = attach.propose(part["name"], to_face(pts, rig.frame), eye_separation=size, lip_y=lip_y)
        mode = OVERRIDES.get(part["name"], mode)
        weights = (gum_jaw_weights(data, part["points"], by_name["LowerTeeth"]["points"])
                   if part["name"] == "GumsAndTongue" else None)
        att = attachments.bind(stage, rig, mesh_path, mode, key_point, skin=skin, face_size=size, cache=cache,
                               jaw_weights=weights)
        attachments.write_attachment(stage, rig.path, attachments.attachment_name(rig, mesh_path), att)
    layer = stage.GetRootLayer()
    if blendshapes:
        _write_blendshapes(arkit_layer(path), stage, data)
        layer = Sdf.Layer.CreateAnonymous(".usda")  # the link, on a copy no stage recomposes
        layer.TransferContent(stage.GetRootLayer())
        layer.subLayerPaths.append(f"./{arkit_layer(path).name}")
    export_layer(layer, path)
    if smile_points is not None:
        _measure_duchenne(path, data, smile_points, notes)
    return path


def _write_blendshapes(out: Path, stage, data: dict) -> None:
    """ICT's expression shapes as BlendShapes on the meshes they move, and the Skeleton they
    are bound to, into a new binary layer ``out`` (the root layer already sublayers it)."""
    from pxr import Sdf, Usd

    from usdsmile.core.atomic import export_layer
    from usdsmile.usd import blendshapes

    layer = Sdf.Layer.CreateAnonymous(".usdc")
    # the shapes are composed over the asset while they are written; write_asset adds the link
    stage.GetRootLayer().subLayerPaths.append(layer.identifier)
    try:
        with Usd.EditContext(stage, layer):
            names = [str(n) for n in data["expression_names"]]
            moved = []
            for part in parts(data):
                deltas = data["expressions"][:, part["points"].start:part["points"].stop]
                mesh = f"/{ROOT}/{part['name']}"
                if blendshapes.write_shapes(stage, mesh, dict(zip(names, deltas))):
                    moved.append(mesh)
            blendshapes.bind_to_skeleton(stage, f"/{ROOT}", moved)
    finally:
        stage.GetRootLayer().subLayerPaths.clear()
    layer.documentation = ("ICT-FaceKit's 53 expression shapes (ARKit names) as UsdSkel BlendShapes of "
                           f"{out.stem.removesuffix('_arkit')}.usda; built by samples/build_ict.py (MIT, see samples/NOTICE).")
    export_layer(layer, out)


def _measure_duchenne(path: Path, data: dict, smile_points: np.ndarray, notes: str) -> None:
    """Measure the set from the asset and a copy of it with the smiling points, through
    usdsmile's measure path (the key points' own bindings on both meshes)."""
    from pxr import Sdf, Usd, UsdGeom, Vt

    from usdsmile.core.model import Provenance
    from usdsmile.measure import fit_to, load_poses, measure_set
    from usdsmile.usd import rigwrite, usdio
    from usdsmile.usd.edit import editing

    with tempfile.TemporaryDirectory() as tmp:
        smiling = Path(tmp) / "smiling.usda"
        layer = Sdf.Layer.CreateAnonymous(".usda")
        layer.TransferContent(Sdf.Layer.FindOrOpen(str(path)))  # the asset's own layer stays clean
        layer.subLayerPaths.clear()  # the ARKit shapes: not needed to measure, and relative to the asset
        stage = Usd.Stage.Open(layer)
        skin = parts(data)[0]["points"]
        UsdGeom.Mesh(stage.GetPrimAtPath(f"/{ROOT}/{SKIN}")).GetPointsAttr().Set(
            Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(smile_points[skin.start:skin.stop], dtype=np.float32)))
        stage.GetRootLayer().Export(str(smiling))
        neutral_pose, smiling_pose = load_poses(path, smiling)
        smile = measure_set("duchenne", neutral_pose, smiling_pose, mode="fapu", notes=notes or (
            "Duchenne (felt) smile, FACS AU6 + AU12: ICT-FaceKit's cheekSquint_L/R + mouthSmile_L/R at weight 1, "
            "measured from the ICT neutral and that expression."))
    smile = smile.with_(provenance=Provenance(
        "measured", "ICT-FaceKit expressions cheekSquint_L/R + mouthSmile_L/R (AU6 + AU12) at weight 1",
        smile.provenance.created, smile.provenance.tool, smile.provenance.notes))
    with editing(path) as edit:
        rig = usdio.read_rig(edit.stage)
        rigwrite.write_smile_set(edit.stage.GetPrimAtPath(rig.path), fit_to(rig, smile))


def build(out: Path, npz: Path = NPZ) -> Path:
    data = load(npz)
    neutral = face_points(data)
    smiling = face_points(data, expression={n: 1.0 for n in DUCHENNE})
    return write_asset(out, data, neutral, smile_points=smiling, blendshapes=True)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=HERE / "ict_face.usda")
    p.add_argument("--npz", type=Path, default=NPZ)
    args = p.parse_args(argv)
    print(build(args.out, args.npz))
    return 0


if __name__ == "__main__":
    sys.exit(main())
