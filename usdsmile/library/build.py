"""Measure the smile library: each FACS recipe applied to the ICT-FaceKit neutral, measured
with usdsmile's own measure path (needs pxr and a source checkout's samples/).

For each type, the recipe's ICT/ARKit shape weights (:func:`usdsmile.core.recipes.shape_weights`)
pose the skin of the rigged ICT sample (``samples/ict_face.usda``: ICT's linear model,
``neutral + sum w * expression delta``) in a layer over it; :func:`usdsmile.poses.pose_from_asset`
evaluates the key points through their bindings on both meshes, in the neutral rig's face frame,
and :func:`usdsmile.measure.measure_set` measures the ``fapu`` set with the recipe's head
rotation. ICT's eyeLook shapes move only the lids, so the pupils (bound to the eyeballs, held at
rest by the asset path) are turned about the eyeballs' centres by the recipe's gaze
(:func:`usdsmile.core.recipes.gaze`).
"""

from __future__ import annotations

import hashlib
import tempfile
from pathlib import Path

import numpy as np

from usdsmile.core import params, recipes
from usdsmile.core import rotation as euler
from usdsmile.core.errors import InputError
from usdsmile.library import FORMAT, LABEL, RIG_PATH, VERSION

ROOT = Path(__file__).resolve().parents[2]
FACE = ROOT / "samples" / "ict_face.usda"
NPZ = ROOT / "samples" / "source" / "ict" / "ict_facekit.npz"
TOOL = f"usdsmile.library {VERSION}"
PUPILS = {"LH": ("Iris left", "Sclera left"), "RH": ("Iris right", "Sclera right")}


def _need(path: Path, what: str) -> Path:
    if not Path(path).is_file():
        raise InputError(f"{what} is not there (a source checkout of usdsmile has it)", file=str(path),
                         hint="give --face and --npz")
    return Path(path)


