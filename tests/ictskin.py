"""ICT-FaceKit skins for the anatomy tests (tests/test_anatomy.py), built at test time from
samples/source/ict/ict_facekit.npz (MIT, see samples/NOTICE): a skin mesh (the kit's parts 0-4, quads) and two eyeballs (parts 7/8) under
eye prims at their centres, rigged with the paper's 20 key points at the kit's Multi-PIE
landmarks, for any identity (weights in standard deviations of the identity modes).

Also: ICT's own Duchenne smile (FACS AU6 + AU12 = cheekSquint_L/R + mouthSmile_L/R) as a
delta, the kit's jaw-line points, and the smile measured from it on a rig.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

_SAMPLES = Path(__file__).resolve().parents[1] / "samples"
if str(_SAMPLES) not in sys.path:
    sys.path.insert(0, str(_SAMPLES))
# one definition of the ICT data's path, its Duchenne shapes and the key points' landmarks
from build_ict import DUCHENNE, NPZ  # noqa: E402
from build_ict import KEYPOINT_LANDMARKS as LANDMARKS  # noqa: E402

SKIN_POINTS, SKIN_FACES = 14062, 14034
EYES = {"L": (21451, 23021), "R": (23021, 24591)}  # sclera + iris point ranges [start, stop)
PUPIL_VERTEX = {"L": 21451, "R": 23021}  # the cornea's apex (the sclera sphere's front pole)


@lru_cache(maxsize=1)
def kit() -> dict:
    with np.load(NPZ) as d:
        return {k: d[k] for k in d.files}


def points(identity=()) -> np.ndarray:
    """(26719, 3) float64: neutral + sum_i w_i identity_i (w in standard deviations)."""
    d = kit()
    p = d["neutral"].astype(np.float64)
    for i, w in enumerate(identity):
        p = p + float(w) * d["identities"][i]
    return p


def expression(names=DUCHENNE, weight: float = 1.0) -> np.ndarray:
    d = kit()
    names_all = list(d["expression_names"])
    return weight * sum(d["expressions"][names_all.index(n)].astype(np.float64) for n in names)


def skin_topology() -> tuple[np.ndarray, np.ndarray]:
    d = kit()
    counts = d["face_vertex_counts"][:SKIN_FACES]
    idx = d["face_vertex_indices"][: int(counts.sum())]
    return counts, idx


def skin_triangles() -> np.ndarray:
    from usdsmile.mesh.topology import triangulate

    counts, idx = skin_topology()
    return triangulate(counts, idx)[0]


def jaw_points() -> np.ndarray:
    """The kit's jaw-line points (both sides) and the chin (Multi-PIE 8): skin point indices."""
    d = kit()
    return np.unique(np.r_[d["jawline_right"], d["jawline_left"], d["landmarks68"][8]])


def lip_corners() -> np.ndarray:
    d = kit()
    return d["landmarks68"][[48, 54]]


def fit_sphere(p: np.ndarray) -> tuple[np.ndarray, float]:
    a = np.c_[2 * p, np.ones(len(p))]
    b = (p ** 2).sum(1)
    x = np.linalg.lstsq(a, b, rcond=None)[0]
    c = x[:3]
    return c, float(np.sqrt(x[3] + c @ c))


@dataclass
class ICTFace:
    path: Path
    points: np.ndarray  # (26719, 3) all parts, cm, Y up (= the skin mesh's local space)
    skin: str  # prim paths
    eyes: dict  # side -> (prim path, centre (3,), radius)


def keypoint_positions(p: np.ndarray) -> dict[str, np.ndarray]:
    lm = kit()["landmarks68"]
    return {label: p[lm[list(ids)]].mean(axis=0) for label, ids in LANDMARKS.items()}


