"""``usdsmile batch`` against one process per asset, a bare parallel floor and a library loop.

    python bench/batch.py [--assets 1000] [--transfers 200] [--workers 2] [--repeat 1]

Part 1, validate ``--assets`` small rigged faces (bench/validate.py's generator: MediaPipe's
468-vertex face in four placements, a tenth with a seeded defect), timed side by side:

* processes: one ``usdsmile validate FILE`` process per asset, ``--workers`` at a time;
* batch: ``usdsmile batch JOBS -j WORKERS`` (one glob task, one validate task per asset);
* floor: ``--workers`` Python processes that only open each stage and read its rig prims
  (every authored attribute of each SmileRig and SmileKeyPoint), started and timed the
  same way, interpreter start and OpenUSD import included.

Goals: processes / batch >= 3, batch / floor <= 1.3.

Then where a batch's time goes, in one process over the same assets (CPU time, best of 4 x
200): ``validate_file`` alone, against a worker's own function (``run_chunk``: the task's
command line, its captured log, its journal record with digests) on the same assets.

Part 2, ``--transfers`` transfers of the source's smile onto as many distinct rigged faces
(the same face reshaped and resized per asset: every one a new mesh, so each builds its
own deformation basis, caches empty on both sides):

* loop: a hand-written loop in one Python process calling ``usdsmile.transfer.transfer``;
* batch -j 1 (the same work on one worker) and batch -j WORKERS.

Part 3, ``--ict`` transfers onto as many ICT-FaceKit identities (faces we did not make: 26,719
points in 14 meshes, random mixes of ICT's identity shapes, tests/ictfaces.py), the same three
ways. Goal: batch / loop <= 1.5. Every figure is measured in this run.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests" / "data"))

FLOOR = """
import os, sys
sys.path.insert(0, {bench!r})
import usdsmile  # registers the schema, as the batch's workers do
from validate import floor
files = [l for l in open(sys.argv[1]).read().splitlines() if l]
print(floor(files))
"""


SPLIT = """
import sys, time
from pathlib import Path
from usdsmile.batch import engines, run, worker
from usdsmile.validate.runner import validate_file
worker.warm()
tasks, base = run.load(sys.argv[1])
logs, journal = Path(sys.argv[2]) / "split-logs", str(Path(sys.argv[2]) / "split.journal")
files = [t.reads[0] for t in tasks]
for f in files[:20]:
    validate_file(f)
