"""Throughput of ``usdsmile validate`` against a bare usd-core floor, measured in the same run.

    python bench/validate.py [--assets 1000] [--keep DIR] [--repeat 3]

Generates ``--assets`` rigged face assets (MediaPipe's 468-vertex canonical face,
rigged as ``usdsmile author`` does, one measured smile set; a tenth of them carry
one seeded defect each, so the finding paths are exercised too) in a temporary
folder, then times, best of ``--repeat``:

* floor (the issue's): a bare usd-core loop that opens each stage and reads its rig
  prims -- every authored attribute of each SmileRig and of its SmileKeyPoint
  children (what any validator of them must at least do); also printed, as a lower
  bound, the same loop without the reads;
* validate: :func:`usdsmile.validate.runner.validate_paths` on the folder, every rule.

Prints both throughputs and their ratio (goal: <= 1.5). Exit status 0 always,
unless ``--check`` is given and the ratio exceeds ``--goal``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "data"))


def generate(folder: Path, count: int) -> list[Path]:
    """``count`` assets: variants built by the fixture generator, copied under distinct names."""
    import make_fixtures as mf  # tests/data/make_fixtures.py

    face = mf.load_face_from_usd(ROOT / "tests" / "data" / "valid" / "hero.usda")
    proto = folder / "_proto"
    proto.mkdir()
    variants = []
    for i, (scale, yaw, up) in enumerate([(1.0, 0.0, "Y"), (0.01, 15.0, "Z"), (1.3, -10.0, "Y"), (0.8, 5.0, "Y")]):
        pts = mf.place(face[0], scale=scale, yaw_deg=yaw, rotate_x_deg=90.0 if up == "Z" else 0.0)
        path = proto / f"variant{i}.usda"
        mf.Asset(path, pts, face[1], face[2], up_axis=up, meters_per_unit=0.01 if scale != 0.01 else 1.0,
                 sets=(("knowing", "fapu"), ("warm", "paper"))).save("bench variant")
        variants.append(path)
    bad = [ROOT / "tests" / "data" / "invalid" / n for n in
           ("resculpted_mesh.usda", "set_missing_keypoint.usda", "no_provenance.usda", "mesh_nan.usda")]
    files = []
    for i in range(count):
        src = bad[i // 10 % len(bad)] if i % 10 == 9 else variants[i % len(variants)]
        dst = folder / f"shot{i // 100:02d}" / f"face{i:05d}.usda"
        dst.parent.mkdir(exist_ok=True)
        shutil.copyfile(src, dst)
        files.append(dst)
    shutil.rmtree(proto)
    return files


def _is_rig(prim) -> bool:
    """A SmileRig of any schema version (SmileRig, SmileRig_1, ...): plain usd-core, no usdsmile."""
    name = str(prim.GetTypeName())
    return name == "SmileRig" or (name.startswith("SmileRig_") and name[9:].isdigit())


def floor(files: list[Path]) -> int:
    """The issue's floor: open each stage and read its rig prims (every authored attribute of
    each SmileRig and of its SmileKeyPoint children), nothing else."""
    from pxr import Usd

    rigs = 0
    for f in files:
        stage = Usd.Stage.Open(os.fspath(f))
        for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
            if _is_rig(prim):
                rigs += 1
                for p in [prim, *prim.GetChildren()]:
                    for attr in p.GetAuthoredAttributes():
                        attr.Get()
    return rigs


def open_only(files: list[Path]) -> int:
    """A lower bound: open and traverse for SmileRig prims without reading them."""
    from pxr import Usd

    rigs = 0
    for f in files:
        stage = Usd.Stage.Open(os.fspath(f))
        rigs += sum(1 for p in stage.Traverse(Usd.TraverseInstanceProxies()) if _is_rig(p))
    return rigs


def best(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--assets", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--keep", type=Path, default=None, help="generate into DIR and keep it")
    parser.add_argument("--check", action="store_true", help="exit 1 if the ratio exceeds --goal")
    parser.add_argument("--goal", type=float, default=1.5)
    args = parser.parse_args(argv)

    import usdsmile  # noqa: F401  registers the schema (both loops see typed prims)
    from usdsmile.validate.runner import validate_paths

    tmp = None
    if args.keep:
        folder = args.keep
        folder.mkdir(parents=True, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix="usdsmile-bench-")
        folder = Path(tmp.name)
    try:
        t = time.perf_counter()
        files = generate(folder, args.assets)
        print(f"generated {len(files)} assets in {time.perf_counter() - t:.1f} s under {folder}")
        floor(files[:20])  # warm the file cache and the schema registry for both loops
        # interleaved rounds, best of each: drifting machine load hits all three alike
        t_floor = t_open = t_one = t_val = float("inf")
        for _ in range(args.repeat):
            t, rigs = best(lambda: floor(files), 1)
            t_floor = min(t_floor, t)
            t_open = min(t_open, best(lambda: open_only(files), 1)[0])
            t, _ = best(lambda: validate_paths([os.fspath(folder)], jobs=1), 1)
            t_one = min(t_one, t)
            t, result = best(lambda: validate_paths([os.fspath(folder)], jobs=0), 1)
            t_val = min(t_val, t)
        n = len(files)
        ratio = t_val / t_floor
        print(f"validate --jobs 1 (one process):                 {n / t_one:8.1f} assets/s "
              f"({1e3 * t_one / n:.3f} ms/asset, ratio {t_one / t_floor:.2f})")
        print(f"open only (Usd.Stage.Open + traverse, no reads):   {n / t_open:8.1f} assets/s "
              f"({1e3 * t_open / n:.3f} ms/asset; validate is {t_val / t_open:.2f}x this)")
        print(f"floor    (open + read the rig prims' attributes):  {n / t_floor:8.1f} assets/s "
              f"({1e3 * t_floor / n:.3f} ms/asset, {rigs} rigs)")
        print(f"validate (default --jobs: {os.cpu_count()} CPUs, {len(result.rules)} rules):  {n / t_val:8.1f} assets/s "
              f"({1e3 * t_val / n:.3f} ms/asset, {result.errors} errors, {result.warnings} warnings, "
              f"{result.failed} failing assets)")
        print(f"ratio validate / floor: {ratio:.2f}  (goal <= {args.goal})")
        return 1 if args.check and ratio > args.goal else 0
    finally:
        if tmp is not None:
            tmp.cleanup()


if __name__ == "__main__":
    sys.exit(main())
