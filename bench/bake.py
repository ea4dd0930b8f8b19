#!/usr/bin/env python3
"""Benchmark ``usdsmile bake`` (48 frames) on large faces against a usd-core floor.

    python bench/bake.py [--levels 5 6] [--repeat 2] [--frames 1:48] [--points]

For each size, made here from MediaPipe's canonical face by Loop subdivision
(level 5: ~440k points, level 6: ~1.75M; they bracket "about 1M"), it writes a
rigged face asset (.usdc) carrying the hero's ``knowing`` parameter set and
measures, each in a fresh subprocess (wall time, peak RSS, output size):

* floor - a bare usd-core script: open the asset, read the mesh's points, write
          one array of them to a new .usdc layer (one frame of points);
* cold  - the first ``bake --as skel -o OUT.usdc`` (empty deformation cache: the
          basis is built and cached); cold - warm is the basis-build time;
* warm  - the same bake again (basis from the cache): the bake proper;
* points- (with --points) ``bake --as points`` with a warm cache, for scale.

Goals (issue 5): the skel file <= 1.2x one frame of points whatever the frame
count, warm bake time <= 3x the floor.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _measure import timed  # noqa: E402

FLOOR = r"""
import sys, numpy as np
from pxr import Usd, UsdGeom, Sdf, Vt
stage = Usd.Stage.Open(sys.argv[1])
mesh = UsdGeom.Mesh(stage.GetPrimAtPath(sys.argv[3]))
pts = np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float32)
layer = Sdf.Layer.CreateNew(sys.argv[2])
out = Usd.Stage.Open(layer)
out.OverridePrim(sys.argv[3]).CreateAttribute("points", Sdf.ValueTypeNames.Point3fArray).Set(
    Vt.Vec3fArray.FromNumpy(pts))
layer.Save()
"""

def make_face(levels: int, folder: Path) -> tuple[Path, int]:
    """A rigged face asset /Hero (mesh /Hero/Face) with the hero's ``knowing`` parameters."""
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "samples"))
    import samplefaces
    from pxr import Usd

    from usdsmile.usd import rigwrite, usdio

    face = samplefaces.canonical_face(levels)
    path = folder / f"face{levels}.usdc"
    samplefaces.write_face_asset(path, face, name="Hero")
    hero = usdio.read_rig(usdio.open_stage(ROOT / "samples" / "hero.usda"))
    knowing = hero.smiles["knowing"].with_(smiling=None)  # from the parameters, on this face
    stage = Usd.Stage.Open(str(path))
    rigwrite.write_smile_set(usdio.rig_prim(stage), knowing)
    stage.GetRootLayer().Save()
    return path, len(face.points)


PHASES = r"""
import json, sys, time
from usdsmile.usd import usdio
from usdsmile import bake
from usdsmile.mesh import shapes
asset, out = sys.argv[1], sys.argv[2]
t = {}
t0 = time.perf_counter()
stage = usdio.open_stage(asset); rig = usdio.read_rig(stage); mesh = usdio.read_mesh(stage, rig.mesh)
t["open+read mesh"] = time.perf_counter() - t0; t0 = time.perf_counter()
b = shapes.basis(rig, mesh.points, mesh.triangles)
t["basis (cache hit)"] = time.perf_counter() - t0; t0 = time.perf_counter()
off = shapes.mesh_offsets(rig, rig.smiles["knowing"], b)
t["mesh_offsets"] = time.perf_counter() - t0; t0 = time.perf_counter()
shapes.moving_points(off, shapes.face_size(rig))
t["moving_points"] = time.perf_counter() - t0; t0 = time.perf_counter()
bake.bake(asset, "knowing", out=out)
t["whole bake in-process"] = time.perf_counter() - t0
print(json.dumps(t))
"""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--levels", type=int, nargs="+", default=[5, 6])
    p.add_argument("--repeat", type=int, default=2, help="runs per measurement (best is kept)")
    p.add_argument("--frames", default="1:48")
    p.add_argument("--points", action="store_true", help="also time --as points (large files)")
    args = p.parse_args(argv)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    best = lambda runs: min(runs, key=lambda r: r["seconds"])  # noqa: E731
    print(f"{'points':>9} {'what':>7} {'seconds':>8} {'x floor':>8} {'peak MB':>8} {'MB out':>8} "
          f"{'x frame':>8}  goal")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for levels in args.levels:
            asset, n = make_face(levels, tmp)
            bake = [sys.executable, "-m", "usdsmile", "bake", str(asset), "--smile", "knowing",
                    "--frames", args.frames]
            rows = {}
            rows["floor"] = best([timed([sys.executable, "-c", FLOOR, str(asset), str(tmp / f"floor{i}.usdc"),
                                         "/Hero/Face"], env, tmp / f"floor{i}.usdc")
                                  for i in range(args.repeat)])
            cache = tmp / f"cache{levels}"
            cache_env = dict(env, USDSMILE_CACHE_DIR=str(cache))
            out = tmp / f"cold{levels}.usdc"
            rows["cold"] = timed(bake + ["-o", str(out)], cache_env, out)  # once: it fills the cache
            rows["warm"] = best([timed(bake + ["-o", str(tmp / f"warm{i}.usdc")], cache_env,
                                       tmp / f"warm{i}.usdc") for i in range(args.repeat)])
            if args.points:
                out = tmp / f"points{levels}.usdc"
                rows["points"] = timed(bake + ["--as", "points", "-o", str(out)], cache_env, out)
            floor_s, floor_b = rows["floor"]["seconds"], rows["floor"]["bytes"]
            goals = {"floor": "", "cold": f"basis build ~{rows['cold']['seconds'] - rows['warm']['seconds']:.1f}s",
                     "warm": "time <= 3x, file <= 1.2x", "points": ""}
            for what, r in rows.items():
                mb = r["bytes"] / 1e6 if r["bytes"] else float("nan")
                print(f"{n:>9} {what:>7} {r['seconds']:>8.2f} {r['seconds'] / floor_s:>8.2f} {r['peak_mb']:>8.0f} "
                      f"{mb:>8.1f} {(r['bytes'] or 0) / floor_b:>8.2f}  {goals[what]}")
            proc = subprocess.run([sys.executable, "-c", PHASES, str(asset), str(tmp / "phases.usdc")],
                                  capture_output=True, text=True, env=cache_env)
            if proc.returncode == 0:
                print(f"{n:>9} phases (warm, in one process): " + ", ".join(
                    f"{k} {v:.2f}s" for k, v in json.loads(proc.stdout).items()))
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
