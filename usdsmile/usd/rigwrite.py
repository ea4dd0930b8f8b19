"""Write the usdSmile schema: a :class:`~usdsmile.core.model.FaceRig` and its smile sets onto a stage.

The inverse of :mod:`usdsmile.usd.usdio`'s reader, with the same names (:mod:`usdsmile.usd.tokens`).
"""

from __future__ import annotations

import numpy as np

from usdsmile import __version__
from usdsmile.core.errors import AssetError
from usdsmile.core.model import ORIGIN, FaceRig, SmileSet
from usdsmile.usd.tokens import (
    KEYPOINT_TYPE,
    RIG_TYPE,
    SET_API,
    set_attr,
    set_namespace,
)
from usdsmile.usd.tokens import KeyPoint as K
from usdsmile.usd.tokens import Rig as R
from usdsmile.usd.tokens import Set as S


def define_rig(stage, rig: FaceRig, rig_path: str):
    """Author ``rig`` (key points and smile sets) at ``rig_path`` on the stage's edit target."""
    from pxr import Gf, Sdf, Vt

    prim = stage.DefinePrim(rig_path, RIG_TYPE)
    if rig.mesh:
        prim.CreateRelationship(R.MESH, custom=False).SetTargets([Sdf.Path(rig.mesh)])
    prim.CreateAttribute(R.PROFILE, Sdf.ValueTypeNames.Token, custom=False, variability=Sdf.VariabilityUniform).Set(rig.profile)
    prim.CreateAttribute(R.TOPOLOGY, Sdf.ValueTypeNames.String, custom=False, variability=Sdf.VariabilityUniform).Set(rig.topology)
    prim.CreateAttribute(R.FACE_FRAME, Sdf.ValueTypeNames.Matrix4d, custom=False, variability=Sdf.VariabilityUniform).Set(
        Gf.Matrix4d(*np.asarray(rig.frame, dtype=float).reshape(16).tolist()))
    if rig.jaw_pivot is not None:
        prim.CreateAttribute(R.JAW_PIVOT, Sdf.ValueTypeNames.Point3d, custom=False,
                             variability=Sdf.VariabilityUniform).Set(Gf.Vec3d(*map(float, rig.jaw_pivot)))
    order = [ORIGIN] + list(rig.labels) if ORIGIN in rig.keypoints else list(rig.labels)
    for label in order:
        kp = rig.keypoints[label]
        child = stage.DefinePrim(f"{rig_path}/{label}", KEYPOINT_TYPE)
        child.CreateAttribute(K.NEUTRAL, Sdf.ValueTypeNames.Point3d, custom=False).Set(Gf.Vec3d(*map(float, kp.neutral)))
        b = kp.binding
        u = Sdf.VariabilityUniform
        child.CreateAttribute(K.BINDING, Sdf.ValueTypeNames.Token, custom=False, variability=u).Set(b.kind)
        if b.vertex_indices:
            child.CreateAttribute(K.VERTEX_INDICES, Sdf.ValueTypeNames.IntArray, custom=False, variability=u).Set(Vt.IntArray(list(b.vertex_indices)))
            child.CreateAttribute(K.WEIGHTS, Sdf.ValueTypeNames.DoubleArray, custom=False, variability=u).Set(Vt.DoubleArray(list(b.weights)))
        if b.face_index >= 0:
            child.CreateAttribute(K.FACE_INDEX, Sdf.ValueTypeNames.Int, custom=False, variability=u).Set(int(b.face_index))
        if b.eye:
            child.CreateRelationship(K.EYE, custom=False).SetTargets([Sdf.Path(b.eye)])
    for smile in rig.smiles.values():
        write_smile_set(prim, smile)
    return prim


def write_smile_set(rig, smile: SmileSet):
    """Apply SmileSetAPI:<name> to the rig prim and author every attribute of the set."""
    from pxr import Gf, Sdf, Vt

    if not Sdf.Path.IsValidIdentifier(smile.name):
        raise AssetError(f"smile set name {smile.name!r} is not a USD identifier", prim=str(rig.GetPath()))
    rig.ApplyAPI(SET_API, smile.name)
    u = Sdf.VariabilityUniform
    T = Sdf.ValueTypeNames

    def put(name, type_name, value):
        rig.CreateAttribute(set_attr(name, smile.name), type_name, custom=False, variability=u).Set(value)

    put(S.MODE, T.Token, smile.mode)
    put(S.KEY_POINTS, T.TokenArray, Vt.TokenArray(list(smile.labels)))
    put(S.PARAMETERS, T.Double3Array, Vt.Vec3dArray.FromNumpy(np.ascontiguousarray(smile.parameters, dtype=np.float64)))
    put(S.PAPER_FALLBACKS, T.TokenArray, Vt.TokenArray(list(smile.paper_fallbacks)))
    put(S.ROTATION, T.Double3, Gf.Vec3d(*map(float, smile.rotation)))
    put(S.ROTATION_ORDER, T.Token, smile.rotation_order)
    if smile.smiling is not None:
        put(S.SMILING, T.Point3dArray, Vt.Vec3dArray.FromNumpy(np.ascontiguousarray(smile.smiling, dtype=np.float64)))
    p = smile.provenance
    put(S.METHOD, T.Token, p.method)
    put(S.SOURCE, T.String, p.source)
    put(S.CREATED, T.String, p.created)
    put(S.TOOL, T.String, p.tool or f"usdsmile {__version__}")
    put(S.NOTES, T.String, p.notes)


def remove_smile_set(rig, name: str) -> None:
    rig.RemoveAPI(SET_API, name)
    for prop in list(rig.GetAuthoredPropertyNames()):
        if prop.startswith(set_namespace(name)):
            rig.RemoveProperty(prop)
