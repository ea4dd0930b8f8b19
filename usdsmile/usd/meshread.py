"""Reading a face asset's meshes: points and topology, strictly (the commands) or tolerantly (validate).

Part of the rig reader (:mod:`usdsmile.usd.usdio` re-exports :class:`MeshData` and :func:`read_mesh`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from usdsmile.core.errors import AssetError
from usdsmile.usd.tokens import Rig as R


def _fail(problems: list | None, error: Exception) -> None:
    """Strict reading (``problems`` None) raises ``error``; tolerant reading records it."""
    if problems is None:
        raise error
    problems.append(error)


@dataclass(frozen=True)
class MeshData:
    path: str
    points: np.ndarray  # (n, 3) float64, mesh-local
    face_vertex_counts: np.ndarray  # (f,) int
    face_vertex_indices: np.ndarray  # (m,) int

    @cached_property
    def _fan(self) -> tuple[np.ndarray, np.ndarray]:
        counts, idx = self.face_vertex_counts, self.face_vertex_indices
        if counts.size and np.all(counts == 3):  # a view of USD's own array, no copy
            return idx.reshape(-1, 3), np.arange(len(counts))
        from usdsmile.mesh.topology import triangulate

        return triangulate(counts, idx)

    @property
    def triangles(self) -> np.ndarray:
        """Fan triangulation (t, 3) of the faces (:func:`usdsmile.mesh.topology.triangulate`)."""
        return self._fan[0]

    def triangle_faces(self) -> np.ndarray:
        """For each fan triangle, the index of the face it comes from."""
        return self._fan[1]


def read_mesh(stage, mesh_path: str | None, *, time=None, topology: bool = True,
              problems: list | None = None) -> MeshData | None:
    """Points and topology of the Mesh at ``mesh_path`` (mesh-local space).

    ``topology=False`` reads the points only (``face_vertex_counts``/``indices`` empty).
    Strict (``problems`` None, the commands): the first problem raises. Tolerant (validate):
    problems are appended to ``problems``; None when there is no usable mesh at all, else the
    mesh as read (its defects recorded).
    """
    from pxr import Usd, UsdGeom

    from usdsmile.usd.filenames import stage_file

    file = stage_file(stage)
    if not mesh_path:
        return _fail(problems, AssetError("the rig names no mesh", file=file, attribute=R.MESH))
    prim = stage.GetPrimAtPath(mesh_path)
    if not prim:
        return _fail(problems, AssetError("no prim there", file=file, prim=mesh_path))
    if not prim.IsA(UsdGeom.Mesh):
        return _fail(problems, AssetError(f"is a {prim.GetTypeName() or 'typeless prim'}, not a Mesh", file=file,
                                          prim=mesh_path))
    mesh = UsdGeom.Mesh(prim)
    t = Usd.TimeCode.Default() if time is None else time
    points = mesh.GetPointsAttr().Get(t)
    if points is None or len(points) == 0:
        return _fail(problems, AssetError("mesh has no points", file=file, prim=mesh_path, attribute="points"))
    if isinstance(points, str):  # points authored as another type
        return _fail(problems, AssetError("not numeric", file=file, prim=mesh_path, attribute="points"))
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    finite = np.isfinite(pts).all(axis=1)
    if not finite.all():
        bad = np.nonzero(~finite)[0]
        _fail(problems, AssetError(f"point {int(bad[0])} is not finite ({len(bad)} of {len(pts)} points are not)",
                                   file=file, prim=mesh_path, attribute="points"))
    if not topology:
        empty = np.zeros(0, np.int32)
        return MeshData(mesh_path, pts, empty, empty)
    # int32 views of USD's own arrays (no copy: a 1.75M-point face has 10M indices)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or np.zeros(0, np.int32))
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or np.zeros(0, np.int32))
    if counts.size and counts.min() < 3:
        _fail(problems, AssetError(f"face {int(np.argmin(counts))} has fewer than 3 vertices", file=file,
                                   prim=mesh_path, attribute="faceVertexCounts"))
    if counts.sum() != len(indices):
        _fail(problems, AssetError(f"faceVertexCounts add up to {int(counts.sum())}, but there are {len(indices)} "
                                   "faceVertexIndices", file=file, prim=mesh_path, attribute="faceVertexCounts"))
    elif len(indices) and (indices.min() < 0 or indices.max() >= len(pts)):
        _fail(problems, AssetError(f"faceVertexIndices reach {int(indices.max())}, past the {len(pts)} points",
                                   file=file, prim=mesh_path, attribute="faceVertexIndices"))
    return MeshData(mesh_path, pts, counts, indices)
