"""``usdsmile bake``: animate a face asset's smile sets on a timeline.

Three outputs, one motion (:func:`motion`): the smile's mesh offsets (from
:func:`usdsmile.shapes.mesh_offsets`, as transfer and inspect compute them)
weighted by the timing envelopes of :mod:`usdsmile.timing`, the head rotation of
the set turned about a pivot (O by default) and slerped from identity by the same
weight, and the pupils' gaze (eye prims bound ``eye`` turn toward the smiling
pupil positions).

* ``skel`` (default): UsdSkel. The asset's root prim becomes a SkelRoot; a
  BlendShape per smile on the mesh; a Skeleton ``<root>/SmileSkel`` with one joint
  ``head`` resting at the pivot; the mesh rigidly bound to it; a SkelAnimation
  ``<root>/SmileSkel/SmileAnim`` with time-sampled ``blendShapeWeights`` and
  ``rotations``.
* ``points``: time-sampled ``points`` and ``extent`` on the mesh and a head
  rotation (``xformOp:orient:smileHead`` about ``xformOp:translate:smilePivot``)
  appended to the mesh's xform ops.
* ``keypoints``: the key points' face-frame trajectories and the head rotation
  per frame, as JSON and CSV.

In both USD modes the eye prims get the head rotation prepended to their xform
ops (in their parent's space) and the gaze (``xformOp:orient:smileGaze``)
appended (in their own space, about their origin: the eyeball's centre). The
animation goes into a new layer that sublayers the asset (``<stem>.bake.usda``
beside it, or ``-o``); the asset is never rewritten, and nothing is written if
anything fails.
"""

from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import atomic, catalogue, shapes, skelio, timing, usdio
from . import frame as face_frame
from . import rotation as euler
from .edit import editing, same_file
from .errors import AssetError, UsageError
from .model import ORIGIN, FaceRig

MODES = ("skel", "points", "keypoints")
DEFAULT_FPS = 24.0
BAKE_SUFFIX = ".bake"
PIVOT_OP, HEAD_OP, GAZE_OP = "smilePivot", "smileHead", "smileGaze"
KEYPOINTS_FORMAT = "usdsmile.keypoints"
KEYPOINTS_VERSION = 1
#: a transform between spaces must be a rotation times a uniform scale to this precision.
RIGID_TOL = 1e-6


@dataclass
class BakeResult:
    asset: str
    mode: str
    fps: float
    frames: tuple[int, int]
    written: list[str] = field(default_factory=list)
    segments: list[dict] = field(default_factory=list)
    moving_points: dict[str, int] = field(default_factory=dict)
    pivot: list[float] = field(default_factory=list)  # face frame
    eyes: list[str] = field(default_factory=list)
    prims: dict[str, str] = field(default_factory=dict)  # role -> prim path

    def to_json(self) -> dict:
        return {"asset": self.asset, "mode": self.mode, "fps": self.fps,
                "frames": list(self.frames), "written": self.written, "segments": self.segments,
                "moving_points": self.moving_points, "pivot": self.pivot, "eyes": self.eyes,
                "prims": self.prims}


def default_output(asset: str | os.PathLike, mode: str = "skel") -> Path:
    """``<stem>.bake.usda`` beside the asset (``<stem>.bake.json`` for keypoints)."""
    asset = Path(asset)
    return asset.with_name(f"{asset.stem}{BAKE_SUFFIX}{'.json' if mode == 'keypoints' else '.usda'}")


# ---------------------------------------------------------------- pure motion


@dataclass(frozen=True)
class Motion:
    """Everything that moves, per frame of ``timeline`` (face frame, no USD)."""

    timeline: timing.Timeline
    head: np.ndarray  # (f, 3, 3) column-vector rotations about the pivot
    labels: tuple[str, ...]
    keypoints: np.ndarray  # (f, k, 3) face-frame positions, head rotation removed
    smiling: dict  # smile -> label -> (3,)


