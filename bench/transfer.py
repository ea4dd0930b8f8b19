#!/usr/bin/env python3
"""Benchmark ``usdsmile transfer`` on large faces, Loop-made or not, against a usd-core floor.

    python bench/transfer.py [--meshes loop4 perm4 ict1 ict2 ict3 dec6] [--repeat 2]
                             [--peer-max 1100000] [--accuracy-max 250000]

Meshes (bench/_faces.py): ``loopN`` MediaPipe's canonical face Loop-subdivided N times (the
special case the Loop path recognises: 4 ~110k, 5 ~440k, 6 ~1.75M points), ``permN`` the
same renumbered, ``ictN`` the ICT-FaceKit skin subdivided N times and renumbered (1 56k,
2 225k, 3 899k), ``decN`` the Loop face decimated to 57 % (6: 1.0M points).  For each it
writes a rigged DST (.usdc) and times, in fresh subprocesses (wall time, peak RSS),
interleaved rounds, best kept:

* floor - a bare usd-core script: open DST, read its points, write one array of the same
          size to a new layer;
* cold  - the first transfer onto that face (empty deformation cache), -o OUT;
* warm  - a further transfer onto the same face (basis from the cache), -o OUT;
* igl   - the peer, once: libigl's ``harmonic(V, F, b, bc, k=2)`` (the direct biharmonic
          solve) on the same normalised mesh with the same constraints (the static set and
          one vertex per key point, their displacements from the transfer), in a fresh
          process that only loads the arrays and solves (``pip install -e '.[bench]'``);
* direct- (up to --accuracy-max points, in this process) the direct solve usdsmile keeps as
          the accuracy reference, on the same mesh and static set, and how far the transfer's
          offsets are from it: max and rms |difference| / max |direct offset|.

Each row prints its ratio to the floor.  Goals (issue 18): on an arbitrary 1M-point mesh,
cold <= 10x and warm <= 2x the floor, peak <= 2 GB; within 1 % of the direct solve at ~100k;
faster than libigl from 100k up.  The bench machine is shared: figures may be inflated by
other processes' load.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT))

import _faces  # noqa: E402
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

PEER = r"""
import sys, numpy as np, igl
d = np.load(sys.argv[1])
w = igl.harmonic(d["V"], d["F"], d["b"], d["bc"], 2)
np.save(sys.argv[2], np.asarray(w))
"""


def problem(dst: Path, out: Path):
    """The transfer's deformation problem on DST: normalised points, triangles, handles,
    the handle displacements of the smile in OUT, and the cached basis (weights, static)."""
    from usdsmile.core.frame import to_face
    from usdsmile.mesh import shapes
    from usdsmile.mesh.normalised import axis_scale
    from usdsmile.usd import usdio

    stage = usdio.open_stage(dst)
    rig = usdio.read_rig(stage)
    mesh = usdio.read_mesh(stage, rig.mesh)
    pts = to_face(mesh.points, rig.frame)
    handles = shapes.handles(rig)
    pts = pts * axis_scale(pts, handles)
    done = usdio.read_rig(usdio.open_stage(out))
    disp = shapes.handle_displacements(done, done.smiles["knowing"])
    return pts, mesh.triangles, handles, disp


def cached(cache: Path):
    """(weights (n, k) float64, static, method) of the one basis in the cache folder (dense,
    or a proxy basis's factors, usdsmile.mesh.prolongated)."""
    files = sorted(cache.glob("basis-*.npz"))
    with np.load(files[-1]) as z:
        if "coarse" in z.files:
            from usdsmile.mesh.cache import PROLONGATED
            from usdsmile.mesh.prolongated import ProlongatedBasis

            basis = ProlongatedBasis(*(z[name] for name in PROLONGATED), z["static"], str(z["method"]))
            return basis.weights, basis.static, basis.method
        return z["weights"].astype(np.float64), z["static"], str(z["method"])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", nargs="+", default=["loop4", "perm4", "ict1", "ict2", "ict3", "dec6"])
    p.add_argument("--repeat", type=int, default=2, help="runs per measurement (best is kept)")
    p.add_argument("--peer-max", type=int, default=1_100_000, help="libigl up to this many points")
    p.add_argument("--accuracy-max", type=int, default=250_000, help="direct solve up to this many points")
    args = p.parse_args(argv)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    print(f"{'mesh':>6} {'points':>9} {'what':>7} {'seconds':>8} {'peak MB':>8} {'x floor':>8}  note", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for kind in args.meshes:
            dst, n = _faces.write(kind, tmp)
            src = ROOT / "samples" / "hero.usda"
            usd = [sys.executable, "-m", "usdsmile", "transfer", str(src), str(dst), "--smile", "knowing"]
            rows: dict[str, dict] = {}

            def keep(what: str, run: dict) -> None:
                if what not in rows or run["seconds"] < rows[what]["seconds"]:
                    rows[what] = run

            warm_env = dict(env, USDSMILE_CACHE_DIR=str(tmp / f"cache-{kind}-0"))
            for i in range(args.repeat):  # interleaved rounds: machine drift hits all alike
                keep("floor", timed([sys.executable, "-c", FLOOR, str(dst), str(tmp / f"floor{i}.usdc"),
                                     "/Face/Face"], env))
                keep("cold", timed(usd + ["-o", str(tmp / f"c-{kind}-{i}.usdc")],
                                   dict(env, USDSMILE_CACHE_DIR=str(tmp / f"cache-{kind}-{i}"))))
                keep("warm", timed(usd + ["-o", str(tmp / f"w-{kind}-{i}.usdc")], warm_env))
            floor = rows["floor"]["seconds"]
            weights, static, method = cached(tmp / f"cache-{kind}-0")
            notes = {"cold": "solver " + method.rsplit("/", 1)[-1]}
            pts, tris, handles, disp = problem(dst, tmp / f"c-{kind}-0.usdc")
            ours = weights @ disp
            if n <= args.accuracy_max:
                from usdsmile.mesh.deform import build_basis

                t = time.perf_counter()
                ref = build_basis(pts, tris, handles, static, reduced=False).apply(disp)
                peak = float(np.abs(ref).max())
                diff = np.abs(ours - ref)
                rows["direct"] = {"seconds": time.perf_counter() - t, "peak_mb": float("nan")}
                notes["direct"] = (f"transfer vs direct: max {diff.max() / peak:.2%}, rms "
                                   f"{np.sqrt((diff ** 2).sum(axis=1).mean()) / peak:.3%}")
            if n <= args.peer_max:
                first = np.array([int(np.asarray(i)[np.argmax(w)]) for i, w in handles])
                b = np.unique(np.concatenate([first, np.nonzero(static)[0]]))
                np.savez(tmp / "peer.npz", V=pts, F=np.asarray(tris, dtype=np.int64), b=b.astype(np.int64),
                         bc=ours[b])
                try:
                    rows["igl"] = timed([sys.executable, "-c", PEER, str(tmp / "peer.npz"),
                                         str(tmp / "peer_out.npy")], env)
                    theirs = np.load(tmp / "peer_out.npy")
                    notes["igl"] = (f"igl vs transfer: max {np.abs(theirs - ours).max() / np.abs(ours).max():.2%}; "
                                    f"igl / cold = {rows['igl']['seconds'] / rows['cold']['seconds']:.2f}")
                except SystemExit as exc:  # no libigl, or it failed: say so, go on
                    notes["igl"] = str(exc).splitlines()[0][:60]
            for what in ("floor", "cold", "warm", "igl", "direct"):
                r = rows.get(what)
                if r is None:
                    continue
                print(f"{kind:>6} {n:>9} {what:>7} {r['seconds']:>8.2f} {r['peak_mb']:>8.0f} "
                      f"{r['seconds'] / floor:>8.2f}  {notes.get(what, '')}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
