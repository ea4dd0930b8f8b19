#!/usr/bin/env python3
"""Benchmark what attached meshes cost a transfer and a bake, on the ICT production sample.

    python bench/parts.py [--repeat 3]

Times, each in a fresh subprocess (wall time; best of --repeat, in interleaved rounds, the
deformation basis cached), ``usdsmile transfer samples/hero.usda DST --smile knowing -o OUT``
and ``usdsmile bake`` of the result, on two copies of samples/ict_face.usda: as shipped (12
attached meshes, 6 of them following the skin), and the baseline with its SmileAttachment
prims removed (the skin alone). Prints each time and the ratio to the baseline.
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


def strip_attachments(path: Path) -> None:
    from pxr import Sdf, Usd

    layer = Sdf.Layer.FindOrOpen(str(path))
    stage = Usd.Stage.Open(layer)
    for prim in [p for p in stage.Traverse() if p.GetTypeName() == "SmileAttachment"]:
        stage.RemovePrim(prim.GetPath())
    layer.Save()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    import usdsmile  # noqa: F401  (registers the schema)

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        env = dict(os.environ, PYTHONPATH=str(ROOT), USDSMILE_CACHE_DIR=str(tmp / "cache"))
        faces = {"baseline (skin only)": tmp / "skin.usda", "12 attached meshes": tmp / "parts.usda"}
        for path in faces.values():
            shutil.copy(ROOT / "samples" / "ict_face.usda", path)
        strip_attachments(faces["baseline (skin only)"])
        usd = [sys.executable, "-m", "usdsmile"]
        best: dict[tuple[str, str], float] = {}
        for round_ in range(args.repeat + 1):  # round 0 fills the basis cache
            for name, face in faces.items():
                out = face.with_name(face.stem + "_knowing.usda")
                t = timed([*usd, "transfer", str(ROOT / "samples" / "hero.usda"), str(face), "--smile", "knowing",
                           "-o", str(out)], env)["seconds"]
                b = timed([*usd, "bake", str(out), "--smile", "knowing", "-o", str(face.with_name(face.stem + ".bake.usda"))],
                          env)["seconds"]
                if round_:
                    for step, s in (("transfer", t), ("bake", b)):
                        best[name, step] = min(best.get((name, step), s), s)
        base = "baseline (skin only)"
        print(f"{'':24s} {'transfer':>18s} {'bake (skel)':>18s}")
        for name in faces:
            cells = [f"{best[name, s]:.2f} s ({best[name, s] / best[base, s]:.2f}x)" for s in ("transfer", "bake")]
            print(f"{name:24s} {cells[0]:>18s} {cells[1]:>18s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
