"""A :class:`usdsmile.export.gather.Scene` <-> a glTF 2.0 binary (``.glb``), through pygltflib.

Layout of what :func:`write_glb` writes (docs/export.md):

* scene ``usdsmile`` -> node ``Face`` -> node ``Head`` (at O, the head rotation's centre;
  its ``rotation`` is what the animations turn) -> node ``HeadOffset`` (back by O) -> one
  node per USD mesh (named by its prim path) and node ``KeyPoints`` with a child per key
  point (``LA`` ... ``K``, at its neutral position); a ``static`` attached mesh hangs from
  ``Face`` instead, as it does not turn with the head; the meshes at or under a pupil's eye
  prim hang from ``Gaze_<pupil>`` (at the eyeball's centre, turned by the gaze) ->
  ``GazeOffset_<pupil>``.
* each mesh: POSITION, NORMAL, TEXCOORD_0 (where the asset has ``primvars:st``), one morph
  target per smile (POSITION offsets), ``extras.targetNames`` the smiles in target order;
  ``_USD_POINT`` (the USD point of each vertex) where faceVarying UVs split points.
* animations: one per smile (``<type>``: 0 -> 1 s, neutral -> apex: morph weight, head
  rotation, key points) and, with a baked clip, ``bake`` (one key per frame).
* ``asset.extras.usdsmile``: the source asset, rig, metersPerUnit, upAxis, smiles; each mesh
  node's ``extras.usdsmile``: its prim, mode and ``toGltf`` (its USD local space -> glTF,
  row-vector 4x4, row-major), so :func:`read_glb` maps offsets back to USD's space.
"""

from __future__ import annotations

import json
import os

import numpy as np

from usdsmile.core.errors import InputError, MissingDependencyError

FLOAT, UINT = 5126, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
FORMAT = "usdsmile.glb"


def pygltflib():
    """The pygltflib module, or one line saying how to install it."""
    try:
        import pygltflib as module
    except ImportError:
        raise MissingDependencyError("glTF needs pygltflib, which is not installed: "
                                     "pip install 'usdsmile[export]'") from None
    return module


class _Blob:
    """The binary chunk and its buffer views / accessors, 4-byte aligned."""

    def __init__(self, gltf):
        self.gltf, self.chunks, self.size = gltf, [], 0

    def accessor(self, data, kind: str, *, target=None, minmax: bool = False) -> int:
        from pygltflib import Accessor, BufferView

        data = np.ascontiguousarray(data)
        ctype = UINT if data.dtype == np.uint32 else FLOAT
        raw = data.tobytes()
        view = BufferView(buffer=0, byteOffset=self.size, byteLength=len(raw), target=target)
        self.chunks.append(raw)
        self.size += len(raw)
        pad = -len(raw) % 4
        if pad:
            self.chunks.append(b"\0" * pad)
            self.size += pad
        self.gltf.bufferViews.append(view)
        count = len(data) if data.ndim else 1
        acc = Accessor(bufferView=len(self.gltf.bufferViews) - 1, componentType=ctype, count=count, type=kind)
        if minmax and count:
            flat = data.reshape(count, -1)
            acc.min = [float(x) for x in flat.min(axis=0)]
            acc.max = [float(x) for x in flat.max(axis=0)]
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def bytes(self) -> bytes:
        return b"".join(self.chunks)


def _node(gltf, **kw) -> int:
    from pygltflib import Node

    gltf.nodes.append(Node(**kw))
    return len(gltf.nodes) - 1


