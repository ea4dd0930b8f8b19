"""A face's own blend shapes as poses: ``measure FACE --from-blendshapes "mouthSmile_L=1,..."``
and the linear key-point model ``usdsmile solve`` fits (docs/arkit.md).

The rig's mesh is posed with the weights through UsdSkel's BlendShapeQuery
(:class:`usdsmile.usd.blendshapes.RigShapes`), and the key points are read off the posed
mesh through the rig's own bindings, exactly as :func:`usdsmile.poses.pose_from_asset`
reads them off a posed asset; the measure path is then the usual one.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from usdsmile.core import arkit
from usdsmile.core.errors import AssetError, InputError
from usdsmile.core.model import FaceRig
from usdsmile.poses import keypoints_on  # noqa: F401  (rigshapes.keypoints_on: the measure path's)


def parse_weights(spec: str | dict, *, what: str = "--from-blendshapes") -> dict[str, float]:
    """``"mouthSmile_L=1,cheekSquint_L=0.6"`` (or a dict) -> {name: weight}, each in [0, 1]."""
    if isinstance(spec, dict):
        items = list(spec.items())
    else:
        items = []
        for part in (p.strip() for p in str(spec).split(",")):
            if not part:
                continue
            name, eq, value = part.partition("=")
            if not eq or not name.strip():
                raise InputError(f"{what}: {part!r} is not NAME=WEIGHT")
            try:
                items.append((name.strip(), float(value)))
            except ValueError:
                raise InputError(f"{what}: weight {value.strip()!r} of {name.strip()} is not a number") from None
    if not items:
        raise InputError(f"{what}: no NAME=WEIGHT given")
    out: dict[str, float] = {}
    for name, w in items:
        w = float(w)
        if not (math.isfinite(w) and 0.0 <= w <= 1.0):
            raise InputError(f"{what}: weight {w!r} of {name} is outside [0, 1]")
        if name in out:
            raise InputError(f"{what}: {name} is given twice")
        out[name] = w
    return out


@dataclass
class ShapedFace:
    """A rigged face with blend shapes on its rig's mesh, opened once."""

    path: str
    stage: object
    rig: FaceRig
    points: np.ndarray  # the mesh's rest points, mesh-local
    shapes: object  # usdsmile.usd.blendshapes.RigShapes
    model: Model | None = field(default=None, repr=False)  # arkit_model's, built on first use

    def weights_for(self, requested: dict[str, float]) -> dict[str, float]:
        """Requested names (any spelling) -> the rig's shape names; one line naming the misses."""
        try:
            return arkit.match(requested, self.shapes.names)
        except KeyError as exc:
            name = exc.args[0]
            import difflib

            stem = arkit.key(name).lower()
            near = [n for n in self.shapes.names if arkit.key(n).lower().startswith(stem)] or \
                difflib.get_close_matches(name, self.shapes.names, n=3, cutoff=0.6)
            hint = f"the rig has {', '.join(near[:4])}" if near else f"the rig has {len(self.shapes.names)} shapes"
            raise AssetError(f"no blend shape {name} on the mesh", file=self.path, prim=self.rig.mesh,
                             attribute="skel:blendShapes", hint=hint) from None

    def pose(self, weights: dict[str, float]) -> np.ndarray:
        """Mesh-local points posed with {rig shape name: weight}."""
        return self.shapes.pose(self.points, weights)


def open_face(path: str | os.PathLike, rig_path: str | None = None, *, flag: str = "--rig",
              stage=None) -> ShapedFace:
    """The face at ``path`` (``stage``: already opened), its rig (``rig_path`` in a stage with
    several) and its mesh's blend shapes."""
    from usdsmile.usd import blendshapes
    from usdsmile.usd.rigchecks import check_rest_pose
    from usdsmile.usd.usdio import check_bindings, open_stage, read_mesh, read_rig

    stage = open_stage(path) if stage is None else stage
    rig = read_rig(stage, rig_path, flag=flag)
    mesh = read_mesh(stage, rig.mesh)
    check_bindings(rig, mesh)
    check_rest_pose(rig, mesh)
    try:
        shapes = blendshapes.RigShapes(stage, rig.mesh, len(mesh.points))
    except AssetError as exc:
        raise type(exc)(exc.message, file=str(path), prim=exc.prim, attribute=exc.attribute, hint=exc.hint) from None
    return ShapedFace(str(path), stage, rig, np.asarray(mesh.points, dtype=np.float64), shapes)


def poses(face: str | os.PathLike, spec: str | dict, *, rig_path: str | None = None):
    """(neutral Pose, smiling Pose) of ``face`` at rest and posed with the weights ``spec``."""
    from usdsmile.poses import Pose

    requested = parse_weights(spec)
    f = open_face(face, rig_path, flag="--pose-rig")
    weights = f.weights_for(requested)
    text = ",".join(f"{n}={w:g}" for n, w in requested.items())
    neutral = Pose(f.rig.labels, keypoints_on(f.rig, f.points), str(face))
    smiling = Pose(f.rig.labels, keypoints_on(f.rig, f.pose(weights)), f"{face} blend shapes {text}")
    return neutral, smiling


# ---------------------------------------------------------------- the linear model (solve)


@dataclass(frozen=True)
class Model:
    """Key-point motion per ARKit channel: ``columns`` (3 m, c) in ES, key points ``labels``."""

    channels: tuple[str, ...]
    shapes: dict  # channel -> the rig's shape names that make it
    labels: tuple[str, ...]  # the on-mesh key points the columns move
    columns: np.ndarray
    size: float  # ES of the face (face-frame units)


def arkit_model(f: ShapedFace) -> Model:
    """The rig's ARKit channels (arkit.channels_of the mesh's shapes) as key-point motion
    (built once per face: a Live Link bake solves many weights of a smile on one face)."""
    from usdsmile.mesh.shapes import face_size

    if f.model is not None:
        return f.model

    by_channel = arkit.channels_of(f.shapes.names)
    if not by_channel:
        raise AssetError("the mesh has no ARKit-named blend shapes", file=f.path, prim=f.rig.mesh,
                         attribute="skel:blendShapes", hint="name them as ARKit does (mouthSmileLeft, mouthSmile_L, ...)")
    labels = tuple(l for l in f.rig.labels if f.rig.keypoints[l].binding.on_mesh)
    at = [f.rig.labels.index(l) for l in labels]
    rest = keypoints_on(f.rig, f.points)[at]
    size = face_size(f.rig)
    cols = []
    for channel, names in by_channel.items():
        posed = keypoints_on(f.rig, f.pose(dict.fromkeys(names, 1.0)))[at]
        cols.append(((posed - rest) / size).reshape(-1))
    f.model = Model(tuple(by_channel), by_channel, labels, np.stack(cols, axis=1), size)
    return f.model