def parse_pivot(text: str | None, rig: FaceRig) -> np.ndarray:
    """``O`` (default), a key-point label (its neutral position) or ``x,y,z`` in the face frame."""
    text = (text or ORIGIN).strip()
    if text == ORIGIN:
        return np.zeros(3)
    if text in rig.keypoints:
        return np.asarray(rig.keypoints[text].neutral, dtype=np.float64).copy()
    parts = text.split(",")
    if len(parts) == 3:
        try:
            value = np.array([float(p) for p in parts])
        except ValueError:
            value = None
        if value is not None and np.all(np.isfinite(value)):
            return value
    raise UsageError(f"--pivot must be O, a key-point label ({', '.join(rig.labels[:4])}, ...) "
                     f"or X,Y,Z in the face frame, got {text!r}")


def quat_from_matrix(r) -> np.ndarray:
    """(f, 3, 3) column-vector rotations -> (f, 4) unit quaternions (w, x, y, z), w >= 0
    (Shepperd's method: the largest of w, x, y, z is found first, for accuracy)."""
    m = np.asarray(r, dtype=np.float64).reshape(-1, 3, 3)
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    cases = np.stack([m00 + m11 + m22, m00, m11, m22], axis=1).argmax(axis=1)
    q = np.empty((len(m), 4))
    for case in range(4):
        i = np.nonzero(cases == case)[0]
        if not len(i):
            continue
        a = m[i]
        if case == 0:
            w = np.sqrt(np.maximum(1 + a[:, 0, 0] + a[:, 1, 1] + a[:, 2, 2], 0)) / 2
            q[i] = np.c_[w, (a[:, 2, 1] - a[:, 1, 2]) / (4 * w), (a[:, 0, 2] - a[:, 2, 0]) / (4 * w),
                         (a[:, 1, 0] - a[:, 0, 1]) / (4 * w)]
        elif case == 1:
            x = np.sqrt(np.maximum(1 + a[:, 0, 0] - a[:, 1, 1] - a[:, 2, 2], 0)) / 2
            q[i] = np.c_[(a[:, 2, 1] - a[:, 1, 2]) / (4 * x), x, (a[:, 0, 1] + a[:, 1, 0]) / (4 * x),
                         (a[:, 0, 2] + a[:, 2, 0]) / (4 * x)]
        elif case == 2:
            y = np.sqrt(np.maximum(1 - a[:, 0, 0] + a[:, 1, 1] - a[:, 2, 2], 0)) / 2
            q[i] = np.c_[(a[:, 0, 2] - a[:, 2, 0]) / (4 * y), (a[:, 0, 1] + a[:, 1, 0]) / (4 * y), y,
                         (a[:, 1, 2] + a[:, 2, 1]) / (4 * y)]
        else:
            z = np.sqrt(np.maximum(1 - a[:, 0, 0] - a[:, 1, 1] + a[:, 2, 2], 0)) / 2
            q[i] = np.c_[(a[:, 1, 0] - a[:, 0, 1]) / (4 * z), (a[:, 0, 2] + a[:, 2, 0]) / (4 * z),
                         (a[:, 1, 2] + a[:, 2, 1]) / (4 * z), z]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(q[:, :1] < 0, -q, q)


def _rotvec(r: np.ndarray) -> np.ndarray:
    """A column rotation (3, 3) -> its rotation vector (axis * angle, radians)."""
    q = quat_from_matrix(r)[0]
    w, v = q[0], q[1:]
    s = np.linalg.norm(v)
    return 2.0 * v if s < 1e-12 else v / s * 2.0 * np.arctan2(s, w)


