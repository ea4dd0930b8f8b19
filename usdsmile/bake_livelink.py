"""``usdsmile bake --as livelink``: a smile's timeline as a Live Link Face take (CSV).

The face's own ARKit blend shapes are solved per sample (``usdsmile.solve.solve_set``: the
smile set scaled by the sample's weight, so the key points the weights give follow the
smile's motion), at ``--rate`` rows per second (default 60, as the app records), from the same
continuous timeline as ``--as trajectory``. The head and eye columns come from its channels
(usdsmile.robot.channels), in radians: HeadPitch/HeadYaw/HeadRoll the head rotation vector
about the face frame's X, Y, Z (as ``usdsmile solve`` writes a set's rotation), LeftEye/RightEye
Yaw and Pitch each pupil's gaze change from the neutral face (roll 0). The CSV is
:mod:`usdsmile.core.livelink`'s. A face without ARKit-named blend shapes is refused in one line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usdsmile.core.errors import AssetError

DEFAULT_RATE = 60.0
EYES = {"L": "LeftEye", "R": "RightEye"}


def output(out, asset: Path) -> Path:
    from usdsmile.usd.edit import beside

    base = Path(out) if out is not None else beside(asset, ".livelink")
    return base if base.suffix.lower() == ".csv" else base.with_name(base.name + ".csv")


def check_arkit_shapes(stage, rig, asset) -> None:
    """One line if the rig's mesh has no ARKit-named blend shapes (nothing to solve into)."""
    from pxr import UsdSkel

    from usdsmile.core import arkit

    mesh = stage.GetPrimAtPath(rig.mesh)
    names = [str(n) for n in (UsdSkel.BindingAPI(mesh).GetBlendShapesAttr().Get() or [])] if mesh else []
    if not arkit.channels_of(names):
        raise AssetError("has no ARKit blend shapes: --as livelink solves the smile into the face's own "
                         "(docs/arkit.md)", file=str(asset), prim=rig.mesh, attribute="skel:blendShapes")


def scaled(smile, w: float):
    """``smile`` at weight ``w`` of its motion (parameters are linear in the displacement)."""
    return smile.with_(parameters=np.asarray(smile.parameters, dtype=np.float64) * w, smiling=None,
                       rotation=np.asarray(smile.rotation, dtype=np.float64) * w)


def rows(face, smiles, model, tl, times, solve_set) -> tuple[list[dict], int]:
    """The CSV rows at ``times`` and how many solves they took (one per distinct weight)."""
    from usdsmile.core.rates import envelope_at
    from usdsmile.robot import retime

    names = model.names
    head = [names.index(h) for h in ("head.pitch", "head.yaw", "head.roll")]
    pieces = [s.placed(tl.fps) for s in retime.spans(tl)]
    values = model.evaluate(pieces, times)[0]
    rest = model.rest()
    smile_at = [None] * len(times)
    weight = np.zeros(len(times))
    for p in pieces:
        inside = (times >= p.t0) & (times <= p.t_end)
        weight[inside] = envelope_at(p, times[inside])[0]
        for i in np.nonzero(inside)[0]:
            smile_at[i] = p.smile
    cache: dict = {}
    out = []
    for i in range(len(times)):
        frame = {}
        if smile_at[i] is not None and weight[i] > 0:
            key = (smile_at[i], round(float(weight[i]), 12))
            if key not in cache:
                cache[key] = solve_set(face, scaled(smiles[smile_at[i]], float(weight[i]))).channels
            frame.update(cache[key])
        for column, j in zip(("HeadPitch", "HeadYaw", "HeadRoll"), head):
            frame[column] = float(np.radians(values[i, j]))
        for side, eye in EYES.items():
            if side in model.eye_centres:
                for angle, kind in (("pitch", "Pitch"), ("yaw", "Yaw")):
                    j = names.index(f"gaze.{side}.{angle}")
                    frame[f"{eye}{kind}"] = float(np.radians(values[i, j] - rest[j]))
        out.append(frame)
    return out, len(cache)


def bake_livelink(asset: Path, spec, frames, fps, curve, onset, offset, *, rate=None, out=None,
                  rig_path=None, dry_run=False, library=False):
    from usdsmile.motion import BakeResult, timeline, with_library
    from usdsmile.bake_trajectory import check_rate, face_motion
    from usdsmile.core import livelink
    from usdsmile.rigshapes import open_face
    from usdsmile.robot.trajectory import sample_times
    from usdsmile.solve import solve_set
    from usdsmile.usd import usdio
    from usdsmile.usd.edit import check_output

    rate = check_rate(DEFAULT_RATE if rate is None else rate)
    path = output(out, asset)
    stage = usdio.open_stage(asset)
    check_output(path, asset, stage)
    check_arkit_shapes(stage, usdio.read_rig(stage, rig_path), asset)
    face = open_face(asset, rig_path, stage=stage)
    rig = with_library(face.rig.with_(file=str(asset)), spec, library)
    tl = timeline(rig, spec, frames, fps, curve, onset, offset)
    model = face_motion(face.stage, rig, tl)
    times = sample_times(tl.end - tl.start, tl.fps, rate)
    table, solves = rows(face, rig.smiles, model, tl, times, solve_set)
    result = BakeResult(str(asset), "livelink", tl.fps, (tl.start, tl.end),
                        segments=[s.to_json(tl.fps) for s in tl.segments], rig=rig.path, dry_run=dry_run,
                        outputs=[str(path)])
    result.report = {"rate": rate, "samples": len(times), "duration": float(times[-1]), "solves": solves}
    if not dry_run:
        livelink.write(path, table, rate)
        result.written = [str(path)]
    return result
