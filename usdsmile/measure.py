"""Measure a smile parameter set from a neutral and a smiling pose, and store it.

A pose is a rigged asset (its key points evaluated through the rig's bindings
on its mesh, in the neutral rig's face frame) or a key-point file in face-frame
coordinates, including the paper's Table 4 layout, which holds both poses and
the head rotation.
"""

from __future__ import annotations

import datetime as _dt
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from usdsmile import __version__
from usdsmile.core import keypoints_io, params
from usdsmile.core.errors import InputError, KeyPointError, UsageError
from usdsmile.core.frame import to_face
from usdsmile.core.model import FaceRig, Provenance, SmileSet
from usdsmile.usd.usdio import USD_SUFFIXES


@dataclass(frozen=True)
class Pose:
    labels: tuple[str, ...]
    positions: np.ndarray  # (n, 3) face frame
    source: str
    rotation: np.ndarray | None = None
    rotation_order: str = "XYZ"
    smiling: np.ndarray | None = None  # Table 4 layout: the second pose


def now_iso() -> str:
    """Now in UTC, or ``SOURCE_DATE_EPOCH`` when set (reproducible outputs: docs/batch.md)."""
    from usdsmile.core import environment

    epoch = environment.get("SOURCE_DATE_EPOCH")
    if epoch is not None:
        return _dt.datetime.fromtimestamp(epoch, _dt.timezone.utc).isoformat().replace("+00:00", "Z")
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")


def is_usd(path: str | Path) -> bool:
    return Path(path).suffix.lower() in USD_SUFFIXES


def pose_from_table(path: str | Path) -> Pose:
    table = keypoints_io.read(path)
    if table.vertices and not table.positions:
        raise InputError("a pose needs positions, not vertex indices", file=str(path))
    labels = tuple(l for l in table.labels if l in table.positions)
    pos = np.array([table.positions[l] for l in labels])
    smiling = np.array([table.smiling[l] for l in labels]) if table.smiling else None
    return Pose(labels, pos, str(path), table.rotation, table.rotation_order, smiling)


def pose_from_asset(path: str | Path, reference: FaceRig | None = None, *,
                    rig_path: str | None = None) -> tuple[Pose, FaceRig]:
    """The key points of a rigged asset's mesh, in ``reference``'s face frame (default: its own);
    ``rig_path``: the rig, in a stage that has several (``--pose-rig``)."""
    from usdsmile.usd.rigchecks import check_rest_pose
    from usdsmile.usd.usdio import check_bindings, open_stage, read_mesh, read_rig

    stage = open_stage(path)
    rig = read_rig(stage, rig_path, flag="--pose-rig")
    mesh = read_mesh(stage, rig.mesh)
    check_bindings(rig, mesh)
    if reference is None:  # the neutral pose: its mesh is the rig's rest pose
        check_rest_pose(rig, mesh)
    return Pose(rig.labels, keypoints_on(rig, mesh.points, reference), str(path)), rig


def keypoints_on(rig: FaceRig, points: np.ndarray, reference: FaceRig | None = None) -> np.ndarray:
    """(n, 3) key points (``rig.labels``) on mesh ``points`` through the rig's bindings, in
    ``reference``'s face frame (default: the rig's); unbound ones (pupils on eye prims) at
    their stored neutral position."""
    ref = reference or rig
    local = []
    for label in rig.labels:
        kp = rig.keypoints[label]
        if kp.binding.on_mesh:
            local.append(kp.binding.position(points))
        else:
            local.append(np.asarray(kp.neutral) @ rig.frame[:3, :3] + rig.frame[3, :3])
    return to_face(np.array(local), ref.frame)


def load_poses(neutral: str | Path, smiling: str | Path | None, *,
               rig_path: str | None = None) -> tuple[Pose, Pose]:
    """The neutral and smiling poses (``rig_path``: the rig in rigged pose assets that have several)."""
    if is_usd(neutral):
        if smiling is None:
            raise UsageError("a rigged neutral asset needs a SMILING pose")
        n_pose, n_rig = pose_from_asset(neutral, rig_path=rig_path)
        s_pose = pose_from_asset(smiling, reference=n_rig, rig_path=rig_path)[0] if is_usd(smiling) \
            else pose_from_table(smiling)
        return n_pose, s_pose
    n_pose = pose_from_table(neutral)
    if smiling is None:
        if n_pose.smiling is None:
            raise UsageError(f"{neutral} holds one pose: give the SMILING pose too")
        return n_pose, Pose(n_pose.labels, n_pose.smiling, str(neutral), n_pose.rotation, n_pose.rotation_order)
    s_pose = pose_from_asset(smiling, rig_path=rig_path)[0] if is_usd(smiling) else pose_from_table(smiling)
    return n_pose, s_pose