def _from_rotvec(v) -> np.ndarray:
    """(f, 3) rotation vectors -> (f, 3, 3) column rotations (Rodrigues)."""
    v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
    theta = np.linalg.norm(v, axis=1)
    small = theta < 1e-12
    k = v / np.where(small, 1.0, theta)[:, None]
    kx = np.zeros((len(v), 3, 3))
    kx[:, 0, 1], kx[:, 0, 2], kx[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    kx -= np.swapaxes(kx, 1, 2)
    s, c = np.sin(theta)[:, None, None], (1 - np.cos(theta))[:, None, None]
    r = np.eye(3) + s * kx + c * kx @ kx
    r[small] = np.eye(3)
    return r


def per_segment_rotations(tl: timing.Timeline, rotvecs: dict) -> np.ndarray:
    """(f, 3, 3): at each frame, the covering segment's rotation vector scaled by its weight
    (slerp from identity); identity where no segment (or no entry in ``rotvecs``)."""
    v = np.zeros((len(tl.frames), 3))
    for i, seg in enumerate(tl.segments):
        if seg.smile not in rotvecs:
            continue
        rows = tl.active == i
        v[rows] = tl.weights[rows, tl.smiles.index(seg.smile)][:, None] * rotvecs[seg.smile]
    return _from_rotvec(v)


def motion(rig: FaceRig, tl: timing.Timeline) -> Motion:
    """Head rotation and key-point tracks of the smiles of ``tl`` on ``rig``."""
    head_vecs = {}
    for name in tl.smiles:
        s = rig.smiles[name]
        try:
            head_vecs[name] = _rotvec(euler.matrix(s.rotation, s.rotation_order))
        except ValueError as exc:
            raise AssetError(f"smile set {name}: {exc}", file=rig.file, prim=rig.path,
                             attribute=usdio.set_attr("rotation", name)) from exc
    labels = rig.labels
    neutral = rig.neutral(labels)
    smiling = {name: shapes.smiling_positions(rig, rig.smiles[name]) for name in tl.smiles}
    deltas = np.zeros((len(tl.smiles), len(labels), 3))
    for j, name in enumerate(tl.smiles):
        for i, label in enumerate(labels):
            if label in smiling[name]:
                deltas[j, i] = np.asarray(smiling[name][label]) - neutral[i]
    tracks = neutral[None] + np.einsum("fs,skc->fkc", tl.weights, deltas)
    if not np.all(np.isfinite(tracks)):
        raise AssetError("the smile sets give non-finite key points", file=rig.file, prim=rig.path)
    return Motion(tl, per_segment_rotations(tl, head_vecs), labels, tracks, smiling)


def gaze_rotations(tl: timing.Timeline, centre, neutral_pupil, smiling_pupils: dict) -> np.ndarray:
    """(f, 3, 3) face-frame turns of an eyeball about ``centre``: the shortest rotation taking
    the neutral pupil's direction to each smile's, scaled by the smile's weight."""
    centre = np.asarray(centre, dtype=np.float64)
    n = np.asarray(neutral_pupil, dtype=np.float64) - centre
    vecs = {}
    for name, pupil in smiling_pupils.items():
        s = np.asarray(pupil, dtype=np.float64) - centre
        axis = np.cross(n, s)
        norm = np.linalg.norm(axis)
        angle = np.arctan2(norm, float(n @ s))
        vecs[name] = axis / norm * angle if norm > 1e-12 * max(np.linalg.norm(n) * np.linalg.norm(s), 1e-300) else np.zeros(3)
    return per_segment_rotations(tl, vecs)


def euler_angles(rotations: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """(f, 3, 3) column rotations -> (f, 3) degrees (Rx, Ry, Rz) in ``order`` (USD rotateXYZ sense)."""
    from scipy.spatial.transform import Rotation  # keypoints only: the USD bakes load no scipy

    angles = Rotation.from_matrix(rotations).as_euler(order.lower(), degrees=True)  # extrinsic
    out = np.zeros_like(angles)
    for i, axis in enumerate(order):
        out[:, "XYZ".index(axis)] = angles[:, i]
    return out


# ---------------------------------------------------------------- space changes (row-vector 4x4)


def _rotation_into(space, rot_row: np.ndarray, *, what: str, prim: str | None = None) -> np.ndarray:
    """(f, 3, 3) row-vector rotations in mesh-local space, expressed in ``space``
    (``space`` = the 4x4 taking mesh-local points there)."""
    x3 = np.asarray(space, dtype=np.float64)[:3, :3]
    out = np.linalg.inv(x3) @ rot_row @ x3
    err = np.abs(out @ np.swapaxes(out, 1, 2) - np.eye(3)).max() if len(out) else 0.0
    if err > RIGID_TOL:
        raise AssetError(f"the transform from the mesh to the {what} shears or scales unevenly; "
                         "a rotation cannot be carried there", prim=prim)
    return out


def _quats_wxyz(rot_row: np.ndarray) -> np.ndarray:
    """(f, 3, 3) row-vector rotations -> (f, 4) quaternions (w, x, y, z) as USD wants them."""
    return quat_from_matrix(np.swapaxes(rot_row, 1, 2))


def _point_into(space, p) -> np.ndarray:
    return np.append(np.asarray(p, dtype=np.float64), 1.0) @ np.asarray(space, dtype=np.float64)


def mesh_rotations(rig: FaceRig, face_rotations: np.ndarray) -> np.ndarray:
    """Face-frame column rotations -> mesh-local row-vector rotations (f, 3, 3)."""
    a = np.asarray(rig.frame, dtype=np.float64)[:3, :3]
    return a.T @ np.swapaxes(face_rotations, 1, 2) @ a


# ---------------------------------------------------------------- the command


def _timeline(rig: FaceRig, spec: str, frames, fps, curve, onset, offset) -> timing.Timeline:
    if not rig.smiles:
        raise AssetError("has no smile sets to bake", file=rig.file, prim=rig.path,
                         hint="usdsmile transfer gives it one")
    resolve = lambda name: catalogue.select(name, rig.smiles, file=rig.file, prim=rig.path)  # noqa: E731
    return timing.build(spec, frames=frames, fps=fps, curve=curve, onset=onset, offset=offset,
                        resolve=resolve)


def _check_flags(spec, frames, fps, as_, curve, onset, offset):
    if as_ not in MODES:
        raise UsageError(f"--as must be one of {', '.join(MODES)}, got {as_!r}")
    fps = timing.check_fps(fps)
    if isinstance(frames, str):
        frames = timing.parse_frames(frames)
    elif frames is not None:
        frames = timing.check_range(*frames, what="--frames")
    timing.parse_smiles(spec)
    if curve is not None:
        timing.curve_name(curve)
    timing.Envelope(onset if onset is not None else 0.5, offset if offset is not None else 0.7)
    return frames, fps


def bake(face_path: str | os.PathLike, smiles_spec: str, *, frames=None, fps: float = DEFAULT_FPS,
         curve: str | None = None, onset: float | None = None, offset: float | None = None,
         as_: str = "skel", pivot: str | None = None, out: str | os.PathLike | None = None,
         cache_dir=None) -> BakeResult:
    """``usdsmile bake``: see the module doc. ``frames`` is ``"A:B"`` or (A, B), inclusive."""
    frames, fps = _check_flags(smiles_spec, frames, fps, as_, curve, onset, offset)
    asset = Path(face_path)
    if as_ == "keypoints":
        return _bake_keypoints(asset, smiles_spec, frames, fps, curve, onset, offset, pivot, out)
    target = Path(out) if out is not None else default_output(asset)
    with editing(asset, target) as edit:
        stage = edit.stage
        rig = usdio.read_rig(stage).with_(file=str(asset))
        tl = _timeline(rig, smiles_spec, frames, fps, curve, onset, offset)
        pivot_face = parse_pivot(pivot, rig)
        mo = motion(rig, tl)
        mesh = usdio.read_mesh(stage, rig.mesh)
        usdio.check_bindings(rig, mesh)
        if not shapes.handle_labels(rig):
            raise AssetError("no key point is bound to the mesh: nothing steers it", file=str(asset),
                             prim=rig.path, hint="usdsmile author binds them")
        from .usd.anatomy import eyeballs

        face_basis = shapes.basis(rig, mesh.points, mesh.triangles, cache_dir=cache_dir,
                                  eyeballs=eyeballs(stage, rig))
        size = shapes.face_size(rig)
        offsets = {name: shapes.mesh_offsets(rig, rig.smiles[name], face_basis) for name in tl.smiles}
        result = BakeResult(str(asset), as_, fps, (tl.start, tl.end),
                            segments=[s.to_json(fps) for s in tl.segments],
                            pivot=[float(x) for x in pivot_face])
        _write_time_metadata(stage, tl)
        head_mesh = mesh_rotations(rig, mo.head)
        pivot_mesh = face_frame.to_mesh(pivot_face[None], rig.frame)[0]
        writer = _write_skel if as_ == "skel" else _write_points
        writer(stage, rig, mesh, tl, offsets, size, head_mesh, pivot_mesh, result)
        _write_eyes(stage, rig, mo, tl, head_mesh, pivot_mesh, result)
    result.written.append(str(edit.target))
    return result


def _write_time_metadata(stage, tl: timing.Timeline) -> None:
    stage.SetTimeCodesPerSecond(tl.fps)
    stage.SetFramesPerSecond(tl.fps)
    stage.SetStartTimeCode(float(tl.start))
    stage.SetEndTimeCode(float(tl.end))


def _xform_cache():
    from pxr import Usd, UsdGeom

    return UsdGeom.XformCache(Usd.TimeCode.Default())


def _l2w(cache, prim) -> np.ndarray:
    return np.array(cache.GetLocalToWorldTransform(prim), dtype=np.float64)


def skel_root_of(stage, mesh_path: str):
    """The prim that will be the SkelRoot: an existing SkelRoot above the mesh, else the
    mesh's top-level ancestor."""
    from pxr import Sdf

    path = Sdf.Path(mesh_path)
    ancestors = [p for p in path.GetPrefixes() if p != path]
    for p in reversed(ancestors):
        prim = stage.GetPrimAtPath(p)
        if prim and prim.GetTypeName() == "SkelRoot":
            return prim
    if not ancestors:
        raise AssetError("the mesh is a root prim; UsdSkel needs a SkelRoot above it "
                         "(bake --as points does not)", prim=mesh_path)
    return stage.GetPrimAtPath(ancestors[0])


def _write_skel(stage, rig, mesh, tl, offsets, size, head_mesh, pivot_mesh, result) -> None:
    mesh_prim = stage.GetPrimAtPath(mesh.path)
    root = skel_root_of(stage, mesh.path)
    root_path = str(root.GetPath())
    cache = _xform_cache()
    geom_bind = _l2w(cache, mesh_prim) @ np.linalg.inv(_l2w(cache, root))  # mesh -> skel space
    skel_path = f"{root_path}/{skelio.SKELETON_NAME}"
    anim_path = f"{skel_path}/{skelio.ANIMATION_NAME}"
    for path, kind in ((skel_path, "Skeleton"), (anim_path, "SkelAnimation")):
        existing = stage.GetPrimAtPath(path)
        if existing and existing.GetTypeName() not in ("", kind):
            raise AssetError(f"a {existing.GetTypeName()} is in the way of the bake's {kind}", prim=path)
    if root.GetTypeName() != "SkelRoot":
        stage.DefinePrim(root.GetPath(), "SkelRoot")
    pivot_skel = _point_into(geom_bind, pivot_mesh)[:3]
    rest = np.eye(4)
    rest[3, :3] = pivot_skel
    skelio.write_skeleton(stage, skel_path, [skelio.HEAD_JOINT], [rest], [rest])
    head_skel = _rotation_into(geom_bind, head_mesh, what="skeleton space", prim=mesh.path)
    quats = _quats_wxyz(head_skel)[:, None, :]
    for name in tl.smiles:
        _, result.moving_points[name] = skelio.write_blend_shape(stage, mesh.path, name, offsets[name], size)
    skelio.write_animation(stage, anim_path, [skelio.HEAD_JOINT], list(tl.smiles), tl.frames,
                           tl.weights, quats, [pivot_skel], [(1.0, 1.0, 1.0)])
    skelio.bind_rigidly(stage, mesh.path, skel_path, geom_bind)
    skelio.set_animation_source(stage, skel_path, anim_path)
    result.prims.update(skel_root=root_path, skeleton=skel_path, animation=anim_path, mesh=mesh.path,
                        **{f"blend_shape:{n}": skelio.shape_path(mesh.path, n) for n in tl.smiles})


def _write_points(stage, rig, mesh, tl, offsets, size, head_mesh, pivot_mesh, result) -> None:
    from pxr import Gf, UsdGeom, Vt

    geom = UsdGeom.Mesh(stage.GetPrimAtPath(mesh.path))
    base = mesh.points.astype(np.float32)
    dense = np.stack([offsets[n] for n in tl.smiles]).astype(np.float32)  # (s, n, 3)
    points_attr, extent_attr = geom.GetPointsAttr(), geom.CreateExtentAttr()
    for i, frame in enumerate(tl.frames):
        w = tl.weights[i].astype(np.float32)
        pts = base + np.tensordot(w, dense, axes=1) if np.any(w) else base
        points_attr.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(pts)), float(frame))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        extent_attr.Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]), float(frame))
    for name in tl.smiles:
        result.moving_points[name] = int(len(shapes.moving_points(offsets[name], size)))
    prim = geom.GetPrim()
    _set_order(prim, [], _head_ops(prim, pivot_mesh, _quats_wxyz(head_mesh), tl.frames))
    result.prims.update(mesh=mesh.path, head=mesh.path)


