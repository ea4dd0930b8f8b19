"""Bench faces: today's Loop meshes and meshes that are NOT subdivision results.

* ``loopN``  MediaPipe's canonical face Loop-subdivided N times (the rig binds vertices 0-467):
             the special case the coarse Loop path recognises;
* ``permN``  the same mesh renumbered at random (vertices and triangles): no Loop ancestry;
* ``ictN``   the ICT-FaceKit skin (samples/source/ict, parts 0-4, quads triangulated)
             Loop-subdivided N times and renumbered (N=1: 56k, 2: 225k, 3: 899k points);
* ``decN``   MediaPipe's face Loop-subdivided N times, then quadric-decimated to ~57 % of its
             points (a remeshed, irregular mesh; N=6: 1.0M points).

``write(kind, folder)`` writes a rigged DST (.usdc, Y-up cm) and returns (path, points).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "samples"))

ICT = ROOT / "samples" / "source" / "ict" / "ict_facekit.npz"
#: paper label -> ICT Multi-PIE 68 landmarks (0-based); two: their mean (a surface point)
ICT_LANDMARKS = {
    "LA": (22,), "LB": (24,), "LC": (26,), "RA": (21,), "RB": (19,), "RC": (17,),
    "LD": (42,), "LE": (43, 44), "LF": (45,), "LG": (46, 47),
    "RD": (39,), "RE": (37, 38), "RF": (36,), "RG": (40, 41),
    "LI": (54,), "RI": (48,), "J": (62,), "K": (66,),
}


def _renumber(points, tris, seed=0):
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(points))
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    return points[perm], inv[tris][rng.permutation(len(tris))], inv


def mesh(kind: str):
    """(points (n, 3) cm, triangles, KeyPointTable) of a bench face."""
    import samplefaces

    from usdsmile.author import topology_profile
    from usdsmile.core.keypoints_io import KeyPointTable
    from usdsmile.mesh import subdivision, topology

    name, level = kind.rstrip("0123456789"), int(kind[len(kind.rstrip("0123456789")):])
    if name in ("loop", "perm", "dec"):
        face = samplefaces.canonical_face(level)
        pts, tris = face.points, face.triangles
        table = topology_profile("mediapipe468")
        if name == "loop":
            return pts, tris, table
        if name == "perm":
            pts, tris, inv = _renumber(pts, tris, seed=level)
            vertices = {l: (None if v is None else int(inv[v])) for l, v in table.vertices.items()}
            return pts, tris, KeyPointTable(file="<bench perm>", vertices=vertices)
        import fast_simplification

        marks = {l: pts[v] for l, v in table.vertices.items() if v is not None}
        pts, tris = fast_simplification.simplify(pts, tris.astype(np.int32), target_reduction=0.43)
        pts, tris, _ = _renumber(pts, np.asarray(tris, dtype=np.int64), seed=level)
        vertices = {l: None for l, v in table.vertices.items() if v is None}
        return pts, tris, KeyPointTable(file="<bench dec>", vertices=vertices, positions=marks)
    if name == "ict":
        d = np.load(ICT)
        stop_v, stop_f = int(d["part_vertex_ranges"][4, 1]), int(d["part_face_ranges"][4, 1])
        counts = d["face_vertex_counts"][:stop_f]
        tris, _ = topology.triangulate(counts, d["face_vertex_indices"][:int(counts.sum())])
        pts = d["neutral"][:stop_v].astype(np.float64)
        pts, tris = subdivision.loop_subdivide(pts, tris, level)
        pts, tris, inv = _renumber(pts, np.asarray(tris, dtype=np.int64), seed=level)
        marks = d["landmarks68"]
        vertices = {"LH": None, "RH": None}
        positions = {}
        for label, which in ICT_LANDMARKS.items():
            if len(which) == 1:
                vertices[label] = int(inv[marks[which[0]]])
            else:  # the lid centre: the mean of two lid landmarks, snapped to the surface
                positions[label] = np.mean([pts[inv[marks[i]]] for i in which], axis=0)
        return pts, tris, KeyPointTable(file="<bench ict>", vertices=vertices, positions=positions)
    raise SystemExit(f"bench: unknown mesh kind {kind!r} (loopN, permN, ictN, decN)")


def write(kind: str, folder: Path) -> tuple[Path, int]:
    """A rigged DST asset of that kind in ``folder``: (path, number of points)."""
    import samplefaces

    from usdsmile.author import build_rig
    from usdsmile.usd import usdio
    from usdsmile.usd.rigwrite import define_rig
    from usdsmile.usd.usdio import MeshData

    pts, tris, table = mesh(kind)
    path = folder / f"{kind}.usdc"
    samplefaces.write_face_asset(path, samplefaces.FaceMesh(pts, tris, None), name="Face", rig=False)
    stage = usdio.open_stage(path)
    data = MeshData("/Face/Face", np.asarray(pts, dtype=np.float32).astype(np.float64),
                    np.full(len(tris), 3), np.asarray(tris).ravel())
    rig = build_rig(data, table)
    define_rig(stage, rig, "/Face/SmileRig")
    stage.GetRootLayer().Save()
    return path, len(pts)
