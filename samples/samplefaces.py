"""Build face assets from MediaPipe's canonical face: the samples, test and bench meshes.

Sample-building code: not part of the installed package (tests and samples/build_samples.py
import it from samples/).

The 468-vertex canonical face (Apache-2.0, see samples/NOTICE) is opened at the
eyes and the mouth, Loop-subdivided (the first 468 vertices stay the key-point
vertices), optionally warped to other proportions and written as a rigged USD
asset in a chosen up-axis, unit and placement.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usdsmile.author import build_rig, topology_profile
from usdsmile.core import frame as face_frame
from usdsmile.core.model import Binding, FaceRig, KeyPoint
from usdsmile.mesh import holes, subdivision, topology
from usdsmile.mesh.obj import read_obj
from usdsmile.mesh.topology import _as_points
from usdsmile.usd.usdio import MeshData

REPO = Path(__file__).resolve().parent.parent


def source_obj() -> Path:
    """The canonical face OBJ shipped in samples/source/ (see samples/NOTICE)."""
    return REPO / "samples" / "source" / "mediapipe_canonical_face.obj"


@dataclass(frozen=True)
class FaceMesh:
    points: np.ndarray  # (n, 3) face-frame-ish canonical coordinates (cm, Y up)
    triangles: np.ndarray  # (t, 3)
    uvs: np.ndarray | None  # (n, 2) per-vertex


def canonical_face(levels: int = 2, *, obj: str | os.PathLike | None = None) -> FaceMesh:
    """The opened, subdivided canonical face (cm, +X subject's left, +Y up, +Z out)."""
    mesh = read_obj(obj or source_obj())
    tris, _ = topology.triangulate(mesh.face_vertex_counts, mesh.face_vertex_indices)
    tris = holes.open_mediapipe_face(mesh.points, tris)
    uv = None
    if mesh.uvs is not None:  # MediaPipe's UVs are per vertex: gather one per point
        uv = np.zeros((len(mesh.points), 2))
        uv[mesh.face_vertex_indices] = mesh.uvs
    pts, new_tris = subdivision.loop_subdivide(mesh.points, tris, levels)
    if uv is not None:
        uv3 = np.c_[uv, np.zeros(len(uv))]
        uv = subdivision.loop_subdivide(uv3, tris, levels, smooth=False)[0][:, :2]
    return FaceMesh(pts, new_tris, uv)


@dataclass(frozen=True)
class Placement:
    """How an asset stores the face: up axis, metres per unit, where it stands."""

    up_axis: str = "Y"
    meters_per_unit: float = 0.01
    translate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotate_z_deg: float = 0.0  # turn about the stage's up axis (on the parent xform)

    def to_local(self, points_cm: np.ndarray) -> np.ndarray:
        """Canonical cm Y-up points into the mesh-local space of this placement."""
        p = np.asarray(points_cm, dtype=np.float64) * (0.01 / self.meters_per_unit)
        if self.up_axis == "Z":  # face up (+Y) -> +Z, out of the face (+Z) -> -Y
            p = np.c_[p[:, 0], -p[:, 2], p[:, 1]]
        return p


HERO = dict(jaw_width=1.0, eye_narrow=0.0, face_length=1.0)
VILLAIN = dict(jaw_width=1.3, eye_narrow=0.18, face_length=1.22)


def write_face_asset(path: str | os.PathLike, face: FaceMesh, *, name: str = "Face",
                     placement: Placement = Placement(), eyes: bool = False,
                     doc: str = "", rig: bool = True) -> FaceRig | None:
    """Write a rigged face asset (mesh + SmileRig, optional eye prims) to ``path``."""
    from pxr import Gf, Kind, Sdf, Usd, UsdGeom, Vt

    from usdsmile.usd import rigwrite

    local = placement.to_local(face.points)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, placement.up_axis)
    UsdGeom.SetStageMetersPerUnit(stage, placement.meters_per_unit)
    root = UsdGeom.Xform.Define(stage, f"/{name}")
    stage.SetDefaultPrim(root.GetPrim())
    Usd.ModelAPI(root).SetKind(Kind.Tokens.component)
    Usd.ModelAPI(root).SetAssetName(name)
    if doc:
        stage.GetRootLayer().documentation = doc
    if any(placement.translate) or placement.rotate_z_deg:
        xf = UsdGeom.Xformable(root)
        xf.AddTranslateOp().Set(Gf.Vec3d(*placement.translate))
        axis = "Z" if placement.up_axis == "Z" else "Y"
        op = xf.AddRotateZOp() if axis == "Z" else xf.AddRotateYOp()
        op.Set(placement.rotate_z_deg)
    mesh = UsdGeom.Mesh.Define(stage, f"/{name}/Face")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(local.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(face.triangles), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(face.triangles.astype(np.int32).ravel()))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    lo, hi = local.min(axis=0), local.max(axis=0)
    mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*lo), Gf.Vec3f(*hi)]))
    if face.uvs is not None:
        st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                     UsdGeom.Tokens.vertex)
        st.Set(Vt.Vec2fArray.FromNumpy(face.uvs.astype(np.float32)))
    from usdsmile.core.atomic import export_layer

    if not rig:
        export_layer(stage.GetRootLayer(), path)
        return None
    data = MeshData(str(mesh.GetPath()), np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64),
                    np.full(len(face.triangles), 3), face.triangles.ravel())
    face_rig = build_rig(data, topology_profile("mediapipe468"), binding_profile="mediapipe468")
    if eyes:
        face_rig = _add_eyes(stage, name, face_rig, placement)
    rigwrite.define_rig(stage, face_rig, f"/{name}/SmileRig")
    export_layer(stage.GetRootLayer(), path)
    return face_rig.with_(path=f"/{name}/SmileRig", file=str(path))