def _op(prim, kind: str, suffix: str, inverse: bool = False):
    from pxr import Sdf, UsdGeom

    name = f"xformOp:{kind}:{suffix}"
    attr = prim.GetAttribute(name)
    if not attr:
        type_name = {"translate": Sdf.ValueTypeNames.Double3, "orient": Sdf.ValueTypeNames.Quatd}[kind]
        attr = prim.CreateAttribute(name, type_name, custom=False)
    return UsdGeom.XformOp(attr, inverse)


def _set_order(prim, before: list, after: list) -> None:
    from pxr import UsdGeom

    xf = UsdGeom.Xformable(prim)
    ours = (PIVOT_OP, HEAD_OP, GAZE_OP)
    kept = [op for op in xf.GetOrderedXformOps() if op.GetName().rpartition(":")[2] not in ours]
    xf.SetXformOpOrder(before + kept + after, xf.GetResetXformStack())


def _quat_samples(op, quats, frames) -> None:
    """Double quaternions: an xformOp:orient goes through GfRotation (an arccos of the real
    part), which loses small angles held in single precision."""
    from pxr import Gf

    for q, frame in zip(quats, frames):
        op.Set(Gf.Quatd(*map(float, q)), float(frame))


def _head_ops(prim, pivot, quats, frames) -> list:
    """Author the head rotation about ``pivot`` as translate / orient / inverse-translate ops
    (returned in xformOpOrder order, not yet placed in it)."""
    from pxr import Gf, UsdGeom

    if UsdGeom.Xformable(prim).GetResetXformStack():
        raise AssetError("resets the transform stack; the head rotation cannot be added",
                         prim=str(prim.GetPath()))
    t = _op(prim, "translate", PIVOT_OP)
    t.Set(Gf.Vec3d(*map(float, pivot)))
    r = _op(prim, "orient", HEAD_OP)
    _quat_samples(r, quats, frames)
    return [t, r, _op(prim, "translate", PIVOT_OP, inverse=True)]


