"""``usdsmile solve FACE --smile TYPE --vocabulary arkit``: a smile back to a blend-shape vocabulary.

Finds the weights in [0, 1] of the rig's own ARKit shapes whose key-point motion best
reproduces the smile's (:mod:`usdsmile.core.shapefit`: bounded least squares with a left/right
symmetry term and an L1 sparsity term; docs/arkit.md), and writes them three ways:

* ``OUT.json``: the 52 channels' weights, the rig's shape weights, the fit's error per key point;
* ``OUT.usda``: a layer over FACE with a SkelAnimation of ``blendShapeWeights`` (the rig's
  shape names) as the animation source of the Skeleton the mesh is bound to, so UsdSkel
  clients play the solved pose;
* ``OUT.csv``: a Live Link Face take (:mod:`usdsmile.core.livelink`) of one frame, the 52
  channels plus the set's head rotation.

:func:`solve_set` takes any parameter set (the face's own, or one from elsewhere);
:func:`solve` reads the named set off FACE's rig.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from usdsmile.core import arkit, livelink, shapefit
from usdsmile.core.errors import AssetError, UsageError
from usdsmile.core.model import SmileSet

VOCABULARIES = ("arkit",)
ANIMATION = "Solved_{smile}"


@dataclass
class Solution:
    """What a solve found (``to_json`` is the body of OUT.json and of ``--json``)."""

    face: str
    rig: str
    smile: str
    channels: dict[str, float]  # the 52 ARKit channels (0 where the rig lacks one)
    shapes: dict[str, float]  # the rig's shape names
    missing: list[str]  # ARKit channels the rig has no shape for
    labels: tuple[str, ...]
    target: np.ndarray  # (m, 3) smiling key points the set asks for, face frame
    posed: np.ndarray  # (m, 3) what the weights give
    eye_separation: float  # |LF - RF|
    rotation: np.ndarray  # degrees, the set's
    rotation_order: str
    terms: dict
    outputs: list[str] = field(default_factory=list)
    diff: list[str] = field(default_factory=list)

    @property
    def errors(self) -> np.ndarray:
        return np.linalg.norm(self.posed - self.target, axis=1)

    def head(self) -> dict[str, float]:
        """Live Link Face's head columns (radians) of the set's rotation (:func:`livelink.head_columns`)."""
        return livelink.head_columns(self.rotation, self.rotation_order)

    def to_json(self) -> dict:
        err = self.errors
        return {"face": self.face, "rig": self.rig, "smile": self.smile, "vocabulary": "arkit",
                "weights": {c: round(float(w), 9) for c, w in self.channels.items()},
                "rig_shapes": {n: round(float(w), 9) for n, w in self.shapes.items()},
                "channels_not_on_rig": list(self.missing),
                "head": {k: round(v, 9) for k, v in self.head().items()},
                "head_units": "radians, the rotation vector's components about the face frame's X, Y, Z",
                "terms": self.terms,
                "fit": {"keypoints": list(self.labels), "units": "fraction of the eye separation |LF-RF|",
                        "max": round(float(err.max() / self.eye_separation), 9) if len(err) else 0.0,
                        "rms": round(float(np.sqrt((err ** 2).mean()) / self.eye_separation), 9) if len(err) else 0.0,
                        "per_keypoint": {l: round(float(e / self.eye_separation), 9) for l, e in zip(self.labels, err)}},
                "outputs": list(self.outputs)}


def solve_set(face, smile: SmileSet, *, symmetry: float = shapefit.SYMMETRY,
              sparsity: float = shapefit.SPARSITY) -> Solution:
    """Solve ``smile`` (any parameter set) on ``face`` (a :class:`usdsmile.rigshapes.ShapedFace`)."""
    from usdsmile.measure import fit_to
    from usdsmile.rigshapes import arkit_model, keypoints_on

    if not (symmetry >= 0 and sparsity >= 0 and math.isfinite(symmetry) and math.isfinite(sparsity)):
        raise UsageError("--symmetry and --sparsity must be finite and not negative")
    model = arkit_model(face)
    stored = fit_to(face.rig, smile)
    labels = tuple(l for l in model.labels if l in stored.labels)
    if not labels:
        raise AssetError(f"set {smile.name} moves none of the key points the mesh's shapes move",
                         file=face.path, prim=face.rig.path)
    rows = np.concatenate([[3 * model.labels.index(l) + k for k in range(3)] for l in labels])
    neutral = face.rig.neutral(labels)
    target = np.array([stored.smiling[stored.labels.index(l)] for l in labels])
    index = {c: i for i, c in enumerate(model.channels)}
    pairs = [(index[lft], index[rgt]) for lft, rgt in arkit.pairs() if lft in index and rgt in index]
    fit = shapefit.solve(model.columns[rows], ((target - neutral) / model.size).reshape(-1), pairs=pairs,
                         symmetry=symmetry, sparsity=sparsity)
    shapes = {n: 0.0 for n in face.shapes.names if arkit.parse(n)}
    for channel, w in zip(model.channels, fit.weights):
        for n in model.shapes[channel]:
            shapes[n] = float(w)
    channels = {c: 0.0 for c in arkit.CHANNELS}
    channels.update({c: float(w) for c, w in zip(model.channels, fit.weights)})
    posed_all = keypoints_on(face.rig, face.pose({n: w for n, w in shapes.items() if w}))
    posed = posed_all[[face.rig.labels.index(l) for l in labels]]
    lf, rf = (face.rig.keypoints[l].neutral for l in ("LF", "RF"))
    return Solution(face.path, face.rig.path, smile.name, channels, shapes,
                    [c for c in arkit.CHANNELS if c not in index], labels, target, posed,
                    float(np.linalg.norm(np.asarray(lf) - np.asarray(rf))), np.asarray(smile.rotation, dtype=float),
                    smile.rotation_order,
                    {"symmetry": symmetry, "sparsity": sparsity, "ridge": shapefit.RIDGE, "bounds": [0.0, 1.0],
                     "pairs": len(pairs), "cost": fit.cost})


def default_stem(face: str | os.PathLike, smile: str) -> Path:
    """``<stem>.<smile>.arkit`` beside FACE (beside its package for a file inside one)."""
    from usdsmile.usd.edit import beside

    return beside(face, f".{smile}.arkit")


def outputs(out: str | os.PathLike | None, face, smile: str) -> tuple[Path, Path, Path]:
    """OUT.json, OUT.usda, OUT.csv (OUT: a stem, or a path ending in one of them)."""
    base = Path(out) if out is not None else default_stem(face, smile)
    if base.suffix.lower() in (".json", ".usda", ".usdc", ".usd", ".csv"):
        base = base.with_suffix("")
    return tuple(base.with_name(base.name + s) for s in (".json", ".usda", ".csv"))


def write_animation(stage, sol: Solution, mesh_path: str, time: float = 1.0) -> str:
    """The solved weights as a SkelAnimation, the animation source of the mesh's Skeleton."""
    from pxr import UsdSkel, Vt

    from usdsmile.usd import skel as skelio

    skeleton = UsdSkel.BindingAPI(stage.GetPrimAtPath(mesh_path)).GetInheritedSkeleton()
    if not skeleton:
        raise AssetError("the mesh is bound to no Skeleton: UsdSkel plays blend shapes through one",
                         file=sol.face, prim=mesh_path, attribute="skel:skeleton")
    joints = list(skeleton.GetJointsAttr().Get() or [])
    rest = skeleton.GetRestTransformsAttr().Get()
    if rest is None or len(rest) != len(joints):
        raise AssetError("the Skeleton's restTransforms do not match its joints",
                         file=sol.face, prim=str(skeleton.GetPath()), attribute="restTransforms")
    path = f"{skeleton.GetPath()}/{ANIMATION.format(smile=sol.smile)}"
    anim = UsdSkel.Animation.Define(stage, path)
    anim.CreateJointsAttr().Set(Vt.TokenArray(joints))
    t, r, s = UsdSkel.DecomposeTransforms(rest)
    anim.CreateTranslationsAttr().Set(t)  # joint transforms authored: Hydra 2 draws nothing without them
    anim.CreateRotationsAttr().Set(r)
    anim.CreateScalesAttr().Set(s)
    names = list(sol.shapes)
    anim.CreateBlendShapesAttr().Set(Vt.TokenArray(names))
    anim.CreateBlendShapeWeightsAttr().Set(
        Vt.FloatArray.FromNumpy(np.array([sol.shapes[n] for n in names], dtype=np.float32)), time)
    skelio.set_animation_source(stage, str(skeleton.GetPath()), path)
    stage.SetStartTimeCode(time)
    stage.SetEndTimeCode(time)
    return path