def _add_eyes(stage, name: str, rig: FaceRig, placement: Placement) -> FaceRig:
    """Eyeballs as Xform + Sphere prims behind each eye opening; pupils bound to them."""
    from pxr import Gf, UsdGeom

    keypoints = dict(rig.keypoints)
    for side, label, prim_name in (("L", "LH", "LeftEye"), ("R", "RH", "RightEye")):
        lids = np.array([rig.keypoints[f"{side}{c}"].neutral for c in "DEFG"])
        centre = lids.mean(axis=0)
        radius = 0.45 * abs(rig.keypoints[f"{side}F"].neutral[0] - rig.keypoints[f"{side}D"].neutral[0])
        ball = centre - np.array([0.0, 0.0, 0.85 * radius])
        pupil = ball + np.array([0.0, 0.0, radius])
        ball_local = face_frame.to_mesh(ball[None], rig.frame)[0]
        eye = UsdGeom.Xform.Define(stage, f"/{name}/{prim_name}")
        eye.AddTranslateOp().Set(Gf.Vec3d(*ball_local))
        eye.AddOrientOp().Set(Gf.Quatf(1, 0, 0, 0))
        sphere = UsdGeom.Sphere.Define(stage, f"/{name}/{prim_name}/Ball")
        sphere.CreateRadiusAttr(float(radius))
        sphere.CreateExtentAttr([Gf.Vec3f(-radius), Gf.Vec3f(radius)])
        keypoints[label] = KeyPoint(label, pupil, Binding("eye", eye=str(eye.GetPath())))
    return rig.with_(keypoints=keypoints)


# --------------------------------------------------------------------------- proportion warps


def _softplus(x: np.ndarray) -> np.ndarray:
    return np.logaddexp(0.0, x)


def reshape_face(points: np.ndarray, *, jaw_width: float = 1.0, eye_narrow: float = 0.0,
                 face_length: float = 1.0) -> np.ndarray:
    """Smooth, monotone proportion warp of a face given in the face frame.

    points : (n, 3) float64, face frame (origin between the inner eye corners, +x subject's
    left, +y up, +z out of the face).  Lengths of the blends are fractions of the points'
    height, so the warp is scale-invariant.

    * ``face_length`` (> 0): vertical stretch of everything below the eye line, blended in
      smoothly (dy'/dy = 1 + (face_length - 1) * s(y), s a logistic step) -- 1 keeps it.
    * ``jaw_width`` (> 0): horizontal scale of the lower face, blended from 1 at the nose
      to ``jaw_width`` at the jaw (x' = x * (1 + (jaw_width - 1) * s(y))).
    * ``eye_narrow`` (in [0, 1)): pulls the middle of the face in horizontally around the
      eye line (eyes closer together) with a Gaussian falloff so the outline stays;
      dx'/dx >= 1 - eye_narrow > 0.

    Every factor keeps the map's Jacobian determinant positive, so small triangles do not flip.
    Returns new (n, 3) points.
    """
    pts = _as_points(points).copy()
    if not (jaw_width > 0 and face_length > 0 and 0 <= eye_narrow < 1):
        raise ValueError(
            f"need jaw_width > 0, face_length > 0, 0 <= eye_narrow < 1; got "
            f"{jaw_width}, {face_length}, {eye_narrow}")
    if len(pts) == 0:
        return pts
    height = float(np.ptp(pts[:, 1])) or 1.0
    width = float(np.ptp(pts[:, 0])) or 1.0
    x, y = pts[:, 0].copy(), pts[:, 1].copy()
    # eye_narrow first, on the original heights
    if eye_narrow:
        sy = 0.12 * height
        sx = 0.3 * width
        pts[:, 0] = x * (1.0 - eye_narrow * np.exp(-(y / sy) ** 2) * np.exp(-(x / sx) ** 2))
    if jaw_width != 1.0:
        y0, w = -0.3 * height, 0.08 * height
        s = 1.0 / (1.0 + np.exp(np.clip((y - y0) / w, -60, 60)))
        pts[:, 0] = pts[:, 0] * (1.0 + (jaw_width - 1.0) * s)
    if face_length != 1.0:
        w = 0.06 * height
        # integral of the logistic step 1/(1+exp(t/w)) from 0 to y
        ramp = y - w * (_softplus(y / w) - np.log(2.0))
        pts[:, 1] = y + (face_length - 1.0) * ramp
    return pts