def eye_prims(stage, rig: FaceRig) -> list[tuple[str, object]]:
    """(pupil label, eye prim) for key points bound ``eye`` to an Xformable prim."""
    from pxr import UsdGeom

    out = []
    for label in rig.labels:
        b = rig.keypoints[label].binding
        if b.kind == "eye" and b.eye:
            prim = stage.GetPrimAtPath(b.eye)
            if not prim or not prim.IsA(UsdGeom.Xformable):
                raise AssetError(f"{label}'s eye is not a transformable prim", file=rig.file,
                                 prim=b.eye)
            out.append((label, prim))
    return out


def _write_eyes(stage, rig, mo: Motion, tl, head_mesh, pivot_mesh, result) -> None:
    """Eyes: the head rotation (parent space, prepended) and the gaze (own space, appended)."""
    eyes = eye_prims(stage, rig)
    if not eyes:
        return
    cache = _xform_cache()
    mesh_l2w = _l2w(cache, stage.GetPrimAtPath(rig.mesh))
    for label, prim in eyes:
        eye_l2w = _l2w(cache, prim)
        to_eye = mesh_l2w @ np.linalg.inv(eye_l2w)  # mesh-local -> eye-local
        centre_mesh = _point_into(np.linalg.inv(to_eye), np.zeros(3))[:3]
        centre_face = face_frame.to_face(centre_mesh[None], rig.frame)[0]
        smiling = {n: mo.smiling[n][label] for n in tl.smiles if label in mo.smiling[n]}
        gaze_face = gaze_rotations(tl, centre_face, rig.keypoints[label].neutral, smiling)
        gaze_eye = _rotation_into(to_eye, mesh_rotations(rig, gaze_face), what="eye", prim=str(prim.GetPath()))
        parent = prim.GetParent()
        to_parent = mesh_l2w @ np.linalg.inv(_l2w(cache, parent)) if parent.GetPath().pathElementCount else mesh_l2w
        head_parent = _rotation_into(to_parent, head_mesh, what="eye's parent", prim=str(prim.GetPath()))
        head = _head_ops(prim, _point_into(to_parent, pivot_mesh)[:3], _quats_wxyz(head_parent), tl.frames)
        gaze = _op(prim, "orient", GAZE_OP)
        _quat_samples(gaze, _quats_wxyz(gaze_eye), tl.frames)
        _set_order(prim, head, [gaze])
        result.eyes.append(str(prim.GetPath()))


