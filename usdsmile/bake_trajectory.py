"""``usdsmile bake --as trajectory``: what a robot face's controller plays (docs/robot.md).

Reads the face (key points, smile sets, eye prims) and hands the maths to the pure modules of
:mod:`usdsmile.robot`: fixed-rate samples of the key points in the head frame, the unit-free
parameters, the head rotation (quaternion) and each pupil's gaze, with velocities and
accelerations in closed form; with ``--calibration ROBOT.yaml`` also the actuators' positions,
re-timed and clamped to their limits, as a JointTrajectory JSON and a rosbag2 folder.

Outputs (OUT's stem, default ``<FACE stem>.trajectory`` beside FACE): ``OUT.json``
(format ``usdsmile.trajectory``); with a calibration ``OUT.joint_trajectory.json`` and
``OUT.rosbag2/``. All are written or none (the JSON files atomically, the bag folder renamed
into place last).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from usdsmile.core import atomic
from usdsmile.core.errors import UsageError
from usdsmile.usd import usdio
from usdsmile.usd.edit import check_output

FORMAT = "usdsmile.trajectory"
VERSION = 1
DEFAULT_RATE = 50.0


def outputs(out, asset: Path, calibrated: bool) -> dict[str, Path]:
    from usdsmile.usd.edit import beside

    base = Path(out) if out is not None else beside(asset, ".trajectory")
    if base.suffix.lower() == ".json":
        base = base.with_suffix("")
    files = {"trajectory": base.with_name(base.name + ".json")}
    if calibrated:
        files["joint_trajectory"] = base.with_name(base.name + ".joint_trajectory.json")
        files["rosbag2"] = base.with_name(base.name + ".rosbag2")
    return files


def check_rate(rate) -> float:
    try:
        value = float(rate)
    except (TypeError, ValueError):
        raise UsageError(f"--rate must be a number of samples per second, got {rate!r}") from None
    from usdsmile.robot.trajectory import MAX_RATE

    if not np.isfinite(value) or not 0 < value <= MAX_RATE:
        raise UsageError(f"--rate must be > 0 and at most {MAX_RATE:g} Hz, got {rate!r}")
    return value


def eye_centres(stage, rig) -> dict[str, np.ndarray]:
    """"L"/"R" -> the eyeball centre (the eye prim's origin) in the face frame, for pupils bound ``eye``."""
    from usdsmile.usd.animate import eye_centre_face, eye_prims
    from usdsmile.usd.spaces import local_to_world, xform_cache

    cache = xform_cache()
    mesh_l2w = local_to_world(cache, stage.GetPrimAtPath(rig.mesh))
    return {label[0]: eye_centre_face(cache, rig, mesh_l2w, prim) for label, prim in eye_prims(stage, rig)
            if label in ("LH", "RH")}


def face_motion(stage, rig, tl):
    from usdsmile.motion import motion
    from usdsmile.core.params import unit_table
    from usdsmile.robot.channels import FaceMotion

    mo = motion(rig, tl)  # validates the sets (rotations, finite key points)
    labels = mo.labels
    neutral = rig.neutral(labels)
    deltas = dict(zip(tl.smiles, mo.deltas))
    head = {n: np.degrees(v) for n, v in mo.head_vectors.items()}
    return FaceMotion(labels, neutral, unit_table(labels, neutral), deltas, head, eye_centres(stage, rig))


def limits(cal, model):
    from usdsmile.robot.retime import Limits

    cal.check_channels(model.names, model.labels)
    lim = cal.limits()
    return Limits(cal.joint_names, cal.matrix(model.names), lim["home"], lim["min"], lim["max"],
                  lim["max_velocity"], lim["max_acceleration"], [a.unit for a in cal.actuators])


def document(rig, model, solved, tl, *, asset, rate, cal, meters_per_unit) -> dict:
    from usdsmile.robot import trajectory as tr

    doc = {"format": FORMAT, "version": VERSION, "asset": asset, "rig": rig.path, "rate": rate,
           "fps": tl.fps, "frames": [tl.start, tl.start + solved.frames],
           "duration": float(solved.times[-1]), "times": solved.times.tolist(),
           "units": {"time": "seconds from the first sample", "keypoints": "head frame (face frame: O origin, "
                     "+X the subject's left, +Y up, +Z out of the face), mesh units, head rotation removed",
                     "parameters": "displacement from neutral / the face's fapu unit (unit-free)",
                     "head": "quaternion (w, x, y, z) and rotation vector (pitch, yaw, roll) about the face "
                     "frame's X, Y, Z in degrees", "gaze": "pitch, yaw in degrees (yaw = atan2(x, z), "
                     "pitch = atan2(y, hypot(x, z)) of the pupil from the eyeball centre)",
                     "metersPerUnit": meters_per_unit},
           "segments": tr.segments_document(solved, tl.start), "retimed": solved.retimed,
           "velocity_steps": solved.velocity_steps, **tr.channel_document(model, solved)}
    if cal is not None:
        doc["calibration"] = {"file": cal.file, "name": cal.name, "clamped": solved.clamped,
                              "actuators": [{"name": a.name, "home": a.home, "min": a.lo, "max": a.hi,
                                             "max_velocity": a.max_velocity, "max_acceleration": a.max_acceleration,
                                             "reverse": a.reverse, "unit": a.unit, "input": dict(a.inputs),
                                             "gain": a.gain} for a in cal.actuators]}
    return doc


def bake_trajectory(asset: Path, spec, frames, fps, curve, onset, offset, *, rate=DEFAULT_RATE,
                    calibration=None, out=None, rig_path=None, dry_run=False, library=False):
    from pxr import UsdGeom

    from usdsmile.motion import BakeResult, timeline, with_library
    from usdsmile.robot import calibration as calib
    from usdsmile.robot import retime, rosbag
    from usdsmile.robot import trajectory as tr

    rate = check_rate(rate)
    cal = calib.load(calibration) if calibration is not None else None
    files = outputs(out, asset, cal is not None)
    stage = usdio.open_stage(asset)
    for key, p in files.items():
        check_output(p, asset, stage, calibration=calibration, writable=key != "rosbag2")
        if key == "rosbag2":  # a folder: checked as one
            rosbag.check_available()
            rosbag.check_target(p)
    rig = with_library(usdio.read_rig(stage, rig_path).with_(file=str(asset)), spec, library)
    tl = timeline(rig, spec, frames, fps, curve, onset, offset)
    model = face_motion(stage, rig, tl)
    lim = limits(cal, model) if cal is not None else None
    solved = tr.solve(model, retime.spans(tl), tl.end - tl.start, tl.fps, rate, lim)
    doc = document(rig, model, solved, tl, asset=str(asset), rate=rate, cal=cal,
                   meters_per_unit=UsdGeom.GetStageMetersPerUnit(stage))
    result = BakeResult(str(asset), "trajectory", tl.fps, (tl.start, tl.start + solved.frames),
                        segments=doc["segments"], rig=rig.path, dry_run=dry_run,
                        outputs=[str(p) for p in files.values()])
    result.report = {"rate": rate, "samples": len(solved.times), "duration": doc["duration"],
                     "retimed": solved.retimed, "clamped": solved.clamped, "velocity_steps": solved.velocity_steps}
    if dry_run:
        return result
    message = tr.joint_trajectory(cal.joint_names, solved) if cal is not None else None
    with atomic.replacing(files["trajectory"]) as tmp:
        tmp.write_text(json.dumps(doc) + "\n", encoding="utf-8")
        if message is not None:
            with atomic.replacing(files["joint_trajectory"]) as tmp_jt:
                tmp_jt.write_text(json.dumps(message) + "\n", encoding="utf-8")
                rosbag.write(files["rosbag2"], message)
    result.written = [str(p) for p in files.values()]
    return result