def build(scene):
    """The pygltflib ``GLTF2`` of ``scene`` (binary chunk set)."""
    pygltflib()
    from pygltflib import GLTF2, Asset, Attributes, Buffer, Material, Mesh, PbrMetallicRoughness, Primitive
    from pygltflib import Scene as GScene

    from usdsmile import __version__

    gltf = GLTF2(asset=Asset(version="2.0", generator=f"usdsmile {__version__}"))
    gltf.asset.extras = {"usdsmile": {"format": FORMAT, "version": 1, "asset": scene.asset, "rig": scene.rig,
                                      "metersPerUnit": scene.meters_per_unit, "upAxis": scene.up_axis,
                                      "smiles": list(scene.smiles), "sources": dict(scene.sources)}}
    blob = _Blob(gltf)
    gltf.materials.append(Material(name="skin", doubleSided=True, pbrMetallicRoughness=PbrMetallicRoughness(
        baseColorFactor=[0.86, 0.68, 0.58, 1.0], metallicFactor=0.0, roughnessFactor=0.7)))
    head_children, face_children, morph_nodes, node_of = [], [], [], {}
    for part in scene.parts:
        attrs = Attributes(POSITION=blob.accessor(part.positions, "VEC3", target=ARRAY_BUFFER, minmax=True),
                           NORMAL=blob.accessor(part.normals, "VEC3", target=ARRAY_BUFFER))
        if part.uvs is not None:
            attrs.TEXCOORD_0 = blob.accessor(part.uvs, "VEC2", target=ARRAY_BUFFER)
        if part.point_of_vertex is not None:
            setattr(attrs, "_USD_POINT", blob.accessor(part.point_of_vertex.astype(np.float32), "SCALAR",
                                                      target=ARRAY_BUFFER))
        names = [n for n in scene.smiles if n in part.targets]
        targets = [{"POSITION": blob.accessor(part.targets[n], "VEC3", target=ARRAY_BUFFER, minmax=True)}
                   for n in names]
        prim = Primitive(attributes=attrs, indices=blob.accessor(part.indices, "SCALAR",
                                                                 target=ELEMENT_ARRAY_BUFFER),
                         material=0, mode=4, targets=targets or None)
        gltf.meshes.append(Mesh(name=part.prim, primitives=[prim], weights=[0.0] * len(names) or None,
                                extras={"targetNames": names} if names else {}))
        node = _node(gltf, name=part.prim, mesh=len(gltf.meshes) - 1,
                     extras={"usdsmile": {"prim": part.prim, "mode": part.mode,
                                          "toGltf": [float(x) for x in part.to_gltf.reshape(-1)]}})
        node_of[part.prim] = node
        (head_children if part.follows_head else face_children).append(node)
        if names:
            morph_nodes.append((node, names))
    kp_nodes = []
    for i, label in enumerate(scene.labels):
        kp_nodes.append(_node(gltf, name=label, translation=[float(x) for x in scene.neutral[i]], extras={
            "usdsmile": {"keyPoint": label, "smiling": {n: [float(x) for x in scene.smiling[n][i]]
                                                        for n in scene.smiles}}}))
    keypoints = _node(gltf, name="KeyPoints", children=kp_nodes)
    eye_nodes = []
    for eye in scene.eyes:  # the eyeballs turn about their centres (gaze), inside the head's turn
        turned = [node_of[m] for m in eye.meshes]
        head_children = [n for n in head_children if n not in turned]
        c = [float(x) for x in eye.centre]
        back = _node(gltf, name=f"GazeOffset_{eye.label}", translation=[-x for x in c], children=turned)
        eye_nodes.append(_node(gltf, name=f"Gaze_{eye.label}", translation=c, rotation=[0.0, 0.0, 0.0, 1.0],
                               children=[back], extras={"usdsmile": {"pupil": eye.label, "prim": eye.prim, "gaze": {
                                   n: [float(x) for x in q] for n, q in eye.rotation.items()}}}))
    head_children += eye_nodes
    pivot = [float(x) for x in scene.pivot]
    offset = _node(gltf, name="HeadOffset", translation=[-x for x in pivot], children=head_children + [keypoints])
    head = _node(gltf, name="Head", translation=pivot, rotation=[0.0, 0.0, 0.0, 1.0], children=[offset],
                 extras={"usdsmile": {"pivot": "O", "front": list(scene.front), "up": list(scene.up), "rotation": {n: [float(x) for x in q]
                                                                for n, q in scene.head.items()}}})
    face = _node(gltf, name="Face", children=[head] + face_children)
    gltf.scenes.append(GScene(name="usdsmile", nodes=[face]))
    gltf.scene = 0
    for j, name in enumerate(scene.smiles):
        w = np.zeros((2, len(scene.smiles)))
        w[1, j] = 1.0
        quats = np.array([[0.0, 0.0, 0.0, 1.0], scene.head[name]])
        kps = np.stack([scene.neutral, scene.smiling[name]])
        gazes = [np.array([[0.0, 0.0, 0.0, 1.0], eye.rotation[name]]) for eye in scene.eyes]
        _animation(gltf, blob, name, np.array([0.0, 1.0]), w, quats, kps, scene, head, kp_nodes, morph_nodes,
                   gaze=list(zip(eye_nodes, gazes)))
    if scene.clip is not None:
        c = scene.clip
        _animation(gltf, blob, c.name, c.times, c.weights, c.head, c.keypoints, scene, head, kp_nodes,
                   morph_nodes, extras={"frames": list(c.frames), "fps": c.fps},
                   gaze=[(n, e.clip) for n, e in zip(eye_nodes, scene.eyes)])
    gltf.buffers.append(Buffer(byteLength=blob.size))
    gltf.set_binary_blob(memoryview(blob.bytes()))  # pygltflib slices it per view: no copies
    return gltf


def _unit(q) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return (q / np.linalg.norm(q, axis=1, keepdims=True)).astype(np.float32)