n = min(200, len(tasks) // 2)
task = alone = float("inf")
for r in range(4):
    a = [tasks[(r * n + i) % len(tasks)] for i in range(n)]
    b = [files[(r * n + n // 2 + i) % len(files)] for i in range(n)]
    c = time.process_time()
    for i in range(0, n, 16):
        part = a[i:i + 16]
        worker.run_chunk([t.to_json() for t in part], str(base), [engines.log_path(logs, t) for t in part],
                         [1] * len(part), 0, journal)
    task = min(task, (time.process_time() - c) / n)
    c = time.process_time()
    for f in b:
        validate_file(f)
    alone = min(alone, (time.process_time() - c) / n)
print(task, alone)
"""


def split_part(folder: Path, jobs: Path, env: dict) -> tuple[float, float]:
    """CPU seconds per task of a worker's own function and of ``validate_file`` alone."""
    out = subprocess.run([sys.executable, "-c", SPLIT, str(jobs), str(folder)], env=env, check=True,
                         capture_output=True, text=True, cwd=folder).stdout.split()
    return float(out[0]), float(out[1])


def _env(cache: Path) -> dict:
    # NUMPY_MADVISE_HUGEPAGE as the usdsmile command sets it, so the library loop runs as the
    # batch's workers do
    return dict(os.environ, PYTHONPATH=str(ROOT), USDSMILE_CACHE_DIR=str(cache), USDSMILE_PROGRESS="never",
                NUMPY_MADVISE_HUGEPAGE=os.environ.get("NUMPY_MADVISE_HUGEPAGE", "0"))


def _usdsmile(*args, env, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "usdsmile", *map(str, args)], env=env, cwd=cwd,
                          capture_output=True, text=True)


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def validate_part(folder: Path, count: int, workers: int, env: dict) -> dict:
    from validate import generate  # bench/validate.py

    (folder / "assets").mkdir(parents=True)
    files = generate(folder / "assets", count)
    jobs = folder / "validate.yaml"
    jobs.write_text("tasks:\n  - validate assets/shot*/face*.usda\n")

    def processes():
        with ThreadPoolExecutor(workers) as pool:
            codes = list(pool.map(lambda f: _usdsmile("validate", f, env=env).returncode, files))
        assert codes.count(1) == count // 10 and codes.count(0) == count - count // 10, "unexpected verdicts"

    def batch():
        proc = _usdsmile("batch", jobs, "-j", workers, "--force", "-q", env=env, cwd=folder)
        assert proc.returncode == 1 and f"{count - count // 10} ran ok" in proc.stdout, proc.stdout + proc.stderr

    def floor():
        lists = []
        for i in range(workers):
            part = folder / f"floor{i}.txt"
            part.write_text("\n".join(map(str, files[i::workers])))
            lists.append(part)
        script = FLOOR.format(bench=str(ROOT / "bench"))
        procs = [subprocess.Popen([sys.executable, "-c", script, str(p)], env=env, stdout=subprocess.PIPE)
                 for p in lists]
        rigs = sum(int(p.communicate()[0]) for p in procs)
        assert rigs >= count - count // 10

    floor()  # warm the file cache for all three
    times = {"processes": _timed(processes), "batch": _timed(batch), "floor": _timed(floor)}
    times["task cpu"], times["validate cpu"] = split_part(folder, jobs, env)
    return times


def make_faces(folder: Path, count: int) -> tuple[Path, list[Path]]:
    import numpy as np

    import make_fixtures as mf  # tests/data/make_fixtures.py

    pts, counts, indices = mf.load_face_from_usd(ROOT / "tests" / "data" / "valid" / "hero.usda")
    src = folder / "src.usda"
    mf.Asset(src, pts, counts, indices).save("bench source")
    rng = np.random.default_rng(7)
    faces = []
    for i in range(count):
        stretch = np.array([1.0 + 0.3 * rng.random(), 1.0 + 0.3 * rng.random(), 1.0 + 0.2 * rng.random()])
        path = folder / "faces" / f"face{i:04d}.usda"
        path.parent.mkdir(exist_ok=True)
        mf.Asset(path, mf.place(pts * stretch, scale=0.8 + 0.4 * rng.random()), counts, indices).save("bench face")
        faces.append(path)
    return src, faces


LOOP = """
import sys
from pathlib import Path
from usdsmile.transfer import transfer
src, out = sys.argv[1], Path(sys.argv[2])
for line in open(sys.argv[3]).read().splitlines():
    transfer(src, line, "knowing", out=out / (Path(line).stem + ".usda"))
"""


def make_ict_faces(folder: Path, count: int) -> tuple[Path, list[Path]]:
    import numpy as np

    sys.path.insert(0, str(ROOT / "tests"))
    from ictfaces import ict_face  # tests/ictfaces.py: the ICT head of any identity, rigged

    rng = np.random.default_rng(11)
    (folder / "faces").mkdir(parents=True, exist_ok=True)
    faces = [ict_face(folder / "faces", {f"identity{k:03d}": float(rng.uniform(-2.5, 2.5)) for k in range(10)},
                      smile=False, name=f"{i:03d}") for i in range(count)]
    src = folder / "src.usda"
    shutil.copy(ROOT / "samples" / "hero.usda", src)
    return src, faces


def transfer_part(folder: Path, count: int, workers: int, make=None) -> dict:
    src, faces = (make or make_faces)(folder, count)
    listing = folder / "faces.txt"
    listing.write_text("\n".join(map(str, faces)))
    jobs = folder / "transfer.yaml"
    jobs.write_text("tasks:\n  - transfer src.usda faces/*.usda --smile knowing -o out/{stem}.usda\n")
    times = {}
    for name in ("loop", "batch -j 1", f"batch -j {workers}"):
        cache = folder / f"cache-{name.replace(' ', '')}"
        shutil.rmtree(folder / "out", ignore_errors=True)
        (folder / "out").mkdir()
        env = _env(cache)
        if name == "loop":
            run = lambda: subprocess.run([sys.executable, "-c", LOOP, str(src), str(folder / "out"), str(listing)],  # noqa: E731
                                         env=env, check=True)
        else:
            n = name.split()[-1]
            run = lambda n=n: _check(_usdsmile("batch", jobs, "-j", n, "--force", "-q", env=env, cwd=folder))  # noqa: E731
        times[name] = _timed(run)
        assert len(list((folder / "out").glob("*.usda"))) == count
    return times


def _check(proc):
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--assets", type=int, default=1000)
    parser.add_argument("--transfers", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--ict", type=int, default=6, help="transfers onto distinct ICT identities (0: skip)")
    parser.add_argument("--repeat", type=int, default=1, help="rounds; the best of each is kept")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="usdsmile-bench-batch-") as tmp:
        folder = Path(tmp)
        env = _env(folder / "cache")
        best: dict = {}
        for _ in range(args.repeat):
            shutil.rmtree(folder / "assets", ignore_errors=True)
            for k, v in validate_part(folder, args.assets, args.workers, env).items():
                best[k] = min(best.get(k, v), v)
        n = args.assets
        print(f"validate {n} small assets, {args.workers} at a time:")
        for k in ("processes", "batch", "floor"):
            print(f"  {k:<10} {best[k]:8.1f} s  ({1e3 * best[k] / n:6.1f} ms/asset)")
        print(f"  processes / batch = {best['processes'] / best['batch']:.2f}  (goal >= 3)")
        print(f"  batch / floor     = {best['batch'] / best['floor']:.2f}  (goal <= 1.3)")
        task, alone = best["task cpu"], best["validate cpu"]
        print(f"  in one process: a worker's task {1e3 * task:.2f} ms CPU, validate_file alone {1e3 * alone:.2f} ms "
              f"(the batch's own {1e3 * (task - alone):.2f} ms, task / validate_file = {task / alone:.2f})")
        if args.transfers:
            (folder / "transfers").mkdir()
            t = transfer_part(folder / "transfers", args.transfers, args.workers)
            print(f"{args.transfers} transfers onto distinct rigged faces (cold caches):")
            for k, v in t.items():
                print(f"  {k:<12} {v:8.1f} s  ({1e3 * v / args.transfers:6.1f} ms/transfer, "
                      f"batch/loop {v / t['loop']:.2f})")
            print("  goal: batch / loop <= 1.5")
        if args.ict:
            t = transfer_part(folder / "ict", args.ict, args.workers, make_ict_faces)
            print(f"{args.ict} transfers onto distinct ICT identities (26,719 points, 14 meshes, cold caches):")
            for k, v in t.items():
                print(f"  {k:<12} {v:8.1f} s  ({v / args.ict:6.2f} s/transfer, batch/loop {v / t['loop']:.2f})")
            print("  goal: batch / loop <= 1.5")
    return 0


if __name__ == "__main__":
    sys.exit(main())