def load_ict(npz: Path) -> dict:
    with np.load(_need(npz, "the ICT-FaceKit data")) as d:
        keep = ("neutral", "expressions", "expression_names", "eyeball_detail_names",
                "eyeball_detail_vertex_ranges")
        return {k: d[k] for k in keep}


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def pupil_offsets(data: dict, frame: np.ndarray, yaw: float, pitch: float,
                  points: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Face-frame displacement of each pupil when its eyeball turns by (yaw, pitch) about its centre
    (``points``: the face's 26,719 ICT points, default ICT's generic neutral)."""
    from usdsmile.core.frame import to_face
    from usdsmile.mesh.attach import sphere_centre

    ranges = {str(n): range(*map(int, r)) for n, r in
              zip(data["eyeball_detail_names"], data["eyeball_detail_vertex_ranges"])}
    points = data["neutral"].astype(np.float64) if points is None else points
    out = {}
    for label, (iris, sclera) in PUPILS.items():
        centre = to_face(sphere_centre(points[ranges[sclera].start:ranges[sclera].stop])[0][None], frame)[0]
        pupil = to_face(points[ranges[iris].start:ranges[iris].stop].mean(axis=0)[None], frame)[0]
        turn = euler.matrix((-pitch, yaw, 0.0), "XYZ")  # yaw about +Y, then pitch up (about -X)
        out[label] = (turn - np.eye(3)) @ (pupil - centre)
    return out


def _posed_layer(face: Path, mesh_path: str, points: np.ndarray, out: Path) -> Path:
    from pxr import Sdf, Usd, UsdGeom, Vt

    layer = Sdf.Layer.CreateNew(str(out))
    layer.subLayerPaths.append(str(face.resolve()))
    stage = Usd.Stage.Open(layer)
    UsdGeom.Mesh(stage.GetPrimAtPath(mesh_path)).GetPointsAttr().Set(
        Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(points, dtype=np.float32)))
    layer.Save()
    return out


def measure_recipes(face: Path, data: dict, type_ids, points: np.ndarray | None = None):
    """Measure the recipes ``type_ids`` on the rigged ICT face ``face`` whose neutral points (all
    26,719, ICT order) are ``points`` (default ICT's generic neutral): yields (type id, recipe,
    its shape weights, (yaw, pitch), the measured :class:`SmileSet`), after (neutral pose, rig)."""
    from usdsmile.measure import measure_set, pose_from_asset

    face = Path(face)
    names = [str(n) for n in data["expression_names"]]
    points = data["neutral"].astype(np.float64) if points is None else np.asarray(points, dtype=np.float64)
    neutral_pose, rig = pose_from_asset(face)
    yield neutral_pose, rig
    n_skin = _skin_size(face, rig.mesh)
    with tempfile.TemporaryDirectory() as tmp:
        for type_id in type_ids:
            recipe = recipes.get(type_id)
            weights = recipes.shape_weights(recipe)
            pts = points[:n_skin].copy()
            for shape, w in weights.items():
                pts = pts + w * data["expressions"][names.index(shape)][:n_skin].astype(np.float64)
            posed = _posed_layer(face, rig.mesh, pts, Path(tmp) / f"{type_id}.usdc")
            smiling = pose_from_asset(posed, reference=rig)[0]
            yaw, pitch = recipes.gaze(recipe)
            if yaw or pitch:
                moved = smiling.positions.copy()
                for label, d in pupil_offsets(data, rig.frame, yaw, pitch, points).items():
                    i = smiling.labels.index(label)
                    moved[i] = neutral_pose.positions[neutral_pose.labels.index(label)] + d
                smiling = type(smiling)(smiling.labels, moved, smiling.source)
            s = measure_set(type_id, neutral_pose, smiling, mode="fapu", rotation=np.array(recipe.head))
            yield type_id, recipe, weights, (yaw, pitch), s


def measure_library(face: Path | None = None, npz: Path | None = None) -> dict:
    """The library document: every recipe measured on the ICT neutral (see the module doc)."""
    from usdsmile.core import catalogue

    face, npz = _need(face or FACE, "the rigged ICT sample"), Path(npz or NPZ)
    data = load_ict(npz)
    names = [str(n) for n in data["expression_names"]]
    runs = measure_recipes(face, data, [t.id for t in catalogue.types()])
    neutral_pose, rig = next(runs)
    n_skin = _skin_size(face, rig.mesh)
    doc_r = recipes.document()
    bindings = repr(sorted((l, kp.binding.vertex_indices, kp.binding.weights) for l, kp in rig.keypoints.items()))
    face_digest = _digest(data["neutral"][:n_skin], np.frombuffer(bindings.encode(), dtype=np.uint8))
    sets = []
    for type_id, recipe, weights, gaze, s in runs:
        shapes_digest = _digest(*[data["expressions"][names.index(n)][:n_skin] for n in weights],
                                np.array(list(weights.values())))
        shape_text = ", ".join(f"{n}={w:g}" for n, w in weights.items())
        sets.append({
            "type": type_id, "number": catalogue.get(type_id).number, "recipe": recipe.describe(),
            "shapes": weights, "gaze": list(gaze),
            "source": (f"FACS recipe {type_id} ({recipe.describe()}) of smile_recipes v{doc_r['version']} on "
                       f"ICT-FaceKit light's neutral: {shape_text}; ICT shapes sha256:{shapes_digest}, "
                       f"face sha256:{face_digest}"),
            "notes": recipe.reasoning,
            "rotation": [float(x) for x in s.rotation],
            "parameters": [[float(c) for c in row] for row in s.parameters],
        })
    return {
        "format": FORMAT, "version": VERSION, "recipes_version": doc_r["version"],
        "created": f"{doc_r['date']}T00:00:00Z", "tool": TOOL,
        "face": {"asset": "samples/ict_face.usda", "rig": rig.path, "data": "samples/source/ict/ict_facekit.npz",
                 "sha256": face_digest, "units": "cm (face frame: O origin, +X subject's left, +Y up, +Z out)"},
        "mode": "fapu", "units_version": params.UNITS_VERSION, "rotation_order": "XYZ",
        "labels": list(neutral_pose.labels),
        "neutral": [[float(c) for c in row] for row in neutral_pose.positions],
        "sets": sets,
    }


def _skin_size(face: Path, mesh_path: str) -> int:
    from usdsmile.usd import usdio

    return len(usdio.read_mesh(usdio.open_stage(face), mesh_path).points)


def usda_text(doc: dict) -> str:
    """The library as a USD layer: a SmileRig with the neutral key points and the 32 sets."""
    from pxr import Usd, UsdGeom

    from usdsmile.library import smile_set
    from usdsmile.core.model import Binding, FaceRig, KeyPoint
    from usdsmile.usd import rigwrite

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = UsdGeom.Scope.Define(stage, RIG_PATH.rsplit("/", 1)[0])
    stage.SetDefaultPrim(root.GetPrim())
    stage.GetRootLayer().documentation = (
        f"{LABEL} v{doc['version']} (usdsmile/data/smile_library.json as USD): the ICT-FaceKit neutral's key points "
        "(face frame, cm; MIT, Copyright (c) 2020 USC Institute for Creative Technologies) and a measured fapu set "
        "per smile type. Regenerate with python -m usdsmile.library --write.")
    labels = doc["labels"]
    neutral = np.array(doc["neutral"], dtype=np.float64)
    kps = {l: KeyPoint(l, neutral[i], Binding()) for i, l in enumerate(labels)}
    smiles = {}
    for e in doc["sets"]:
        s = smile_set(e, doc)
        smiles[s.name] = s.with_(smiling=params.apply(labels, neutral, s.parameters, mode=s.mode))
    rig = FaceRig(keypoints=kps, frame=np.eye(4), path=RIG_PATH, smiles=smiles)
    rigwrite.define_rig(stage, rig, RIG_PATH)
    return stage.GetRootLayer().ExportToString()
