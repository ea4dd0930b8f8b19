"""``--profile mediapipe468`` binds by vertex number, so it must refuse meshes of another numbering."""

from __future__ import annotations

import numpy as np
import pytest

import samplefaces

from usdsmile.mesh.subdivision import loop_subdivide
from usdsmile.usd import usdio
from usdsmile.author import check_topology
from usdsmile.core.errors import AssetError
from usdsmile.mesh import profile_topology
from usdsmile.usd.usdio import MeshData

from conftest import SAMPLES, digest, run_cli


def _reordered_copy(src, dst, seed=0):
    """The villain with its points renumbered (same surface, same triangles, other numbering)."""
    from pxr import Usd, UsdGeom, Vt

    stage = Usd.Stage.Open(str(src))
    rig = usdio.read_rig(stage)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(rig.mesh))
    pts = np.asarray(mesh.GetPointsAttr().Get())
    idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
    perm = np.random.default_rng(seed).permutation(len(pts))  # new[i] = old[perm[i]]
    inverse = np.argsort(perm)
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts[perm]))
    mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(inverse[idx].astype(np.int32)))
    stage.RemovePrim(rig.path)
    stage.GetRootLayer().Export(str(dst))
    return rig.mesh


def test_the_samples_and_every_subdivision_level_have_the_topology():
    face = samplefaces.canonical_face(0)
    for levels in (0, 1, 2):
        pts, tris = loop_subdivide(face.points, face.triangles, levels) if levels else (face.points, face.triangles)
        check_topology(MeshData("/F", pts, np.full(len(tris), 3), tris.ravel()), "mediapipe468")
    for name in ("hero.usda", "villain.usda"):
        stage = usdio.open_stage(SAMPLES / name)
        rig = usdio.read_rig(stage)
        check_topology(usdio.read_mesh(stage, rig.mesh), "mediapipe468")


def test_a_reordered_or_retriangulated_mesh_is_refused():
    face = samplefaces.canonical_face(0)
    tris = face.triangles
    swap = tris.copy()
    swap[[0, 1]] = swap[[1, 0]]  # triangle order does not matter at the 468-point level
    assert profile_topology.check(swap, 468, 468, [profile_topology.triangles_hash(tris)]) is None
    relabel = np.arange(468)
    relabel[[10, 11]] = [11, 10]
    assert "other triangles" in profile_topology.check(relabel[tris], 468, 468,
                                                       [profile_topology.triangles_hash(tris)])
    with pytest.raises(AssetError, match=r"<\/F>\.faceVertexIndices: is not the mediapipe468 topology"):
        check_topology(MeshData("/F", face.points, np.full(len(tris), 3), relabel[tris].ravel()), "mediapipe468")
    extra = np.r_[face.points, face.points[:1]]
    with pytest.raises(AssetError, match="has 469 points"):
        check_topology(MeshData("/F", extra, np.full(len(tris), 3), tris.ravel()), "mediapipe468")


def test_author_refuses_a_reordered_villain_and_writes_nothing(tmp_path):
    copy = tmp_path / "villain_reordered.usda"
    mesh_path = _reordered_copy(SAMPLES / "villain.usda", copy)
    before = digest(copy)
    proc = run_cli("author", copy, "--mesh", mesh_path, "--profile", "mediapipe468")
    assert proc.returncode == 1, proc.stderr
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1, proc.stderr
    assert str(copy) in lines[0] and f"<{mesh_path}>.faceVertexIndices" in lines[0]
    assert "not the mediapipe468 topology" in lines[0]
    assert digest(copy) == before and sorted(p.name for p in tmp_path.iterdir()) == [copy.name]
