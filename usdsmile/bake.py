"""``usdsmile bake``: animate a face asset's smile sets on a timeline.

Three outputs, one motion (:func:`motion`): the smile's mesh offsets (from
:func:`usdsmile.mesh.shapes.mesh_offsets`, as transfer and inspect compute them)
weighted by the timing envelopes of :mod:`usdsmile.core.timing`, the head rotation of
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
from pathlib import Path

import numpy as np

from usdsmile.core import atomic, timing
from usdsmile.core import frame as face_frame
from usdsmile.core.errors import AssetError, UsageError
from usdsmile.core.model import ORIGIN, FaceRig
from usdsmile.core.rotation import euler_angles
from usdsmile.mesh import shapes
from usdsmile.usd import rigchecks, usdio
from usdsmile.usd.animate import (
    mesh_rotations,
    write_eyes,
    write_points,
    write_skel,
    write_time_metadata,
)
from usdsmile.motion import BakeResult, Motion, motion, timeline, with_library
from usdsmile.usd.edit import beside, check_output, editing

MODES = ("skel", "points", "keypoints", "trajectory", "livelink")
DEFAULT_FPS = 24.0
BAKE_SUFFIX = ".bake"
KEYPOINTS_FORMAT = "usdsmile.keypoints"
KEYPOINTS_VERSION = 1
#: a transform between spaces must be a rotation times a uniform scale to this precision.


def default_output(asset: str | os.PathLike, mode: str = "skel") -> Path:
    """``<stem>.bake.usda`` beside the asset (``<stem>.bake.json`` for keypoints); see :func:`beside`."""
    return beside(asset, f"{BAKE_SUFFIX}{'.json' if mode == 'keypoints' else '.usda'}")


# ---------------------------------------------------------------- pure motion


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


# ---------------------------------------------------------------- the command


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
         cache_dir=None, rig: str | None = None, dry_run: bool = False, rate: float | None = None,
         calibration: str | os.PathLike | None = None, library: bool = False) -> BakeResult:
    """``usdsmile bake``: see the module doc. ``frames`` is ``"A:B"`` or (A, B), inclusive.
    ``rig``: the SmileRig to bake in a stage with several; ``dry_run``: write nothing (the
    result's ``diff`` shows the new layer of a USD mode, ``outputs`` the files); ``rate`` and
    ``calibration``: ``as_="trajectory"`` only (usdsmile.bake_trajectory, docs/robot.md); ``rate``
    also for ``as_="livelink"`` (usdsmile.bake_livelink); ``library``: the smiles named come from the
    smile library (transferred onto the face, :mod:`usdsmile.library.use`)."""
    frames, fps = _check_flags(smiles_spec, frames, fps, as_, curve, onset, offset)
    asset = Path(face_path)
    if calibration is not None and as_ != "trajectory":
        raise UsageError("--calibration goes with --as trajectory")
    if rate is not None and as_ not in ("trajectory", "livelink"):
        raise UsageError("--rate goes with --as trajectory or --as livelink")
    if as_ == "livelink":
        from usdsmile.bake_livelink import bake_livelink

        return bake_livelink(asset, smiles_spec, frames, fps, curve, onset, offset, rate=rate, out=out,
                             rig_path=rig, dry_run=dry_run, library=library)
    if as_ == "trajectory":
        from usdsmile.bake_trajectory import DEFAULT_RATE, bake_trajectory

        return bake_trajectory(asset, smiles_spec, frames, fps, curve, onset, offset,
                               rate=DEFAULT_RATE if rate is None else rate, calibration=calibration,
                               out=out, rig_path=rig, dry_run=dry_run, library=library)
    if as_ == "keypoints":
        return _bake_keypoints(asset, smiles_spec, frames, fps, curve, onset, offset, pivot, out, rig, dry_run,
                               library)
    target = Path(out) if out is not None else default_output(asset)
    rig_path = rig
    with editing(asset, target, dry_run=dry_run) as edit:
        stage = edit.stage
        rig = with_library(usdio.read_rig(stage, rig_path, editable=True).with_(file=str(asset)), smiles_spec,
                            library)
        tl = timeline(rig, smiles_spec, frames, fps, curve, onset, offset)
        pivot_face = parse_pivot(pivot, rig)
        mo = motion(rig, tl)
        mesh = usdio.read_mesh(stage, rig.mesh)
        usdio.check_bindings(rig, mesh)
        rigchecks.check_rest_pose(rig, mesh)
        if not shapes.handle_labels(rig):
            raise AssetError("no key point is bound to the mesh: nothing steers it", file=str(asset),
                             prim=rig.path, hint="usdsmile author binds them")
        from usdsmile.usd.anatomy import eyeballs

        face_basis = shapes.basis(rig, mesh.points, mesh.triangles, cache_dir=cache_dir,
                                  eyeballs=eyeballs(stage, rig))
        size = shapes.face_size(rig)
        offsets = {name: shapes.mesh_offsets(rig, rig.smiles[name], face_basis) for name in tl.smiles}
        result = BakeResult(str(asset), as_, fps, (tl.start, tl.end),
                            segments=[s.to_json(fps) for s in tl.segments],
                            pivot=[float(x) for x in pivot_face], rig=rig.path, dry_run=dry_run)
        write_time_metadata(stage, tl)
        head_mesh = mesh_rotations(rig, mo.head)
        pivot_mesh = face_frame.to_mesh(pivot_face[None], rig.frame)[0]
        writer = write_skel if as_ == "skel" else write_points
        from usdsmile.usd.attachments import jaw_motion

        jaws = {name: jaw_motion(rig, rig.smiles[name], face_basis) for name in tl.smiles}
        writer(stage, rig, mesh, tl, offsets, size, head_mesh, pivot_mesh, result, jaws)
        write_eyes(stage, rig, mo, tl, head_mesh, pivot_mesh, result)
        if dry_run:
            result.diff = edit.diff()
    result.outputs.append(str(edit.target))
    if not dry_run:
        result.written.append(str(edit.target))
    return result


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


def _bake_keypoints(asset: Path, spec, frames, fps, curve, onset, offset, pivot, out, rig_path,
                    dry_run, library=False) -> BakeResult:
    from pxr import UsdGeom

    json_path, csv_path = keypoint_outputs(out, asset)
    stage = usdio.open_stage(asset)
    for p in (json_path, csv_path):
        check_output(p, asset, stage)
    rig = with_library(usdio.read_rig(stage, rig_path).with_(file=str(asset)), spec, library)
    tl = timeline(rig, spec, frames, fps, curve, onset, offset)
    pivot_face = parse_pivot(pivot, rig)
    mo = motion(rig, tl)
    doc = keypoints_document(rig, mo, pivot_face, asset=str(asset),
                             meters_per_unit=UsdGeom.GetStageMetersPerUnit(stage))
    text_json, text_csv = json.dumps(doc, indent=1) + "\n", keypoints_csv(doc)
    outputs = [str(json_path), str(csv_path)]
    if not dry_run:
        with atomic.replacing(json_path) as tmp_json, atomic.replacing(csv_path) as tmp_csv:
            tmp_json.write_text(text_json, encoding="utf-8")
            tmp_csv.write_text(text_csv, encoding="utf-8")
    return BakeResult(str(asset), "keypoints", fps, (tl.start, tl.end), [] if dry_run else list(outputs),
                      segments=doc["segments"], pivot=doc["pivot"], rig=rig.path, dry_run=dry_run,
                      outputs=outputs)