def write_face(path, identity=(), *, name: str = "ICT") -> ICTFace:
    """A rigged ICT face asset (Y-up cm): /NAME/Skin, /NAME/LeftEye/Eyeball, /NAME/RightEye/Eyeball."""
    from pxr import Gf, Kind, Usd, UsdGeom, Vt

    from usdsmile.author import build_rig
    from usdsmile.core.frame import to_face
    from usdsmile.core.keypoints_io import KeyPointTable
    from usdsmile.usd import usdio
    from usdsmile.core.model import Binding, KeyPoint
    from usdsmile.usd.usdio import MeshData

    d = kit()
    p = points(identity)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = UsdGeom.Xform.Define(stage, f"/{name}")
    stage.SetDefaultPrim(root.GetPrim())
    Usd.ModelAPI(root).SetKind(Kind.Tokens.component)
    counts, idx = skin_topology()
    skin = UsdGeom.Mesh.Define(stage, f"/{name}/Skin")
    skin.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(p[:SKIN_POINTS].astype(np.float32)))
    skin.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts.astype(np.int32)))
    skin.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(idx.astype(np.int32)))
    skin.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    eyes = {}
    fvc, fvi = d["face_vertex_counts"], d["face_vertex_indices"]
    starts = np.r_[0, np.cumsum(fvc)]
    for side, prim_name in (("L", "LeftEye"), ("R", "RightEye")):
        lo, hi = EYES[side]
        sclera = p[lo:lo + 770]
        centre, radius = fit_sphere(sclera)
        xf = UsdGeom.Xform.Define(stage, f"/{name}/{prim_name}")
        xf.AddTranslateOp().Set(Gf.Vec3d(*centre))
        ball = UsdGeom.Mesh.Define(stage, f"/{name}/{prim_name}/Eyeball")
        ball.CreatePointsAttr(Vt.Vec3fArray.FromNumpy((p[lo:hi] - centre).astype(np.float32)))
        faces = np.nonzero((fvi[starts[:-1]] >= lo) & (fvi[starts[:-1]] < hi))[0]
        cc = fvc[faces]
        ii = np.concatenate([fvi[starts[f]:starts[f + 1]] for f in faces]) - lo
        ball.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(cc.astype(np.int32)))
        ball.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(ii.astype(np.int32)))
        eyes[side] = (f"/{name}/{prim_name}", centre, radius)
    mesh = MeshData(f"/{name}/Skin", p[:SKIN_POINTS], counts, idx)
    table = KeyPointTable(file="<ict landmarks>", positions=keypoint_positions(p[:SKIN_POINTS]),
                          vertices={"LH": None, "RH": None})
    rig = build_rig(mesh, table)
    kps = dict(rig.keypoints)
    for side in "LR":
        pupil = to_face(p[PUPIL_VERTEX[side]][None], rig.frame)[0]
        kps[f"{side}H"] = KeyPoint(f"{side}H", pupil, Binding("eye", eye=eyes[side][0]))
    rig = rig.with_(keypoints=kps)
    from usdsmile.usd import rigwrite

    rigwrite.define_rig(stage, rig, f"/{name}/SmileRig")
    stage.GetRootLayer().Export(str(path))
    return ICTFace(Path(path), p, f"/{name}/Skin", eyes)


def measured_duchenne(face_path, name: str = "duchenne", weight: float = 1.0):
    """ICT's own AU6 + AU12, measured (fapu) on the face at ``face_path`` from its skin moved by
    the kit's expression deltas; returns the SmileSet (not written)."""
    from usdsmile.core.frame import to_face
    from usdsmile.measure import Pose, measure_set
    from usdsmile.usd import usdio

    stage = usdio.open_stage(face_path)
    rig = usdio.read_rig(stage)
    mesh = usdio.read_mesh(stage, rig.mesh)
    smiled = mesh.points + expression(weight=weight)[:SKIN_POINTS]
    labels = rig.labels
    local = []
    for label in labels:
        b = rig.keypoints[label].binding
        local.append(b.position(smiled) if b.on_mesh else rig.keypoints[label].neutral @ rig.frame[:3, :3] + rig.frame[3, :3])
    neutral = Pose(labels, rig.neutral(labels), str(face_path))
    smiling = Pose(labels, to_face(np.array(local), rig.frame), str(face_path))
    return measure_set(name, neutral, smiling, mode="fapu")
