"""Bench: glTF export of a ~1M-point face vs writing the same arrays to a USD layer.

    .venv/bin/python bench/export.py [--kind ict3] [--smiles 2] [--repeat 3]

The face is built at run time (bench/_faces.py: the ICT-FaceKit head Loop-subdivided three
times, 899,000 points; ``--kind`` picks another), with per-point UVs and ``--smiles``
dense offset fields (smooth bumps; the writers' cost does not depend on their values).

* baseline: a new .usdc layer with the Mesh (points, faceVertexCounts/Indices, normals,
  primvars:st, extent) and one UsdSkel BlendShape per smile (dense offsets): what
  transfer/bake write.
* export: from that layer on disk, what ``usdsmile export`` does per mesh: read the mesh
  and its BlendShapes, carry them to glTF space (metres, +Y up), compute vertex normals,
  build the glTF (pygltflib) and write the GLB (:mod:`usdsmile.export.gather`,
  :mod:`usdsmile.export.gltfio`); and the GLB writing alone, from arrays in memory.

The best of ``--repeat`` runs of each; ratio = export / baseline (goal: <= 2).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def write_usd(path: Path, pts, tris, normals, uv, offsets: dict) -> None:
    from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.Xform.Define(stage, "/Face")
    mesh = UsdGeom.Mesh.Define(stage, "/Face/Face")
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
    mesh.CreatePointsAttr().Set(Vt.Vec3fArray.FromNumpy(f32(pts)))
    mesh.CreateFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(tris), 3, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(tris.ravel(), dtype=np.int32)))
    mesh.CreateNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(f32(normals)))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.CreateExtentAttr().Set(Vt.Vec3fArray.FromNumpy(f32([pts.min(axis=0), pts.max(axis=0)])))
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
    st.Set(Vt.Vec2fArray.FromNumpy(f32(uv)))
    for name, off in offsets.items():
        shape = UsdSkel.BlendShape.Define(stage, f"/Face/Face/Smile_{name}")
        shape.CreateOffsetsAttr().Set(Vt.Vec3fArray.FromNumpy(f32(off)))
        shape.CreatePointIndicesAttr().Set(Vt.IntArray())
    stage.GetRootLayer().Save()


def scene_from_layer(path: Path, names):
    """What export gathers for one mesh, read from the layer on disk."""
    from pxr import UsdGeom

    from usdsmile.export import gather, space
    from usdsmile.usd import skel, usdio

    stage = usdio.open_stage(path)
    w2g = space.world_to_gltf(UsdGeom.GetStageMetersPerUnit(stage), UsdGeom.GetStageUpAxis(stage))
    part = gather.read_part(stage, "/Face/Face", "skin", np.eye(4), w2g)
    n = len(usdio.read_mesh(stage, "/Face/Face", topology=False).points)
    for name in names:
        part.targets[name] = gather.part_offsets(part, skel.read_blend_shape(stage, "/Face/Face", name, n))
    return gather.Scene(str(path), "/Face/SmileRig", 0.01, "Y", list(names), [part], np.zeros(3),
                        {n: np.array([0.0, 0.0, 0.0, 1.0]) for n in names}, [], np.zeros((0, 3)),
                        {n: np.zeros((0, 3)) for n in names}, {n: "blendshape" for n in names})


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kind", default="ict3")
    ap.add_argument("--smiles", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    import _faces

    from usdsmile.export import gltfio, space

    t = time.perf_counter()
    pts, tris, _ = _faces.mesh(args.kind)
    tris = np.asarray(tris, dtype=np.int64)
    normals = space.vertex_normals(pts, tris)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    uv = (pts[:, :2] - lo[:2]) / (hi[:2] - lo[:2])
    centre = (lo + hi) / 2
    offsets = {}
    for k in range(args.smiles):
        bump = np.exp(-np.sum((pts - centre - (k - 0.5) * (hi - lo) * 0.2) ** 2, axis=1) / (0.02 * np.sum((hi - lo) ** 2)))
        offsets[f"smile{k}"] = bump[:, None] * np.array([0.3, 0.5, 0.2]) * (k + 1)
    print(f"face {args.kind}: {len(pts):,} points, {len(tris):,} triangles, {args.smiles} smiles "
          f"(built in {time.perf_counter() - t:.1f} s)")
    with tempfile.TemporaryDirectory() as tmp:
        layer, glb = Path(tmp) / "face.usdc", Path(tmp) / "face.glb"
        usd_s = best(lambda: write_usd(layer, pts, tris, normals, uv, offsets), args.repeat)
        holder = {"read": []}

        def export():
            t = time.perf_counter()
            holder["scene"] = scene_from_layer(layer, list(offsets))
            holder["read"].append(time.perf_counter() - t)
            holder["bytes"] = gltfio.write_glb(holder["scene"], glb)

        exp_s = best(export, args.repeat)
        write_s = best(lambda: gltfio.write_glb(holder["scene"], glb), args.repeat)
        print(f"USD layer (.usdc, {layer.stat().st_size / 1e6:.1f} MB)            {usd_s:7.3f} s   (baseline)")
        print(f"export: read layer + convert + GLB ({holder['bytes'] / 1e6:.1f} MB) {exp_s:7.3f} s   "
              f"ratio {exp_s / usd_s:.2f}  (goal <= 2: {'met' if exp_s / usd_s <= 2 else 'NOT met'})")
        print(f"  of which reading + converting (best)     {min(holder['read']):7.3f} s")
        print(f"GLB writing alone (pygltflib)              {write_s:7.3f} s   ratio {write_s / usd_s:.2f}")


if __name__ == "__main__":
    main()
