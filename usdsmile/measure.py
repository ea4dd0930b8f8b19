"""Measure a smile parameter set from a neutral and a smiling pose (:mod:`usdsmile.poses`),
and store it.
"""

from __future__ import annotations

import datetime as _dt
import os
from dataclasses import dataclass, field

import numpy as np

from usdsmile import __version__
from usdsmile.core import params
from usdsmile.core.errors import KeyPointError, UsageError
from usdsmile.core.model import FaceRig, Provenance, SmileSet
from usdsmile.poses import (  # noqa: F401 (keypoints_on, pose_from_asset, pose_from_table: measure's API)
    Pose,
    keypoints_on,
    load_poses,
    pose_from_asset,
    pose_from_table,
)


def now_iso() -> str:
    """Now in UTC, or ``SOURCE_DATE_EPOCH`` when set (reproducible outputs: docs/batch.md)."""
    from usdsmile.core import environment

    epoch = environment.get("SOURCE_DATE_EPOCH")
    if epoch is not None:
        return _dt.datetime.fromtimestamp(epoch, _dt.timezone.utc).isoformat().replace("+00:00", "Z")
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")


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
