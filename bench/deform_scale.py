"""Measure deform.build_basis / apply on subdivided MediaPipe faces (~100k and ~1M vertices).

Run:  python bench/deform_scale.py [levels ...]      (default: 4 5 6)
Prints, per level: vertices, seconds to subdivide, build the static mask, build the basis
(direct and/or subdivision-Galerkin), apply one smile, and the peak resident memory of the
process so far (ru_maxrss).  Needs the shared data folder beside the repository.
"""

from __future__ import annotations

import json
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from usdsmile import deform, meshops  # noqa: E402

DATA = ROOT.parent / "shared" / "data"

SMILE = {  # cm on the canonical face (paper's Table 4 x ~0.25; lids scaled to close, not cross)
    "K": (0, -5.2, 0), "J": (0, 1.2, 0), "LI": (-1.9, 0.7, 0), "RI": (1.9, 0.7, 0),
    "LG": (0, 0.45, 0), "RG": (0, 0.45, 0), "LE": (0, -0.15, 0), "RE": (0, -0.15, 0),
    "LB": (0, 0.15, 0), "RB": (0, 0.15, 0),
}


def face():
    mesh = meshops.read_obj(DATA / "mediapipe_canonical_face.obj")
    tris, _ = meshops.triangulate(mesh.face_vertex_counts, mesh.face_vertex_indices)
    pts = mesh.points - (mesh.points[362] + mesh.points[133]) / 2
    tris = meshops.open_mediapipe_face(pts, tris)
    kp = json.loads((DATA / "keypoints_mediapipe468.json").read_text())["keypoints"]
    labels = [k for k, v in kp.items() if v["vertex"] is not None]
    handles = [([kp[k]["vertex"]], [1.0]) for k in labels]
    for label, loop in (("LH", meshops.MEDIAPIPE_LEFT_EYE_LOOP), ("RH", meshops.MEDIAPIPE_RIGHT_EYE_LOOP)):
        handles.append((list(loop), [1.0 / len(loop)] * len(loop)))
        labels.append(label)
    disp = np.array([SMILE.get(k, (0, 0, 0)) for k in labels], dtype=np.float64)
    return pts, tris, handles, disp


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv: list[str] | None = None) -> int:
    levels = [int(a) for a in (argv if argv is not None else sys.argv[1:])] or [4, 5, 6]
    pts0, tris0, handles, disp = face()
    for level in levels:
        t = time.perf_counter()
        pts, tris = meshops.loop_subdivide(pts0, tris0, level)
        t_sub = time.perf_counter() - t
        t = time.perf_counter()
        static = deform.default_static_mask(pts, tris, handles)
        t_mask = time.perf_counter() - t
        modes = [None, False] if len(pts) <= 150_000 else [None]
        for reduced in modes:
            t = time.perf_counter()
            basis = deform.build_basis(pts, tris, handles, static, reduced=reduced)
            t_build = time.perf_counter() - t
            t = time.perf_counter()
            moved = basis.apply(disp)
            t_apply = time.perf_counter() - t
            flips = len(meshops.flipped_triangles(pts, pts + moved, tris))
            print(f"level {level}: {len(pts)} vertices  subdivide {t_sub:.2f} s  static mask {t_mask:.2f} s  "
                  f"build {t_build:.2f} s ({basis.method.rsplit('/', 1)[-1]})  apply {t_apply * 1e3:.1f} ms  "
                  f"flipped {flips}  peak RSS {peak_mb():.0f} MB", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
