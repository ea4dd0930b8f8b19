"""The ICT-FaceKit skin (samples/source/ict, MIT) as a test face: built at test time.

``skin()`` gives parts 0-4 of the light model (face, head and neck, mouth and eye sockets)
with its quads triangulated, and the paper's key points as handles from the Multi-PIE 68
landmarks the kit lists (brows 17-26, eyes 36-47, lip corners 48/54, inner lips 62/66; the
lid centres are the mean of the two lid landmarks).
"""

from __future__ import annotations

import sys
from functools import lru_cache
from pathlib import Path

import numpy as np

from usdsmile.core import frame as ff
from usdsmile.core.model import Binding, FaceRig, KeyPoint
from usdsmile.mesh import topology

_SAMPLES = Path(__file__).resolve().parents[1] / "samples"
if str(_SAMPLES) not in sys.path:
    sys.path.insert(0, str(_SAMPLES))
# one definition of the ICT data's path, its Duchenne shapes and the key points' landmarks
from build_ict import NPZ  # noqa: E402
from build_ict import KEYPOINT_LANDMARKS as LANDMARKS  # noqa: E402



@lru_cache(maxsize=1)
def skin() -> tuple[np.ndarray, np.ndarray, tuple, tuple]:
    """(points (n, 3) cm, triangles (t, 3), labels, handles) of the ICT skin."""
    d = np.load(NPZ)
    stop_v = int(d["part_vertex_ranges"][4, 1])
    stop_f = int(d["part_face_ranges"][4, 1])
    counts = d["face_vertex_counts"][:stop_f]
    indices = d["face_vertex_indices"][:int(counts.sum())]
    tris, _ = topology.triangulate(counts, indices)
    points = d["neutral"][:stop_v].astype(np.float64)
    marks = d["landmarks68"]
    labels = tuple(LANDMARKS)
    handles = tuple((tuple(int(marks[i]) for i in LANDMARKS[l]),
                     tuple(1.0 / len(LANDMARKS[l]) for _ in LANDMARKS[l])) for l in labels)
    return points, np.asarray(tris, dtype=np.int64), labels, handles


def rig_for(points: np.ndarray, labels, handles, frame: np.ndarray | None = None) -> FaceRig:
    """A rig with those handles on ``points`` (mesh-local); the frame fitted unless given."""
    local = {l: np.asarray(w) @ points[list(i)] for l, (i, w) in zip(labels, handles)}
    frame = ff.fit(local) if frame is None else frame
    kps = {l: KeyPoint(l, ff.to_face(local[l][None], frame)[0],
                       Binding("weights", tuple(i), tuple(w))) for l, (i, w) in zip(labels, handles)}
    return FaceRig(keypoints=kps, frame=frame, mesh="/Face/Face", path="/Face/SmileRig")


def permute(points, tris, handles, seed=0):
    """A renumbered copy: (points, triangles, handles, perm) with new vertex k = old perm[k]."""
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(points))
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    new_tris = inv[tris][rng.permutation(len(tris))]
    new_handles = tuple((tuple(int(inv[i]) for i in idx), w) for idx, w in handles)
    return points[perm], new_tris, new_handles, perm
