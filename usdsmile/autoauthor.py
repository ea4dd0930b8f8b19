"""``author --auto``: key points found on the face mesh itself (see usdsmile/mesh/autokey.py).

This module holds the USD side: the stage's up axis in the mesh's own space, the
errors named with file and prim, and the bindings handed to :func:`author.build_rig`.
"""

from __future__ import annotations

import time

import numpy as np

from usdsmile.core.errors import UsdSmileError
from usdsmile.core.keypoints_io import KeyPointTable
from usdsmile.core.model import PAPER_LABELS, Binding


def stage_up_in_mesh(stage, mesh_path: str) -> np.ndarray:
    """The stage's up axis as a direction in the mesh's local space."""
    from pxr import Usd, UsdGeom

    world_up = np.array([0.0, 0.0, 1.0]) if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else np.array([0.0, 1.0, 0.0])
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(mesh_path))
    m = np.array(xf.ComputeLocalToWorldTransform(Usd.TimeCode.Default()), dtype=np.float64)[:3, :3]
    # row vectors: world = local @ m, so local = world @ inv(m)
    try:
        up = world_up @ np.linalg.inv(m)
    except np.linalg.LinAlgError:
        up = world_up
    n = np.linalg.norm(up)
    return up / n if n > 0 and np.isfinite(n) else world_up


def find(stage, mesh, *, file: str | None = None):
    """Run the automatic placement on ``mesh`` (a MeshData of ``stage``).

    Returns ``(bound, result, seconds)``: ``bound`` maps each paper label to
    ``(mesh-local position, Binding)`` as :func:`author.build_rig` takes it.
    """
    from usdsmile.mesh import autokey

    start = time.perf_counter()
    try:
        result = autokey.place(mesh.points, mesh.triangles, stage_up_in_mesh(stage, mesh.path))
    except UsdSmileError as exc:  # name the asset and the mesh
        exc.file = exc.file or file
        exc.prim = exc.prim or mesh.path
        raise
    seconds = time.perf_counter() - start
    tris, tri_face = mesh.triangles, mesh.triangle_faces()
    bound: dict[str, tuple[np.ndarray, Binding]] = {}
    for label, p in result.points.items():
        if p.vertex is not None:
            bound[label] = (mesh.points[p.vertex].copy(), Binding.vertex(p.vertex))
        else:
            t = p.triangle
            bound[label] = (p.position.copy(), Binding("barycentric", tuple(int(i) for i in tris[t]),
                                                       tuple(float(w) for w in p.bary), int(tri_face[t])))
    for label in ("LH", "RH"):  # no eyeball piece: the centre of the opening, numbers only
        if label not in bound:
            lids = [bound[f"{label[0]}{c}"][0] for c in "DEFG"]
            bound[label] = (np.mean(lids, axis=0), Binding())
    return {l: bound[l] for l in PAPER_LABELS}, result, seconds


def table() -> KeyPointTable:
    return KeyPointTable(file="<author --auto>")


def summary(result, seconds: float) -> dict:
    """Per-point confidence and the fit's figures, for ``--json``."""
    return {
        "seconds": round(seconds, 3),
        "pose_score": round(result.pose_score, 4),
        "fit_residual_eye_widths": round(result.residual, 5),
        "tilt_degrees": round(result.tilt_deg, 2),
        "points": {l: {"confidence": p.confidence, "how": p.how} for l, p in result.points.items()},
        "unbound": [l for l in ("LH", "RH") if l not in result.points],
    }
