"""What every bake mode shares: the timeline of a face's smile sets, the motion on it, and
the record of what a bake did.

:func:`motion` is pure (face frame, no USD): the key points' tracks and the head rotation per
frame, each smile's full move from neutral and its head turn. The USD modes
(:mod:`usdsmile.bake`), the robot trajectory (:mod:`usdsmile.bake_trajectory`), the Live Link
take (:mod:`usdsmile.bake_livelink`) and the glTF clip (:mod:`usdsmile.export`) all start here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usdsmile.core import catalogue, timing
from usdsmile.core import rotation as euler
from usdsmile.core.errors import AssetError
from usdsmile.core.model import FaceRig
from usdsmile.core.rotation import per_segment_rotations, rotvec
from usdsmile.mesh import shapes
from usdsmile.usd.tokens import Set, set_attr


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
    rig: str = ""
    dry_run: bool = False
    outputs: list[str] = field(default_factory=list)  # the files written, or that a dry run would write
    diff: list[str] = field(default_factory=list)  # dry run of a USD mode: the new layer
    report: dict = field(default_factory=dict)  # trajectory: samples, re-timing, clamping

    def to_json(self) -> dict:
        return {"asset": self.asset, "rig": self.rig, "mode": self.mode, "fps": self.fps,
                "frames": list(self.frames), "written": self.written, "dry_run": self.dry_run,
                "outputs": self.outputs, "segments": self.segments,
                "moving_points": self.moving_points, "pivot": self.pivot, "eyes": self.eyes,
                "prims": self.prims, **({self.mode: self.report} if self.report else {})}


@dataclass(frozen=True)
class Motion:
    """Everything that moves, per frame of ``timeline`` (face frame, no USD)."""

    timeline: timing.Timeline
    head: np.ndarray  # (f, 3, 3) column-vector rotations about the pivot
    labels: tuple[str, ...]
    keypoints: np.ndarray  # (f, k, 3) face-frame positions, head rotation removed
    smiling: dict  # smile -> label -> (3,)
    deltas: np.ndarray  # (s, k, 3) each smile of the timeline's full move from neutral (0: not in the set)
    head_vectors: dict  # smile -> (3,) its head rotation as a rotation vector (radians)


def motion(rig: FaceRig, tl: timing.Timeline) -> Motion:
    """Head rotation and key-point tracks of the smiles of ``tl`` on ``rig``."""
    head_vecs = {}
    for name in tl.smiles:
        s = rig.smiles[name]
        try:
            head_vecs[name] = rotvec(euler.matrix(s.rotation, s.rotation_order))
        except ValueError as exc:
            raise AssetError(f"smile set {name}: {exc}", file=rig.file, prim=rig.path,
                             attribute=set_attr(Set.ROTATION, name)) from exc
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
    return Motion(tl, per_segment_rotations(tl, head_vecs), labels, tracks, smiling, deltas, head_vecs)


def timeline(rig: FaceRig, spec: str, frames, fps, curve, onset, offset) -> timing.Timeline:
    """The timeline of ``spec`` (bake's ``--smile``) over ``rig``'s sets (any spelling of a type)."""
    if not rig.smiles:
        raise AssetError("has no smile sets to bake", file=rig.file, prim=rig.path,
                         hint="usdsmile transfer gives it one; --library takes one from the smile library")
    resolve = lambda name: catalogue.select(name, rig.smiles, file=rig.file, prim=rig.path)  # noqa: E731
    return timing.build(spec, frames=frames, fps=fps, curve=curve, onset=onset, offset=offset,
                        resolve=resolve)


def with_library(rig: FaceRig, spec: str, library: bool) -> FaceRig:
    """``rig``, or with ``--library``: with the smile library's sets of the types ``spec`` names."""
    if not library:
        return rig
    from usdsmile.library.use import with_library as library_sets

    return library_sets(rig, spec)