# ---------------------------------------------------------------- keypoints


def keypoint_outputs(out: str | os.PathLike | None, asset: Path) -> tuple[Path, Path]:
    """The JSON and CSV paths: OUT's stem + .json/.csv, default ``<stem>.bake.json/.csv``."""
    base = Path(out) if out is not None else default_output(asset, "keypoints")
    if base.suffix.lower() in (".json", ".csv"):
        base = base.with_suffix("")
    return base.with_name(base.name + ".json"), base.with_name(base.name + ".csv")


def keypoints_document(rig: FaceRig, mo: Motion, pivot_face, *, asset: str, meters_per_unit) -> dict:
    tl = mo.timeline
    orders = {rig.smiles[n].rotation_order for n in tl.smiles}
    order = orders.pop() if len(orders) == 1 else "XYZ"
    angles = euler_angles(mo.head, order)
    return {
        "format": KEYPOINTS_FORMAT, "version": KEYPOINTS_VERSION, "asset": asset, "rig": rig.path,
        "fps": tl.fps, "frames": [int(f) for f in tl.frames], "times": [float(t) for t in tl.times],
        "labels": list(mo.labels),
        "units": {"positions": "face frame (O origin, +X subject's left, +Y up, +Z out of the face), "
                               "mesh units, head rotation removed",
                  "metersPerUnit": meters_per_unit, "rotation": "degrees", "time": "seconds from the first frame"},
        "rotation_order": order, "pivot": [float(x) for x in pivot_face],
        "segments": [s.to_json(tl.fps) for s in tl.segments],
        "weights": {n: [round(float(w), 9) for w in tl.weights[:, j]] for j, n in enumerate(tl.smiles)},
        "rotation": [[round(float(a), 9) for a in row] for row in angles],
        "positions": [[[round(float(c), 9) for c in p] for p in frame] for frame in mo.keypoints],
    }


