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
    prim.CreateAttribute(R.BINDING_PROFILE, Sdf.ValueTypeNames.String, custom=False,
                         variability=Sdf.VariabilityUniform).Set(rig.binding_profile)
    prim.CreateAttribute(R.FACE_FRAME, Sdf.ValueTypeNames.Matrix4d, custom=False, variability=Sdf.VariabilityUniform).Set(
        Gf.Matrix4d(*np.asarray(rig.frame, dtype=float).reshape(16).tolist()))
    if rig.jaw_pivot is not None:
        prim.CreateAttribute(R.JAW_PIVOT, Sdf.ValueTypeNames.Point3d, custom=False,
                             variability=Sdf.VariabilityUniform).Set(Gf.Vec3d(*map(float, rig.jaw_pivot)))
    order = [ORIGIN] + list(rig.labels) if ORIGIN in rig.keypoints else list(rig.labels)
    for label in order:
        kp = rig.keypoints[label]
        child = stage.DefinePrim(f"{rig_path}/{label}", KEYPOINT_TYPE)
        b = kp.binding
        u = Sdf.VariabilityUniform
        child.CreateAttribute(K.NEUTRAL, Sdf.ValueTypeNames.Point3d, custom=False, variability=u).Set(
            Gf.Vec3d(*map(float, kp.neutral)))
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


def write_smile_set(rig, smile: SmileSet, *, check: bool = True):
    """Apply SmileSetAPI_1:<name> to the rig prim and author every attribute of the set.

    The set is written in the version that goes with the rig's (a version-0 SmileRig, not yet
    upgraded, gets a version-0 set: SmileSetAPI, no unitsVersion; :func:`set_schema_for`), and
    replaces any other version of the same set.

    The set is checked first (:func:`usdsmile.core.checks.check_smile_set`, against the rig's
    key points when it has them), so nothing validate would fail is written; ``check=False``
    is for the test fixtures of invalid assets."""
    from pxr import Gf, Sdf, Vt

    from usdsmile.core import checks
    from usdsmile.usd.usdio import keypoint_prims, stage_file
    from usdsmile.usd.versions import smile_set_schemas

    if not Sdf.Path.IsValidIdentifier(smile.name):
        raise AssetError(f"smile set name {smile.name!r} is not a USD identifier", prim=str(rig.GetPath()))
    if check:
        labels = [c.GetName() for c in keypoint_prims(rig) if c.GetName() != "O"]
        checks.check_smile_set(smile, file=stage_file(rig.GetStage()), prim=str(rig.GetPath()),
                               keypoints=labels or None)
    schema = set_schema_for(rig, smile)
    for name, other in smile_set_schemas(rig).items():
        if name == smile.name and other != schema:
            rig.RemoveAPI(other, name)
    rig.ApplyAPI(schema, smile.name)
    u = Sdf.VariabilityUniform
    T = Sdf.ValueTypeNames

    def put(name, type_name, value):
        rig.CreateAttribute(set_attr(name, smile.name), type_name, custom=False, variability=u).Set(value)

    from usdsmile.core.params import UNITS_VERSION

    if schema == SET_API:  # version 0 sets record no unit definitions (they are UNITS_VERSION_V0's)
        put(S.UNITS_VERSION, T.Int, UNITS_VERSION if smile.units_version is None else int(smile.units_version))
    put(S.MODE, T.Token, smile.mode)
    put(S.KEY_POINTS, T.TokenArray, Vt.TokenArray(list(smile.labels)))
    put(S.PARAMETERS, T.Double3Array, Vt.Vec3dArray.FromNumpy(np.ascontiguousarray(smile.parameters, dtype=np.float64)))
    put(S.PAPER_FALLBACKS, T.TokenArray, Vt.TokenArray(list(smile.paper_fallbacks)))
    put(S.ROTATION, T.Double3, Gf.Vec3d(*map(float, smile.rotation)))
    put(S.ROTATION_ORDER, T.Token, smile.rotation_order)
    if smile.smiling is not None:
        put(S.SMILING, T.Point3dArray, Vt.Vec3dArray.FromNumpy(np.ascontiguousarray(smile.smiling, dtype=np.float64)))
    else:  # a set rewritten without its smiling pose: the old one (here or in a weaker layer) must not stay
        old = rig.GetAttribute(set_attr(S.SMILING, smile.name))
        if old and old.HasAuthoredValue():
            old.Block()
    p = smile.provenance
    put(S.METHOD, T.Token, p.method)
    put(S.SOURCE, T.String, p.source)
    put(S.CREATED, T.String, p.created)
    put(S.TOOL, T.String, p.tool or f"usdsmile {__version__}")
    put(S.NOTES, T.String, p.notes)


def set_schema_for(rig, smile: SmileSet) -> str:
    """The SmileSetAPI version to write ``smile`` in on ``rig``: the current one, or version 0 on a
    version-0 rig (refused when the set's unit definitions are not version 0's)."""
    from usdsmile.core.params import UNITS_VERSION, UNITS_VERSION_V0
    from usdsmile.usd.tokens import SET_FAMILY, family_version, identifier

    if family_version(str(rig.GetTypeName()))[1] != 0:
        return SET_API
    units = UNITS_VERSION if smile.units_version is None else smile.units_version
    if units != UNITS_VERSION_V0:
        from usdsmile.usd.usdio import stage_file

        raise AssetError(f"smile set {smile.name} uses unit definitions version {units}, which a version-0 "
                         "SmileRig cannot record", file=stage_file(rig.GetStage()), prim=str(rig.GetPath()),
                         attribute=f"smileSet:{smile.name}:unitsVersion", hint="run usdsmile upgrade on the asset first")
    return identifier(SET_FAMILY, 0)


def remove_smile_set(rig, name: str) -> None:
    from usdsmile.usd.versions import smile_set_schemas

    rig.RemoveAPI(smile_set_schemas(rig).get(name, SET_API), name)
    for prop in list(rig.GetAuthoredPropertyNames()):
        if prop.startswith(set_namespace(name)):
            rig.RemoveProperty(prop)
