"""usdsmile transfer: hero <-> villain, frames and scales, the whole mesh, and bad input."""

from __future__ import annotations

import json
import os
import stat

import numpy as np
import pytest
import samplefaces
from conftest import SAMPLES, digest, run_cli

from usdsmile.cli import main
from usdsmile.core import frame as ff
from usdsmile.mesh import shapes, topology
from usdsmile.transfer import transfer
from usdsmile.usd import rigwrite, usdio
from usdsmile.usd import skel as skelio

#: documented round-trip tolerance (README/docs): parameters are unit-free ratios, so
#: hero -> villain -> hero reproduces the hero's smiling key points to rounding.
ROUND_TRIP_REL = 1e-9


def rig_of(path):
    return usdio.read_rig(usdio.open_stage(path))


def test_transfer_hero_to_villain_stores_set_key_points_and_blend_shape(hero, villain, capsys):
    assert main(["transfer", str(hero), str(villain), "--smile", "knowing"]) == 0
    assert "smile knowing" in capsys.readouterr().out
    stage = usdio.open_stage(villain)
    rig = usdio.read_rig(stage)
    s = rig.smiles["knowing"]
    src = rig_of(hero).smiles["knowing"]
    assert s.provenance.method == "transferred" and "hero.usda" in s.provenance.source
    assert np.array_equal(s.parameters, src.parameters) and np.array_equal(s.rotation, src.rotation)
    from usdsmile.core import params

    assert np.allclose(s.smiling, params.apply(s.labels, rig.neutral(s.labels), s.parameters), rtol=1e-12)
    mesh = usdio.read_mesh(stage, rig.mesh)
    offsets = skelio.read_blend_shape(stage, rig.mesh, "knowing", len(mesh.points))
    assert offsets is not None and np.abs(offsets).max() > 0
    # stage metadata kept
    from pxr import UsdGeom

    assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0


def test_villain_to_hero_and_the_round_trip_reproduce_the_hero(hero, villain, tmp_path):
    original = rig_of(hero).smiles["knowing"]
    assert main(["transfer", str(hero), str(villain), "--smile", "knowing", "--no-mesh"]) == 0
    hero2 = tmp_path / "hero2.usda"
    samplefaces.write_face_asset(hero2, samplefaces.canonical_face(2), name="Hero", eyes=True)
    assert main(["transfer", str(villain), str(hero2), "--smile", "knowing", "--no-mesh"]) == 0
    back = rig_of(hero2).smiles["knowing"]
    scale = np.abs(original.smiling).max()
    assert np.abs(back.smiling - original.smiling).max() <= ROUND_TRIP_REL * scale


def _copy_with(tmp_path, name, points_local_fn, placement=samplefaces.Placement()):
    face = samplefaces.canonical_face(2)
    hero_rig = rig_of(SAMPLES / "hero.usda")
    pts = points_local_fn(face.points, hero_rig)
    path = tmp_path / f"{name}.usda"
    samplefaces.write_face_asset(path, samplefaces.FaceMesh(pts, face.triangles, None), name=name,
                                 placement=placement)
    return path


@pytest.mark.parametrize("mode", ["fapu", "paper"])
def test_a_face_scaled_per_axis_about_o_gets_exactly_the_scaled_smile(tmp_path, hero, mode):
    s = np.array([1.3, 0.8, 1.7])

    def scaled(points, rig):
        return ff.to_mesh(ff.to_face(points, rig.frame) * s, rig.frame)

    dst = _copy_with(tmp_path, "Scaled", scaled)
    result = transfer(hero, dst, "knowing", mode=mode, mesh=False)
    got = result.sets[0]
    src = rig_of(hero)
    src_smiling = dict(zip(src.smiles["knowing"].labels, src.smiles["knowing"].smiling))
    for label, p in zip(got.labels, got.smiling):
        if label in ("LH", "RH"):  # pupils: eye prims on the hero, lid centres here
            continue
        assert np.allclose(p, src_smiling[label] * s, rtol=0, atol=2e-6), label