def solve(face: str | os.PathLike, smile: str | SmileSet, *, vocabulary: str = "arkit",
          out: str | os.PathLike | None = None, rig: str | None = None, fps: float = 60.0,
          symmetry: float = shapefit.SYMMETRY, sparsity: float = shapefit.SPARSITY,
          dry_run: bool = False) -> Solution:
    """``usdsmile solve``: the set ``smile`` (a name on FACE's rig, or a SmileSet) as weights of
    FACE's ARKit shapes, written to OUT.json, OUT.usda (over FACE) and OUT.csv."""
    import json

    from usdsmile.core import atomic, catalogue
    from usdsmile.rigshapes import open_face
    from usdsmile.usd.edit import check_not_input, editing

    if vocabulary not in VOCABULARIES:
        raise UsageError(f"vocabulary {vocabulary!r} is not one of {', '.join(VOCABULARIES)}")
    f = open_face(face, rig)
    if isinstance(smile, SmileSet):
        smile_set = smile
    else:
        smile_set = f.rig.smiles[catalogue.select(smile, f.rig.smiles, file=str(face), prim=f.rig.path)]
    sol = solve_set(f, smile_set, symmetry=symmetry, sparsity=sparsity)
    json_path, usd_path, csv_path = outputs(out, face, sol.smile)
    for p in (json_path, csv_path):
        check_not_input(p, (f.stage,))
        atomic.check_writable(p)
    livelink.timecode(0, fps)  # a bad rate fails before anything is written
    sol.outputs = [str(json_path), str(usd_path), str(csv_path)]
    with editing(face, usd_path, dry_run=dry_run) as edit:
        write_animation(edit.stage, sol, f.rig.mesh)
        if dry_run:
            sol.diff = edit.diff()
    if not dry_run:
        frame = {**{n: w for n, w in sol.channels.items()}, **sol.head()}
        livelink.write(csv_path, [frame], fps)
        atomic.write_text(json_path, json.dumps(sol.to_json(), indent=1) + "\n")
    return sol
