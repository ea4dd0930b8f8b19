#!/usr/bin/env python3
"""Benchmark ``usdsmile transfer`` on large subdivided faces against a usd-core floor.

    python bench/transfer.py [--levels 4 6] [--repeat 2]

For each size, made here from MediaPipe's canonical face by Loop subdivision
(level 4: ~110k points, level 5: ~440k, level 6: ~1.75M), it writes a rigged
DST (.usdc) and times, each in a fresh subprocess (wall time, peak RSS):

* floor  - a bare usd-core script: open DST, read its points, write one array of
           the same size to a new layer;
* cold   - the first transfer onto that face (empty deformation cache), -o OUT;
* warm   - a further transfer onto the same face (basis from the cache), -o OUT;
* inplace- a further transfer editing one copy of DST in place, again and again (each
           run replaces the file atomically, as a user's repeated transfers would).

and prints each ratio to the floor. Goals (issue 4): cold <= 10x, warm <= 2x the floor
at ~1M points.
"""

from __future__ import annotations

import argparse
import os
import shutil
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
pts = np.asarray(mesh.GetPointsAttr().Get())
layer = Sdf.Layer.CreateNew(sys.argv[2])
out = Usd.Stage.Open(layer)
out.OverridePrim(sys.argv[3]).CreateAttribute("bench:offsets", Sdf.ValueTypeNames.Vector3fArray).Set(
    Vt.Vec3fArray.FromNumpy((pts * 0.01).astype(np.float32)))
layer.Save()
"""

def make_face(levels: int, folder: Path) -> tuple[Path, Path, int]:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "samples"))
    import samplefaces

    face = samplefaces.canonical_face(levels)
    dst = folder / f"face{levels}.usdc"
    samplefaces.write_face_asset(dst, face, name="Face")
    src = ROOT / "samples" / "hero.usda"
    return src, dst, len(face.points)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--levels", type=int, nargs="+", default=[4, 6])
    p.add_argument("--repeat", type=int, default=2, help="runs per measurement (best is kept)")
    args = p.parse_args(argv)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    print(f"{'points':>9} {'what':>8} {'seconds':>8} {'peak MB':>8} {'x floor':>8}  goal")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for levels in args.levels:
            src, dst, n = make_face(levels, tmp)
            usd = [sys.executable, "-m", "usdsmile", "transfer", str(src)]
            rows: dict[str, dict] = {}

            def keep(what: str, run: dict) -> None:
                if what not in rows or run["seconds"] < rows[what]["seconds"]:
                    rows[what] = run

            warm_env = dict(env, USDSMILE_CACHE_DIR=str(tmp / f"cache{levels}-0"))
            inplace = tmp / f"inplace{levels}.usdc"  # further in-place transfers onto one face
            shutil.copy(dst, inplace)
            for i in range(args.repeat):  # interleaved rounds: machine drift hits all alike
                keep("floor", timed([sys.executable, "-c", FLOOR, str(dst), str(tmp / f"floor{i}.usdc"),
                                     "/Face/Face"], env))
                keep("cold", timed(usd + [str(dst), "--smile", "knowing", "-o", str(tmp / f"c{i}.usdc")],
                                   dict(env, USDSMILE_CACHE_DIR=str(tmp / f"cache{levels}-{i}"))))
                keep("warm", timed(usd + [str(dst), "--smile", "knowing", "-o", str(tmp / f"w{i}.usdc")],
                                   warm_env))
                keep("inplace", timed(usd + [str(inplace), "--smile", "knowing"], warm_env))
            floor = rows["floor"]["seconds"]
            goals = {"cold": "<= 10x", "warm": "<= 2x", "inplace": "", "floor": ""}
            for what, r in rows.items():
                print(f"{n:>9} {what:>8} {r['seconds']:>8.2f} {r['peak_mb']:>8.0f} {r['seconds'] / floor:>8.2f}  {goals[what]}")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