def keypoints_csv(doc: dict) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["frame", "time"] + [f"{l}.{c}" for l in doc["labels"] for c in "xyz"] + ["rx", "ry", "rz"])
    for f, t, pos, rot in zip(doc["frames"], doc["times"], doc["positions"], doc["rotation"]):
        writer.writerow([f, repr(t)] + [repr(c) for p in pos for c in p] + [repr(a) for a in rot])
    return buf.getvalue()


def _bake_keypoints(asset: Path, spec, frames, fps, curve, onset, offset, pivot, out) -> BakeResult:
    from pxr import UsdGeom

    json_path, csv_path = keypoint_outputs(out, asset)
    for p in (json_path, csv_path):
        if same_file(p, asset):
            raise UsageError("output is the asset itself", file=str(p))
        atomic.check_writable(p)
    stage = usdio.open_stage(asset)
    rig = usdio.read_rig(stage).with_(file=str(asset))
    tl = _timeline(rig, spec, frames, fps, curve, onset, offset)
    pivot_face = parse_pivot(pivot, rig)
    mo = motion(rig, tl)
    doc = keypoints_document(rig, mo, pivot_face, asset=str(asset),
                             meters_per_unit=UsdGeom.GetStageMetersPerUnit(stage))
    text_json, text_csv = json.dumps(doc, indent=1) + "\n", keypoints_csv(doc)
    with atomic.replacing(json_path) as tmp_json, atomic.replacing(csv_path) as tmp_csv:
        tmp_json.write_text(text_json, encoding="utf-8")
        tmp_csv.write_text(text_csv, encoding="utf-8")
    result = BakeResult(str(asset), "keypoints", fps, (tl.start, tl.end), [str(json_path), str(csv_path)],
                        segments=doc["segments"], pivot=doc["pivot"])
    return result
