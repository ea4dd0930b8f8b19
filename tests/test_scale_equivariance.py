"""Per-axis scale equivariance of the whole mesh (issue 10): a face scaled per axis about O
gets exactly the scaled BlendShape, on the hero (through ``transfer``) and on the ICT skin
(built at test time from samples/source/ict).  The basis is computed in the face's
normalised frame (usdsmile.mesh.normalised)."""

from __future__ import annotations

import numpy as np
import pytest

import samplefaces
from conftest import SAMPLES
from ictface import rig_for, skin

from usdsmile.core import frame as ff
from usdsmile.core.model import SmileSet
from usdsmile.mesh import shapes
from usdsmile.mesh.deform import build_basis
from usdsmile.transfer import transfer
from usdsmile.usd import skel as skelio
from usdsmile.usd import usdio

SCALE = np.array([1.3, 0.8, 1.1])
#: the documented promise: the scaled face's offsets are the scaled offsets to 1e-6 of the peak
REL = 1e-6


def _face_asset(tmp_path, name, scale):
    face = samplefaces.canonical_face(2)
    hero = usdio.read_rig(usdio.open_stage(SAMPLES / "hero.usda"))
    pts = ff.to_mesh(ff.to_face(face.points, hero.frame) * scale, hero.frame)
    path = tmp_path / f"{name}.usda"
    samplefaces.write_face_asset(path, samplefaces.FaceMesh(pts, face.triangles, None), name=name)
    return path


def _face_offsets(path, smile):
    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage)
    n = len(usdio.read_mesh(stage, rig.mesh).points)
    off = skelio.read_blend_shape(stage, rig.mesh, smile, n)
    return off @ rig.frame[:3, :3].T  # mesh-local offsets -> face frame


def test_the_hero_scaled_per_axis_gets_exactly_the_scaled_blend_shape(tmp_path, hero):
    plain = _face_asset(tmp_path, "Plain", np.ones(3))
    scaled = _face_asset(tmp_path, "Scaled", SCALE)
    for dst in (plain, scaled):
        transfer(hero, dst, "knowing")
    a, b = _face_offsets(plain, "knowing"), _face_offsets(scaled, "knowing")
    peak = np.abs(b).max()
    assert peak > 0
    assert np.abs(b - a * SCALE).max() <= REL * peak


def _ict_offsets(points, frame, smile):
    _, tris, labels, handles = skin()
    rig = rig_for(points, labels, handles, frame)
    basis = shapes.basis(rig, points, tris, cache_dir=None)
    return shapes.mesh_offsets(rig, smile, basis) @ frame[:3, :3].T, rig  # face frame


def test_an_ict_face_scaled_per_axis_gets_exactly_the_scaled_blend_shape(tmp_path, monkeypatch):
    monkeypatch.setenv("USDSMILE_CACHE_DIR", str(tmp_path))
    points, tris, labels, handles = skin()
    frame = rig_for(points, labels, handles).frame
    scaled_points = ff.to_mesh(ff.to_face(points, frame) * SCALE, frame)
    rng = np.random.default_rng(5)
    params = rng.normal(scale=0.02, size=(len(labels), 3))  # fapu: unit-free, any face
    smile = SmileSet(name="test", labels=labels, parameters=params, mode="fapu")
    a, rig = _ict_offsets(points, frame, smile)
    b, _ = _ict_offsets(scaled_points, frame, smile)
    peak = np.abs(b).max()
    assert peak > 0
    assert np.abs(b - a * SCALE).max() <= REL * peak
    # and the test can tell: the basis of the face-frame mesh itself is not equivariant
    face_pts = ff.to_face(points, frame)
    d = shapes.handle_displacements(rig, smile)
    raw_a = build_basis(face_pts, tris, handles).apply(d)
    raw_b = build_basis(face_pts * SCALE, tris, handles).apply(d * SCALE)
    assert np.abs(raw_b - raw_a * SCALE).max() > 0.01 * np.abs(raw_b).max()


def test_a_flat_rig_cannot_be_normalised():
    from usdsmile.mesh.normalised import axis_scale

    pts = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    with pytest.raises(ValueError, match="no extent along z"):
        axis_scale(pts, [((0,), (1.0,)), ((1,), (1.0,)), ((2,), (1.0,))])