def _animation(gltf, blob, name, times, weights, quats, keypoints, scene, head, kp_nodes, morph_nodes, extras=None,
               gaze=()):
    from pygltflib import Animation, AnimationChannel, AnimationChannelTarget, AnimationSampler

    anim = Animation(name=name, channels=[], samplers=[], extras=extras or {})
    t = blob.accessor(np.asarray(times, dtype=np.float32), "SCALAR", minmax=True)

    def channel(node, path, values, kind):
        anim.samplers.append(AnimationSampler(input=t, output=blob.accessor(values, kind), interpolation="LINEAR"))
        anim.channels.append(AnimationChannel(sampler=len(anim.samplers) - 1,
                                              target=AnimationChannelTarget(node=node, path=path)))

    for node, names in morph_nodes:
        cols = [scene.smiles.index(n) for n in names]
        channel(node, "weights", np.asarray(weights, dtype=np.float32)[:, cols].reshape(-1), "SCALAR")
    channel(head, "rotation", _unit(quats), "VEC4")
    for node, q in gaze:
        channel(node, "rotation", _unit(q), "VEC4")
    for i, node in enumerate(kp_nodes):
        channel(node, "translation", np.asarray(keypoints[:, i], dtype=np.float32), "VEC3")
    gltf.animations.append(anim)


def write_glb(scene, path: str | os.PathLike) -> int:
    """Write ``scene`` as a GLB at ``path`` (atomically); returns its size in bytes."""
    from usdsmile.core import atomic

    chunks = build(scene).save_to_bytes()
    with atomic.replacing(path) as tmp:
        with open(tmp, "wb") as f:
            for c in chunks:
                f.write(c)
    return sum(len(c) for c in chunks)


# ---------------------------------------------------------------- reading back


def _accessor_array(gltf, blob: bytes, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc.type]
    dtype = {FLOAT: np.float32, UINT: np.uint32}[acc.componentType]
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    arr = np.frombuffer(blob, dtype=dtype, count=acc.count * width, offset=start)
    return arr.reshape(acc.count, width) if width > 1 else arr


def read_glb(path: str | os.PathLike) -> dict:
    """What :func:`write_glb` wrote: ``{"smiles", "asset", "meshes": {prim: {"mode", "to_gltf" (4, 4),
    "positions", "point_of_vertex" (or None), "targets": {smile: (v, 3) float32 glTF offsets}}},
    "keypoints": {label: (3,)}, "animations": [names]}``. A file usdsmile did not write, or a
    broken one, raises :class:`InputError`."""
    GLTF2 = pygltflib().GLTF2

    try:
        gltf = GLTF2.load_binary(os.fspath(path))
    except (OSError, ValueError, KeyError, json.JSONDecodeError, TypeError) as exc:
        raise InputError(f"not a readable glTF binary: {exc}", file=str(path)) from None
    info = (gltf.asset.extras or {}).get("usdsmile") if gltf.asset else None
    if not info or info.get("format") != FORMAT:
        raise InputError("not a glTF file usdsmile export wrote (no asset.extras.usdsmile)", file=str(path))
    blob = gltf.binary_blob()
    meshes = {}
    for node in gltf.nodes:
        meta = (node.extras or {}).get("usdsmile", {})
        if node.mesh is None or "prim" not in meta:
            continue
        mesh = gltf.meshes[node.mesh]
        prim = mesh.primitives[0]
        names = (mesh.extras or {}).get("targetNames", [])
        point_acc = getattr(prim.attributes, "_USD_POINT", None)
        meshes[meta["prim"]] = {
            "mode": meta.get("mode"), "to_gltf": np.array(meta["toGltf"], dtype=np.float64).reshape(4, 4),
            "positions": _accessor_array(gltf, blob, prim.attributes.POSITION),
            "point_of_vertex": None if point_acc is None else _accessor_array(gltf, blob, point_acc).astype(np.int64),
            "targets": {n: _accessor_array(gltf, blob, t["POSITION"]) for n, t in zip(names, prim.targets or [])},
        }
    keypoints = {n.name: np.array(n.translation, dtype=np.float64) for n in gltf.nodes
                 if (n.extras or {}).get("usdsmile", {}).get("keyPoint")}
    return {"smiles": list(info.get("smiles", [])), "asset": info.get("asset"), "meshes": meshes,
            "keypoints": keypoints, "animations": [a.name for a in gltf.animations],
            "metersPerUnit": info.get("metersPerUnit"), "upAxis": info.get("upAxis")}


def point_offsets(mesh: dict, smile: str, n_points: int | None = None, *, usd_space: bool = False) -> np.ndarray:
    """(n, 3) offsets of each USD point of a mesh :func:`read_glb` returned (glTF space, or the
    mesh's own USD space with ``usd_space``); the first vertex of a split point speaks for it."""
    off = np.asarray(mesh["targets"][smile], dtype=np.float32)
    pov = mesh["point_of_vertex"]
    if pov is not None:
        n = int(pov.max()) + 1 if n_points is None else n_points
        dense = np.zeros((n, 3), dtype=np.float32)
        first = np.unique(pov, return_index=True)[1]
        dense[pov[first]] = off[first]
        off = dense
    if usd_space:
        off = (off.astype(np.float64) @ np.linalg.inv(mesh["to_gltf"][:3, :3])).astype(np.float32)
    return off