def measure_set(name: str, neutral: Pose, smiling: Pose, *, mode: str = "fapu", rotation=None,
                rotation_order: str | None = None, posed: bool = False, strict_paper: bool = False,
                notes: str = "") -> SmileSet:
    """A :class:`SmileSet` measured from two poses (the key points both have, profile order)."""
    missing = [l for l in neutral.labels if l not in smiling.labels]
    if missing:
        raise KeyPointError(f"the smiling pose lacks {', '.join(missing)}", file=smiling.source)
    labels = neutral.labels
    s_idx = [smiling.labels.index(l) for l in labels]
    if rotation is None:
        if posed and smiling.rotation is None:
            raise UsageError("a posed smiling face needs its head rotation")
        rotation = smiling.rotation if smiling.rotation is not None else np.zeros(3)
    order = rotation_order or smiling.rotation_order or "XYZ"
    m = params.measure(labels, neutral.positions, smiling.positions[s_idx], mode=mode,
                       rotation=rotation, rotation_order=order, posed=posed,
                       on_near_zero="error" if strict_paper else "fallback")
    source = neutral.source if neutral.source == smiling.source else f"{neutral.source} -> {smiling.source}"
    return SmileSet(name=name, labels=labels, parameters=m.parameters, mode=mode,
                    rotation=np.asarray(rotation, dtype=np.float64).reshape(3), rotation_order=order,
                    paper_fallbacks=m.paper_fallbacks,
                    provenance=Provenance("measured", source, now_iso(), f"usdsmile {__version__}", notes))


def fit_to(rig: FaceRig, smile: SmileSet, source: Pose | None = None) -> SmileSet:
    """``smile`` re-expressed on ``rig``: only its key points, smiling positions computed.

    ``source`` is the neutral pose the set was measured on: a paper-mode set then also falls
    back where ``rig``'s own neutral coordinates are near zero (``params.with_target_fallbacks``).
    """
    missing = [l for l in smile.labels if l not in rig.keypoints]
    if missing:
        raise KeyPointError(f"the face lacks key points {', '.join(missing)} of set {smile.name}",
                            file=rig.file, prim=rig.path)
    from usdsmile.author import refit

    if smile.mode == "paper" and source is not None:
        at = [source.labels.index(l) for l in smile.labels]
        parameters, fallbacks = params.with_target_fallbacks(
            smile.labels, source.positions[at], smile.parameters, smile.paper_fallbacks, rig.neutral(smile.labels))
        smile = smile.with_(parameters=parameters, paper_fallbacks=fallbacks)
    return refit(rig, smile)



# ---------------------------------------------------------------- the command


@dataclass
class MeasureResult:
    """What :func:`measure` did (``usdsmile measure``; ``to_json`` is its ``--json`` body)."""

    asset: str
    written: str | None
    rig: str
    smile: SmileSet
    target: str = ""
    diff: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        s = self.smile
        return {"asset": self.asset, "written": self.written, "dry_run": self.written is None,
                "rig": self.rig, "smile": s.name, "mode": s.mode, "keypoints": len(s.labels),
                "rotation": [float(x) for x in s.rotation], "rotation_order": s.rotation_order,
                "paper_fallbacks": list(s.paper_fallbacks), "source": s.provenance.source}


def smile_name(smile: str, custom: bool = False) -> str:
    """A catalogue type's id, or (``custom``) a studio type's name, which must be an identifier."""
    from usdsmile.core import catalogue

    if not custom:
        return catalogue.resolve(smile)
    from pxr import Sdf

    if not Sdf.Path.IsValidIdentifier(smile):
        raise UsageError(f"custom smile name {smile!r} must be an identifier (letters, digits, _)")
    return smile


def measure(neutral: str | os.PathLike, smiling: str | os.PathLike | None, smile: str, into: str | os.PathLike, *,
            custom: bool = False, mode: str = "fapu", rotation=None, rotation_order: str | None = None,
            posed: bool = False, strict_paper: bool = False, notes: str = "",
            out: str | os.PathLike | None = None, dry_run: bool = False, rig: str | None = None,
            pose_rig: str | None = None, blendshapes: str | dict | None = None) -> MeasureResult:
    """``usdsmile measure``: measure ``smile`` from the NEUTRAL and SMILING poses and store it on
    the rig of ``into`` (``rig``: which, in a stage with several; ``pose_rig``: the same for rigged
    poses), in place or in ``out`` sublayering it; ``dry_run`` writes nothing. ``blendshapes``
    ("mouthSmile_L=1,..."): the smiling pose is NEUTRAL posed with its own UsdSkel blend shapes
    (usdsmile.rigshapes)."""
    from usdsmile.usd import rigwrite, usdio
    from usdsmile.usd.edit import editing

    name = smile_name(smile, custom)
    if blendshapes is not None:
        if smiling is not None:
            raise UsageError("give SMILING or --from-blendshapes, not both")
        from usdsmile.rigshapes import poses

        n_pose, s_pose = poses(neutral, blendshapes, rig_path=pose_rig)
    else:
        n_pose, s_pose = load_poses(neutral, smiling, rig_path=pose_rig)
    measured = measure_set(name, n_pose, s_pose, mode=mode, rotation=rotation, rotation_order=rotation_order,
                           posed=posed, strict_paper=strict_paper, notes=notes)
    with editing(into, out, dry_run=dry_run, inputs=(neutral, smiling)) as edit:
        face = usdio.read_rig(edit.stage, rig, editable=True)
        stored = fit_to(face, measured, n_pose)
        rigwrite.write_smile_set(edit.stage.GetPrimAtPath(face.path), stored)
        diff = edit.diff() if dry_run else []
    return MeasureResult(str(into), None if dry_run else str(edit.target), face.path, stored,
                         target=str(edit.target), diff=diff)