def test_a_copy_under_a_turned_moved_z_up_metre_parent_gets_the_same_smile_in_its_frame(tmp_path, hero):
    place = samplefaces.Placement("Z", 1.0, (2.0, 5.0, -1.0), 33.0)
    dst = _copy_with(tmp_path, "Moved", lambda p, r: p, place)
    transfer(hero, dst, "knowing")
    src, got = rig_of(hero), rig_of(dst)
    a = dict(zip(src.smiles["knowing"].labels, src.smiles["knowing"].smiling))
    b = dict(zip(got.smiles["knowing"].labels, got.smiles["knowing"].smiling))
    for label in a:
        if label not in ("LH", "RH"):
            assert np.allclose(b[label] * 100.0, a[label], atol=1e-4), label
    # and the whole mesh: offsets in the face frame agree up to the unit
    st_dst = usdio.open_stage(dst)
    n = len(usdio.read_mesh(st_dst, got.mesh).points)
    off_dst = skelio.read_blend_shape(st_dst, got.mesh, "knowing", n)
    plain = _copy_with(tmp_path, "Plain", lambda p, r: p)
    transfer(hero, plain, "knowing")
    st_plain = usdio.open_stage(plain)
    plain_rig = usdio.read_rig(st_plain)
    off_plain = skelio.read_blend_shape(st_plain, plain_rig.mesh, "knowing", n)
    face_dst = off_dst @ got.frame[:3, :3].T
    face_plain = off_plain @ plain_rig.frame[:3, :3].T
    assert np.abs(face_dst * 100.0 - face_plain).max() <= 1e-4 * shapes.face_size(plain_rig)


def test_the_mesh_deformation_hits_every_key_point_keeps_the_outline_and_flips_nothing(hero):
    stage = usdio.open_stage(hero)
    rig = usdio.read_rig(stage)
    mesh = usdio.read_mesh(stage, rig.mesh)
    basis = shapes.basis(rig, mesh.points, mesh.triangles)
    for name in ("knowing", "paper_table4"):
        smile = rig.smiles[name]
        offsets = shapes.mesh_offsets(rig, smile, basis)
        target = shapes.smiling_positions(rig, smile)
        for label in shapes.handle_labels(rig):
            b = rig.keypoints[label].binding
            moved = ff.to_face(b.position(mesh.points + offsets)[None], rig.frame)[0]
            assert np.allclose(moved, target[label], atol=1e-9 * shapes.face_size(rig)), (name, label)
        # the outline above the lowest key point stays exactly still (the chin follows an
        # opening jaw: see usdsmile.mesh.static.default_static_mask)
        outline = max(topology.boundary_loops(mesh.triangles), key=len)
        face_pts = ff.to_face(mesh.points, rig.frame)
        lowest = min(rig.keypoints[l].neutral[1] for l in shapes.handle_labels(rig))
        upper = outline[face_pts[outline, 1] >= lowest]
        assert len(upper) > 0.6 * len(outline)
        assert np.abs(offsets[upper]).max() == 0.0
        assert len(topology.flipped_triangles(mesh.points, mesh.points + offsets, mesh.triangles)) == 0, name


def test_the_paper_smile_parts_the_lips(hero):
    stage = usdio.open_stage(hero)
    rig = usdio.read_rig(stage)
    mesh = usdio.read_mesh(stage, rig.mesh)
    offsets = shapes.mesh_offsets(rig, rig.smiles["paper_table4"], shapes.basis(rig, mesh.points, mesh.triangles))
    face_off = offsets @ rig.frame[:3, :3].T
    j, k = 13, 14  # MediaPipe's inner-lip middles (J above, K below)
    assert face_off[k, 1] < -0.5 and face_off[j, 1] > 0.0


