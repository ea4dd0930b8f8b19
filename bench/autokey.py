#!/usr/bin/env python3
"""Benchmark ``usdsmile author --auto`` on the ICT-FaceKit head against a usd-core floor.

    python bench/autokey.py [--repeat 2]

The whole ICT head (26,719 points, all 17 parts in one Mesh, triangulated) and the hero
are written as assets here; each is timed in a fresh subprocess (wall time, peak RSS):

* floor   - a bare usd-core script: open the asset, read the mesh's points and indices;
* keypts  - ``author --keypoints`` with the key points given as vertices (a hand-placed rig);
* auto    - ``author --auto`` (finds the key points on the mesh), -o OUT.

and prints each ratio to the floor. Goal (issue 18): auto under 30 s for a ~30k-point
face on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "samples"))

from _measure import timed  # noqa: E402

FLOOR = r"""
import sys, numpy as np
from pxr import Usd, UsdGeom
stage = Usd.Stage.Open(sys.argv[1])
mesh = UsdGeom.Mesh(stage.GetPrimAtPath(sys.argv[2]))
pts = np.asarray(mesh.GetPointsAttr().Get())
idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
"""

ICT_KEYS = {"LA": 22, "LB": 24, "LC": 26, "RA": 21, "RB": 19, "RC": 17, "LD": 42, "LE": 43, "LF": 45,
            "LG": 47, "RD": 39, "RE": 38, "RF": 36, "RG": 40, "LI": 54, "RI": 48, "J": 62, "K": 66}


def make_assets(folder: Path):
    import samplefaces
    from usdsmile.mesh.topology import triangulate

    d = np.load(ROOT / "samples/source/ict/ict_facekit.npz")
    tris, _ = triangulate(d["face_vertex_counts"], d["face_vertex_indices"])
    ict = folder / "ict.usdc"
    samplefaces.write_face_asset(ict, samplefaces.FaceMesh(d["neutral"].astype(np.float64), tris, None),
                                 name="ICT", rig=False)
    keys = {l: int(d["landmarks68"][k]) for l, k in ICT_KEYS.items()}
    keys.update(LH=None, RH=None)
    (folder / "ict_keys.json").write_text(json.dumps({"keypoints": keys}))
    hero = folder / "hero.usdc"
    samplefaces.write_face_asset(hero, samplefaces.canonical_face(2), name="Hero", rig=False)
    import json as _j

    mp = _j.loads((ROOT / "samples/source/keypoints_mediapipe468.json").read_text())["keypoints"]
    (folder / "hero_keys.json").write_text(_j.dumps({"keypoints": {l: e["vertex"] for l, e in mp.items()}}))
    return [("ICT head", ict, "/ICT/Face", folder / "ict_keys.json", len(d["neutral"])),
            ("hero", hero, "/Hero/Face", folder / "hero_keys.json", 6990)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=2, help="runs per measurement (best is kept)")
    args = p.parse_args(argv)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    print(f"{'face':>9} {'points':>7} {'what':>7} {'seconds':>8} {'peak MB':>8} {'x floor':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name, asset, mesh, keys, n in make_assets(tmp):
            usd = [sys.executable, "-m", "usdsmile", "author", str(asset), "--mesh", mesh]
            rows: dict[str, dict] = {}
            for i in range(args.repeat):
                for what, cmd in (("floor", [sys.executable, "-c", FLOOR, str(asset), mesh]),
                                  ("keypts", usd + ["--keypoints", str(keys), "-o", str(tmp / f"k{i}.usdc")]),
                                  ("auto", usd + ["--auto", "-o", str(tmp / f"a{i}.usdc")])):
                    run = timed(cmd, env)
                    if what not in rows or run["seconds"] < rows[what]["seconds"]:
                        rows[what] = run
            floor = rows["floor"]["seconds"]
            for what, r in rows.items():
                print(f"{name:>9} {n:>7} {what:>7} {r['seconds']:>8.2f} {r['peak_mb']:>8.0f} {r['seconds'] / floor:>8.2f}")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
