"""The pupils' gaze in a glTF export: the eyeballs turn toward the smiling pupils, as bake turns them.

Each pupil bound to an eye prim (``author --eyes``) turns that prim about its origin (the
eyeball's centre) by :func:`usdsmile.core.rotation.gaze_rotations`, the shortest turn from
the neutral pupil's direction to the smiling one's, scaled by the smile's weight: the same
function ``usdsmile bake`` writes ``xformOp:orient:smileGaze`` from. In the glTF the meshes
at or under the eye prim hang from a node ``Gaze_<label>`` at the centre, whose rotation the
animations turn.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from usdsmile.core.rotation import gaze_rotations


@dataclass
class Eye:
    label: str  # the pupil key point
    prim: str  # the eye prim
    centre: np.ndarray  # (3,) glTF
    meshes: list  # prims of the Parts that turn with it
    rotation: dict = field(default_factory=dict)  # smile -> (4,) quaternion x, y, z, w at the apex
    clip: np.ndarray | None = None  # (f, 4) over the baked clip


def _apex(name: str):
    """A one-frame timeline at ``name``'s apex (weight 1), for :func:`gaze_rotations`."""
    return SimpleNamespace(frames=np.array([0]), segments=(SimpleNamespace(smile=name),), smiles=(name,),
                           active=np.array([0]), weights=np.ones((1, 1)))


def eyes(stage, rig, parts, names, world_to_gltf, quat, smiling, timeline=None, cache=None) -> list[Eye]:
    """The :class:`Eye` of every pupil bound to an eye prim that some exported mesh lies at or
    under. ``quat``: face-frame column rotations (f, 3, 3) -> glTF quaternions (f, 4);
    ``smiling``: smile -> label -> smiling position (face frame); ``cache``: the caller's
    UsdGeom.XformCache."""
    from usdsmile.export import space
    from usdsmile.usd.animate import eye_centre_face, eye_prims
    from usdsmile.usd.spaces import local_to_world, xform_cache

    cache = xform_cache() if cache is None else cache
    skin_l2w = local_to_world(cache, stage.GetPrimAtPath(rig.mesh))
    out = []
    for label, prim in eye_prims(stage, rig):
        path = str(prim.GetPath())
        meshes = [p.prim for p in parts if p.follows_head and (p.prim == path or p.prim.startswith(path + "/"))]
        if not meshes:
            continue
        centre_world = local_to_world(cache, prim)[3, :3]
        centre_face = eye_centre_face(cache, rig, skin_l2w, prim)
        neutral = rig.keypoints[label].neutral
        eye = Eye(label, path, space.transform_points(centre_world[None], world_to_gltf)[0], meshes)
        for name in names:
            pupil = smiling[name].get(label)
            turn = gaze_rotations(_apex(name), centre_face, neutral, {} if pupil is None else {name: pupil})
            eye.rotation[name] = quat(turn)[0]
        if timeline is not None:
            pupils = {n: smiling[n][label] for n in timeline.smiles if label in smiling[n]}
            eye.clip = quat(gaze_rotations(timeline, centre_face, neutral, pupils))
        out.append(eye)
    return out