def test_to_a_new_layer_leaves_dst_untouched_and_sublayers_it(hero, villain, tmp_path):
    before = digest(villain)
    out = tmp_path / "out" / "v.usda"
    out.parent.mkdir()
    assert main(["transfer", str(hero), str(villain), "--smile", "knowing", "-o", str(out)]) == 0
    assert digest(villain) == before
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(out))
    assert list(layer.subLayerPaths) == ["../villain.usda"]
    assert "knowing" in rig_of(out).smiles


def test_dry_run_writes_nothing(hero, villain, capsys):
    before = digest(villain)
    assert main(["transfer", str(hero), str(villain), "--smile", "all", "--dry-run"]) == 0
    assert "would write" in capsys.readouterr().out
    assert digest(villain) == before


def test_all_transfers_every_set_and_json_summarises(hero, villain, capsys):
    assert main(["transfer", str(hero), str(villain), "--smile", "all", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert sorted(s["name"] for s in doc["smiles"]) == ["knowing", "paper_table4"]
    assert sorted(rig_of(villain).smiles) == ["knowing", "paper_table4"]


# ------------------------------------------------------------------- bad input


def _err(proc):
    lines = [l for l in proc.stderr.strip().splitlines() if l.strip()]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


def test_a_smile_src_lacks_lists_the_ones_it_has(hero, villain):
    before = digest(villain)
    proc = run_cli("transfer", hero, villain, "--smile", "warm")
    assert proc.returncode == 1
    assert "the asset has: knowing, paper_table4" in _err(proc)
    assert digest(villain) == before


def test_dst_without_a_rig(hero, bare_face):
    before = digest(bare_face)
    proc = run_cli("transfer", hero, bare_face, "--smile", "knowing")
    assert proc.returncode == 1 and "no SmileRig prim" in _err(proc)
    assert digest(bare_face) == before


def test_dst_the_same_file_as_src(hero):
    before = digest(hero)
    proc = run_cli("transfer", hero, hero, "--smile", "knowing")
    assert proc.returncode == 2 and "same file" in _err(proc)
    link = hero.with_name("alias.usda")
    os.symlink(hero, link)
    assert run_cli("transfer", hero, link, "--smile", "knowing").returncode == 2
    assert digest(hero) == before


def test_dst_read_only(hero, villain):
    os.chmod(villain, stat.S_IRUSR | stat.S_IRGRP)
    before = digest(villain)
    try:
        proc = run_cli("transfer", hero, villain, "--smile", "knowing")
        assert proc.returncode == 1 and "read-only" in _err(proc)
        assert digest(villain) == before
    finally:
        os.chmod(villain, 0o644)


def test_profiles_that_differ_are_an_error_unless_common_is_asked(hero, villain, tmp_path):
    from pxr import Usd

    stage = Usd.Stage.Open(str(villain))
    stage.RemovePrim("/Villain/SmileRig/LH")
    stage.GetRootLayer().Save()
    before = digest(villain)
    proc = run_cli("transfer", hero, villain, "--smile", "knowing")
    assert proc.returncode == 1 and "key-point profiles differ: target lacks LH" in _err(proc)
    assert digest(villain) == before
    assert run_cli("transfer", hero, villain, "--smile", "knowing", "--common").returncode == 0
    assert "LH" not in rig_of(villain).smiles["knowing"].labels


def test_an_unknown_smile_name_also_lists_the_sets_src_has(hero, villain):
    proc = run_cli("transfer", hero, villain, "--smile", "grin")
    assert proc.returncode == 1
    assert "unknown smile name 'grin'; the asset has: knowing, paper_table4" in _err(proc)


def test_a_shape_where_few_points_move_is_written_sparse(tmp_path):
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Mesh.Define(stage, "/M")
    offsets = np.zeros((1000, 3))
    offsets[[3, 500, 999]] = [[0.1, 0, 0], [0, 0.2, 0], [0, 0, 0.3]]
    skelio.write_blend_shape(stage, "/M", "warm", offsets, face_size=1.0)
    shape = UsdSkel.BlendShape(stage.GetPrimAtPath("/M/Smile_warm"))
    assert list(shape.GetPointIndicesAttr().Get()) == [3, 500, 999]
    assert np.allclose(skelio.read_blend_shape(stage, "/M", "warm", 1000), offsets)
    offsets[:] = 0.01  # everything moves: dense, no indices
    skelio.write_blend_shape(stage, "/M", "warm", offsets, face_size=1.0)
    assert len(shape.GetPointIndicesAttr().Get()) == 0 and len(shape.GetOffsetsAttr().Get()) == 1000
    assert np.allclose(skelio.read_blend_shape(stage, "/M", "warm", 1000), offsets)


def test_the_fast_cache_path_skips_the_topology_and_never_serves_a_changed_mesh(hero, villain, tmp_path,
                                                                              monkeypatch):
    from pxr import Usd, UsdGeom, Vt

    cache = tmp_path / "cache"
    transfer(hero, villain, "knowing", cache_dir=cache)  # in place: records the edited file
    reads = []
    real = usdio.read_mesh
    monkeypatch.setattr(usdio, "read_mesh", lambda *a, **k: reads.append(k.get("topology", True)) or real(*a, **k))
    transfer(hero, villain, "paper_table4", cache_dir=cache)
    assert reads == [False, False]  # the warm path read points only (then recorded the edited file)
    first = skelio.read_blend_shape(usdio.open_stage(villain), "/Villain/Face", "paper_table4", 6990)
    # re-sculpt the mesh: the record no longer matches the file, the content key decides
    stage = Usd.Stage.Open(str(villain))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Villain/Face"))
    pts = np.array(mesh.GetPointsAttr().Get())
    pts[1000:1500] *= 1.05
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts))
    stage.GetRootLayer().Save()
    reads.clear()
    transfer(hero, villain, "paper_table4", cache_dir=cache)
    assert reads == [False, True, False]  # the record missed: the topology was read and hashed
    second = skelio.read_blend_shape(usdio.open_stage(villain), "/Villain/Face", "paper_table4", 6990)
    assert not np.allclose(first, second)
    stage = usdio.open_stage(villain)
    rig = usdio.read_rig(stage)
    m = real(stage, rig.mesh)
    fresh = shapes.mesh_offsets(rig, rig.smiles["paper_table4"], shapes.basis(rig, m.points, m.triangles,
                                                                              cache_dir=tmp_path / "fresh"))
    assert np.allclose(second, fresh, atol=1e-5)


