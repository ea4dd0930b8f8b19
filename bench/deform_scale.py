"""Measure deform's build / cache load / apply on subdivided MediaPipe faces (110k-1.75M vertices).

Run:  python bench/deform_scale.py [levels ...] [--direct] [--renumbered]   (default: 4 5 6)
Prints, per level: vertices, seconds to subdivide, the default static mask, build_basis
(the solver it chose), cached_basis cold (build + float32 store) and warm (key + load),
one apply of the cached basis, flipped triangles for the smile, and the process's peak RSS.
The bench machine is shared with other processes: every timing is the best of two runs.
``--direct`` also times the direct solve at <= 150k vertices (slow).  ``--renumbered`` also
builds the basis of the same mesh renumbered at random (no Loop ancestry: the decimated-proxy
solver), and with ``--direct`` compares it with the direct solve of the renumbered mesh (and
that solve's time with the original numbering's).  Reads the canonical face
shipped in samples/source/
"""

from __future__ import annotations

import json
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from usdsmile.mesh import cache as basis_cache
from usdsmile.mesh import deform, holes, obj, static, subdivision, topology

DATA = ROOT / "samples" / "source"

SMILE = {  # cm on the canonical face (paper's Table 4 x ~0.25; lids scaled to close, not cross)
    "K": (0, -5.2, 0), "J": (0, 1.2, 0), "LI": (-1.9, 0.7, 0), "RI": (1.9, 0.7, 0),
    "LG": (0, 0.45, 0), "RG": (0, 0.45, 0), "LE": (0, -0.15, 0), "RE": (0, -0.15, 0),
    "LB": (0, 0.15, 0), "RB": (0, 0.15, 0),
}


def face():
    mesh = obj.read_obj(DATA / "mediapipe_canonical_face.obj")
    tris, _ = topology.triangulate(mesh.face_vertex_counts, mesh.face_vertex_indices)
    pts = mesh.points - (mesh.points[362] + mesh.points[133]) / 2
    tris = holes.open_mediapipe_face(pts, tris)
    kp = json.loads((DATA / "keypoints_mediapipe468.json").read_text())["keypoints"]
    labels = [k for k, v in kp.items() if v["vertex"] is not None]
    handles = [([kp[k]["vertex"]], [1.0]) for k in labels]
    for label, loop in (("LH", holes.MEDIAPIPE_LEFT_EYE_LOOP), ("RH", holes.MEDIAPIPE_RIGHT_EYE_LOOP)):
        handles.append((list(loop), [1.0 / len(loop)] * len(loop)))
        labels.append(label)
    disp = np.array([SMILE.get(k, (0, 0, 0)) for k in labels], dtype=np.float64)
    return pts, tris, handles, disp


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def best_of(runs: int, fn):
    """(best seconds, last result) of ``runs`` calls."""
    best, out = float("inf"), None
    for _ in range(runs):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main(argv: list[str] | None = None) -> int:
    args = list(argv if argv is not None else sys.argv[1:])
    direct = "--direct" in args
    renumbered = "--renumbered" in args
    levels = [int(a) for a in args if not a.startswith("--")] or [4, 5, 6]
    pts0, tris0, handles, disp = face()
    for level in levels:
        t_sub, (pts, tris) = best_of(1, lambda: subdivision.loop_subdivide(pts0, tris0, level))
        pts = pts.astype(np.float32).astype(np.float64)  # as read from a USD asset
        tris = tris.astype(np.int32)
        t_mask, _ = best_of(2, lambda: static.default_static_mask(pts, tris, handles))
        t_build, basis = best_of(2, lambda: deform.build_basis(pts, tris, handles))
        cold, warm = [], []
        for _ in range(2):
            with tempfile.TemporaryDirectory() as cache:
                t = time.perf_counter()
                basis_cache.cached_basis(pts, tris, handles, cache_dir=cache)
                cold.append(time.perf_counter() - t)
                t_load, cached = best_of(1, lambda: basis_cache.cached_basis(pts, tris, handles, cache_dir=cache))
                warm.append(t_load)
        t_apply, moved = best_of(2, lambda: cached.apply(disp))
        flips = len(topology.flipped_triangles(pts, pts + moved, tris))
        print(f"level {level}: {len(pts)} vertices  subdivide {t_sub:.2f} s  static mask {t_mask:.2f} s  "
              f"build {t_build:.2f} s ({basis.method.rsplit('/', 1)[-1]})  cached cold {min(cold):.2f} s  "
              f"warm {min(warm):.3f} s  apply {t_apply * 1e3:.1f} ms  flipped {flips}  "
              f"peak RSS {peak_mb():.0f} MB", flush=True)
        if direct and len(pts) <= 150_000:
            mask = basis.static
            t_direct, ref = best_of(1, lambda: deform.build_basis(pts, tris, handles, mask, reduced=False))
            a, b = ref.apply(disp), basis.apply(disp)
            print(f"  direct {t_direct:.2f} s; max |coarse - direct| / max |direct| = "
                  f"{np.abs(a - b).max() / np.abs(a).max():.4f}", flush=True)
        if renumbered:
            rng = np.random.default_rng(level)
            perm = rng.permutation(len(pts))
            inv = np.empty_like(perm)
            inv[perm] = np.arange(len(perm))
            p2, t2 = pts[perm], inv[tris][rng.permutation(len(tris))]
            h2 = [([int(inv[i]) for i in idx], w) for idx, w in handles]
            t_proxy, other = best_of(2, lambda: deform.build_basis(p2, t2, h2))
            print(f"  renumbered: build {t_proxy:.2f} s ({other.method.rsplit('/', 1)[-1]})  "
                  f"peak RSS {peak_mb():.0f} MB", flush=True)
            if direct and len(pts) <= 150_000:
                mask = other.static
                t_ref, ref = best_of(1, lambda: deform.build_basis(p2, t2, h2, mask, reduced=False))
                t_orig, _ = best_of(1, lambda: deform.build_basis(pts, tris, handles, mask[inv], reduced=False))
                a, b = ref.apply(disp), other.apply(disp)
                rms = np.sqrt(((a - b) ** 2).sum(axis=1).mean())
                print(f"  renumbered: direct {t_ref:.2f} s (original numbering {t_orig:.2f} s); "
                      f"proxy vs direct: max {np.abs(a - b).max() / np.abs(a).max():.4f}, "
                      f"rms {rms / np.abs(a).max():.4f} of the largest displacement", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