def test_compact_keeps_a_usdc_from_growing_over_repeated_in_place_edits(hero, tmp_path):
    from pxr import Sdf, Usd

    other = tmp_path / "hero_bigger_smile.usda"
    other.write_bytes(hero.read_bytes())
    stage = Usd.Stage.Open(str(other))
    rig = usdio.read_rig(stage)
    s = rig.smiles["knowing"]
    rigwrite.write_smile_set(stage.GetPrimAtPath(rig.path), s.with_(parameters=s.parameters * 1.5, smiling=None))
    stage.GetRootLayer().Save()

    def sizes(compact: bool) -> list[int]:
        dst = tmp_path / f"dst_{compact}.usdc"
        Sdf.Layer.FindOrOpen(str(SAMPLES / "villain.usda")).Export(str(dst))
        out = []
        for src in (hero, other, hero, other):  # the same shape, other values each time
            transfer(src, dst, "knowing", compact=compact)
            out.append(dst.stat().st_size)
        return out

    grows, compact = sizes(False), sizes(True)
    assert grows[-1] > grows[0] * 1.5  # incremental crate saves keep the replaced arrays
    assert compact[-1] <= compact[0] * 1.01  # a compact rewrite holds only the live data
    dst = tmp_path / "dst_True.usdc"
    assert main(["transfer", str(hero), str(dst), "--smile", "knowing", "--compact"]) == 0
