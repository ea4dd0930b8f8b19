"""``usdsmile bake``: UsdSkel and point-sample animation layers, key-point tracks, bad input.

The skel bake is checked with OpenUSD's own evaluation (UsdSkel.BakeSkinning): at
the apex it gives the neutral mesh plus the smile's offsets turned about the pivot
by the set's head rotation, at the first frame the neutral mesh.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import digest, run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

from usdsmile import bake
from usdsmile.cli import main
from usdsmile.core import frame as face_frame
from usdsmile.core import rotation
from usdsmile.core.errors import AssetError, KeyPointError, UsageError
from usdsmile.mesh import shapes
from usdsmile.usd import skel as skelio
from usdsmile.usd import usdio

# ---------------------------------------------------------------- helpers


def world_points(stage, mesh_path: str, t: float) -> np.ndarray:
    from pxr import UsdGeom

    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(mesh_path))
    p = np.asarray(mesh.GetPointsAttr().Get(t), dtype=np.float64)
    m = np.array(UsdGeom.XformCache(t).GetLocalToWorldTransform(mesh.GetPrim()))
    return np.c_[p, np.ones(len(p))] @ m[:, :3]


def skinned_world_points(path: Path, times) -> dict[float, np.ndarray]:
    """UsdSkel.BakeSkinning on a stage of ``path`` (edits go to its session layer)."""
    from pxr import Gf, Usd, UsdSkel

    stage = Usd.Stage.Open(str(path))
    roots = [UsdSkel.Root(p) for p in stage.Traverse() if p.IsA(UsdSkel.Root)]
    assert len(roots) == 1
    mesh_path = usdio.read_rig(stage).mesh
    session = stage.GetSessionLayer()
    session.timeCodesPerSecond = stage.GetTimeCodesPerSecond()  # else its samples are rescaled
    stage.SetEditTarget(session)
    assert UsdSkel.BakeSkinning(roots[0], Gf.Interval(min(times), max(times)))
    return {t: world_points(stage, mesh_path, t) for t in times}


def expected_world(asset: Path, smile: str, weight: float, pivot_face=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Independent of bake.py: neutral + w * offsets, turned about the pivot by the set's
    rotation slerped by w, in world space."""
    from pxr import UsdGeom
    from scipy.spatial.transform import Rotation

    stage = usdio.open_stage(asset)
    rig = usdio.read_rig(stage)
    mesh = usdio.read_mesh(stage, rig.mesh)
    s = rig.smiles[smile]
    from usdsmile.usd.anatomy import eyeballs

    off = shapes.mesh_offsets(rig, s, shapes.basis(rig, mesh.points, mesh.triangles, eyeballs=eyeballs(stage, rig)))
    r_face = Rotation.from_rotvec(weight * Rotation.from_matrix(
        rotation.matrix(s.rotation, s.rotation_order)).as_rotvec()).as_matrix()
    a = rig.frame[:3, :3]
    pivot = face_frame.to_mesh(np.asarray(pivot_face, dtype=float)[None], rig.frame)[0]
    local = (mesh.points + weight * off - pivot) @ (a.T @ r_face.T @ a) + pivot
    m = np.array(UsdGeom.XformCache().GetLocalToWorldTransform(stage.GetPrimAtPath(rig.mesh)))
    return np.c_[local, np.ones(len(local))] @ m[:, :3]


def face_size(asset: Path) -> float:
    return shapes.face_size(usdio.read_rig(usdio.open_stage(asset)))


@pytest.fixture(scope="module")
def hero_bakes(tmp_path_factory, samples):
    """One copy of the hero baked three ways (skel, points, keypoints), default timing."""
    folder = tmp_path_factory.mktemp("hero_bakes")
    asset = folder / "hero.usda"
    shutil.copy(samples / "hero.usda", asset)
    before = digest(asset)
    skel = bake.bake(asset, "knowing")
    points = bake.bake(asset, "knowing", as_="points", out=folder / "hero.points.usda")
    keys = bake.bake(asset, "knowing", as_="keypoints")
    return dict(asset=asset, before=before, skel=skel, points=points, keys=keys, folder=folder)


# ---------------------------------------------------------------- the skel layer


def test_default_output_is_a_new_layer_beside_the_asset_that_sublayers_it(hero_bakes):
    from pxr import Sdf

    asset = hero_bakes["asset"]
    out = asset.with_name("hero.bake.usda")
    assert hero_bakes["skel"].written == [str(out)]
    assert digest(asset) == hero_bakes["before"]  # the asset is never rewritten
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert list(layer.subLayerPaths) == ["./hero.usda"]


def test_stage_metadata_timing_and_the_assets_units(hero_bakes):
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(hero_bakes["skel"].written[0]))
    assert layer.timeCodesPerSecond == 24 and layer.framesPerSecond == 24
    assert (layer.startTimeCode, layer.endTimeCode) == (1, 48)
    info = layer.pseudoRoot
    assert info.GetInfo("upAxis") == "Y" and info.GetInfo("metersPerUnit") == 0.01
    assert layer.defaultPrim == "Hero"


def test_skel_layout_skelroot_skeleton_animation_binding_and_shape(hero_bakes):
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(hero_bakes["skel"].written[0])
    root = stage.GetPrimAtPath("/Hero")
    assert root.GetTypeName() == "SkelRoot"  # the bake layer's def beats the asset's Xform
    assert Usd.ModelAPI(root).GetKind() == "component"  # the asset's other opinions stay
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/Hero/SmileSkel"))
    assert list(skel.GetJointsAttr().Get()) == [skelio.HEAD_JOINT]
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Hero/SmileSkel/SmileAnim"))
    assert UsdSkel.BindingAPI(skel.GetPrim()).GetAnimationSourceRel().GetTargets() == [anim.GetPath()]
    # OpenUSD issue 3873: joint transforms always authored, rotations time-sampled
    for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(), anim.GetScalesAttr()):
        assert attr.HasAuthoredValue()
    assert anim.GetRotationsAttr().GetNumTimeSamples() == 48
    assert anim.GetBlendShapeWeightsAttr().GetNumTimeSamples() == 48
    assert list(anim.GetBlendShapesAttr().Get()) == ["knowing"]
    mesh = stage.GetPrimAtPath("/Hero/Face")
    binding = UsdSkel.BindingAPI(mesh)
    assert binding.GetSkeletonRel().GetTargets() == [skel.GetPath()]
    assert binding.GetJointIndicesPrimvar().GetInterpolation() == UsdGeom.Tokens.constant
    assert list(binding.GetJointIndicesPrimvar().Get()) == [0]
    assert list(binding.GetJointWeightsPrimvar().Get()) == [1.0]
    shape = UsdSkel.BlendShape(stage.GetPrimAtPath(skelio.shape_path("/Hero/Face", "knowing")))
    n_points = len(UsdGeom.Mesh(mesh).GetPointsAttr().Get())
    indices = shape.GetPointIndicesAttr().Get()
    moving = hero_bakes["skel"].moving_points["knowing"]
    # sparse when that is smaller (16 bytes a moving point against 12 a point), else dense
    if moving * 16 < n_points * 12:
        assert len(indices) == len(shape.GetOffsetsAttr().Get()) == moving
    else:  # the hero's mask: nearly every point moves (all but the upper outline)
        assert len(indices) == 0 and len(shape.GetOffsetsAttr().Get()) == n_points
    assert 0 < moving < n_points


@pytest.mark.parametrize("pivot", ["O", "K"])
def test_usdskel_evaluation_gives_the_smile_at_the_apex_and_neutral_at_the_first_frame(
        tmp_path, samples, pivot):
    asset = tmp_path / "hero.usda"
    shutil.copy(samples / "hero.usda", asset)
    result = bake.bake(asset, "knowing", pivot=pivot, frames="1:48")
    apex = result.segments[0]["apex"]
    skinned = skinned_world_points(Path(result.written[0]), [1, apex])
    tol = 1e-5 * face_size(asset)
    pivot_face = result.pivot
    assert np.abs(skinned[1] - expected_world(asset, "knowing", 0.0)).max() < tol
    assert np.abs(skinned[apex] - expected_world(asset, "knowing", 1.0, pivot_face)).max() < tol
    if pivot == "K":  # a different pivot really moves the result
        assert np.abs(skinned[apex] - expected_world(asset, "knowing", 1.0)).max() > 100 * tol


def test_points_and_skel_bakes_agree_at_every_frame(hero_bakes):
    from pxr import Usd

    skinned = skinned_world_points(Path(hero_bakes["skel"].written[0]), list(range(1, 49)))
    points = Usd.Stage.Open(hero_bakes["points"].written[0])
    tol = 1e-5 * face_size(hero_bakes["asset"])
    worst = max(np.abs(skinned[t] - world_points(points, "/Hero/Face", t)).max() for t in range(1, 49))
    assert worst < tol


def test_points_layer_samples_points_and_extent_and_turns_the_mesh(hero_bakes):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(hero_bakes["points"].written[0])
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Hero/Face"))
    assert mesh.GetPointsAttr().GetNumTimeSamples() == 48
    assert mesh.GetExtentAttr().GetNumTimeSamples() == 48
    names = [op.GetOpName() for op in mesh.GetOrderedXformOps()]
    assert names[-3:] == ["xformOp:translate:smilePivot", "xformOp:orient:smileHead",
                          "!invert!xformOp:translate:smilePivot"]
    assert stage.GetPrimAtPath("/Hero").GetTypeName() == "Xform"  # no UsdSkel needed


def test_the_eyes_turn_with_the_head_and_look_where_the_smile_puts_the_pupils(hero_bakes):
    from pxr import Usd, UsdGeom

    asset = hero_bakes["asset"]
    rig = usdio.read_rig(usdio.open_stage(asset))
    smiling = shapes.smiling_positions(rig, rig.smiles["knowing"])
    apex = hero_bakes["skel"].segments[0]["apex"]
    for out in (hero_bakes["skel"].written[0], hero_bakes["points"].written[0]):
        stage = Usd.Stage.Open(out)
        for label, eye in (("LH", "/Hero/LeftEye"), ("RH", "/Hero/RightEye")):
            prim = stage.GetPrimAtPath(eye)
            m1 = np.array(UsdGeom.XformCache(1).GetLocalToWorldTransform(prim))
            ma = np.array(UsdGeom.XformCache(apex).GetLocalToWorldTransform(prim))
            # the eye's centre and the neutral pupil in its own space
            pupil_world = face_frame.to_mesh(rig.keypoints[label].neutral[None], rig.frame)[0]
            pupil_local = np.append(pupil_world, 1) @ np.linalg.inv(m1)
            got = (pupil_local @ ma)[:3] - ma[3, :3]
            # expected: the smiling pupil's direction from the centre, turned by the head
            centre_face = face_frame.to_face(m1[3:, :3], rig.frame)[0]
            want_face = smiling[label] - centre_face
            s = rig.smiles["knowing"]
            want_face = rotation.matrix(s.rotation, s.rotation_order) @ want_face
            want = face_frame.vectors_to_mesh(want_face[None], rig.frame)[0]
            cos = got @ want / np.linalg.norm(got) / np.linalg.norm(want)
            assert cos > 1 - 1e-9, (out, label)
            assert np.allclose(np.array(UsdGeom.XformCache(48).GetLocalToWorldTransform(prim)), m1, atol=1e-6)


def test_a_sequence_of_smiles_on_one_timeline(tmp_path, samples):
    from pxr import Usd, UsdSkel

    asset = tmp_path / "hero.usda"
    shutil.copy(samples / "hero.usda", asset)
    result = bake.bake(asset, "knowing:1-24,paper_table4:25-60", out=tmp_path / "seq.usda")
    stage = Usd.Stage.Open(result.written[0])
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1, 60)
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Hero/SmileSkel/SmileAnim"))
    assert list(anim.GetBlendShapesAttr().Get()) == ["knowing", "paper_table4"]
    apexes = [s["apex"] for s in result.segments]
    assert list(anim.GetBlendShapeWeightsAttr().Get(apexes[0])) == [1, 0]
    assert list(anim.GetBlendShapeWeightsAttr().Get(apexes[1])) == [0, 1]
    assert list(anim.GetBlendShapeWeightsAttr().Get(24)) == [0, 0]
    skinned = skinned_world_points(Path(result.written[0]), apexes)
    tol = 1e-5 * face_size(asset)
    for smile, t in zip(["knowing", "paper_table4"], apexes):
        assert np.abs(skinned[t] - expected_world(asset, smile, 1.0)).max() < tol


def test_a_placed_z_up_metre_face_bakes_in_its_own_space(tmp_path, samples, villain):
    """The villain stands under a translated, rotated xform: skel and points still agree."""
    from pxr import Usd

    from usdsmile.transfer import transfer

    transfer(samples / "hero.usda", villain, "knowing")
    before = digest(villain)
    skel = bake.bake(villain, "knowing", frames="1:12", fps=12)
    points = bake.bake(villain, "knowing", frames="1:12", fps=12, as_="points", out=tmp_path / "v.points.usdc")
    assert digest(villain) == before
    stage = Usd.Stage.Open(skel.written[0])
    assert stage.GetMetadata("upAxis") == "Z" and stage.GetMetadata("metersPerUnit") == 1
    assert stage.GetTimeCodesPerSecond() == 12
    apex = skel.segments[0]["apex"]
    skinned = skinned_world_points(Path(skel.written[0]), list(range(1, 13)))
    tol = 1e-5 * face_size(villain)
    assert np.abs(skinned[apex] - expected_world(villain, "knowing", 1.0)).max() < tol
    p_stage = Usd.Stage.Open(points.written[0])
    for t in range(1, 13):
        assert np.abs(skinned[t] - world_points(p_stage, "/Villain/Face", t)).max() < tol
    assert Path(points.written[0]).read_bytes()[:8] == b"PXR-USDC"  # -o's suffix is honoured


def test_the_transfers_blend_shape_is_reused_not_duplicated(tmp_path, samples, villain):
    from pxr import Usd, UsdSkel

    from usdsmile.transfer import transfer

    transfer(samples / "hero.usda", villain, "knowing")
    stage0 = usdio.open_stage(villain)
    n = len(usdio.read_mesh(stage0, "/Villain/Face").points)
    transferred = skelio.read_blend_shape(stage0, "/Villain/Face", "knowing", n)
    result = bake.bake(villain, "knowing")
    stage = Usd.Stage.Open(result.written[0])
    binding = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Villain/Face"))
    assert list(binding.GetBlendShapesAttr().Get()) == ["knowing"]
    assert [str(p) for p in binding.GetBlendShapeTargetsRel().GetTargets()] == [
        skelio.shape_path("/Villain/Face", "knowing")]
    baked = skelio.read_blend_shape(stage, "/Villain/Face", "knowing", n)
    assert np.abs(baked - transferred).max() < 1e-6 * face_size(villain)


# ---------------------------------------------------------------- rotation maths


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-3.1, 3.1), min_size=3, max_size=3), st.floats(0, 1))
def test_numpy_rotation_helpers_match_scipy(v, w):
    from scipy.spatial.transform import Rotation

    v = np.asarray(v)
    r = rotation.from_rotvec(v)[0]
    assert np.allclose(r, Rotation.from_rotvec(v).as_matrix(), atol=1e-12)
    q = rotation.quat_from_matrix(r)[0]
    ref = Rotation.from_rotvec(v).as_quat()  # x, y, z, w
    ref = np.r_[ref[3], ref[:3]] * (1 if ref[3] >= 0 else -1)
    assert np.allclose(q, ref, atol=1e-9) or np.isclose(abs(q[0]), 0, atol=1e-9)
    assert np.allclose(rotation.from_rotvec(w * rotation.rotvec(r))[0], Rotation.from_rotvec(w * Rotation.from_matrix(r).as_rotvec()).as_matrix(), atol=1e-9)


def test_a_warm_usd_bake_loads_no_scipy(tmp_path, hero):
    bake.bake(hero, "knowing", out=tmp_path / "warmup.usda")  # fills the basis cache
    code = ("import sys; from usdsmile import bake; "
            f"bake.bake({str(hero)!r}, 'knowing', out={str(tmp_path / 'w.usda')!r}); "
            "print([m for m in sys.modules if m.startswith('scipy')])")
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=Path(bake.__file__).parent.parent)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


# ---------------------------------------------------------------- keypoints


def test_keypoint_tracks_as_json_and_csv(hero_bakes):
    asset = hero_bakes["asset"]
    json_path, csv_path = (Path(p) for p in hero_bakes["keys"].written)
    assert json_path.name == "hero.bake.json" and csv_path.name == "hero.bake.csv"
    doc = json.loads(json_path.read_text())
    assert doc["format"] == "usdsmile.keypoints" and doc["version"] == 1 and doc["fps"] == 24
    assert doc["frames"] == list(range(1, 49))
    rig = usdio.read_rig(usdio.open_stage(asset))
    assert doc["labels"] == list(rig.labels)
    pos = np.asarray(doc["positions"])
    assert pos.shape == (48, len(rig.labels), 3)
    smiling = shapes.smiling_positions(rig, rig.smiles["knowing"])
    apex = doc["segments"][0]["apex"] - 1
    assert np.allclose(pos[0], rig.neutral(), atol=1e-8)
    assert np.allclose(pos[apex], [smiling[l] for l in rig.labels], atol=1e-8)
    assert np.allclose(doc["rotation"][apex], rig.smiles["knowing"].rotation, atol=1e-7)
    assert np.allclose(doc["rotation"][0], 0, atol=1e-9)
    rows = list(csv.reader(csv_path.open()))
    header = rows[0]
    assert header[:2] == ["frame", "time"] and header[2:5] == ["LA.x", "LA.y", "LA.z"]
    assert header[-3:] == ["rx", "ry", "rz"] and len(rows) == 49
    assert np.allclose([float(x) for x in rows[apex + 1][2:-3]], pos[apex].ravel(), atol=1e-8)


# ---------------------------------------------------------------- command line and bad input


def test_the_command_line_in_a_subprocess(tmp_path, hero):
    out = tmp_path / "anim.usdc"
    proc = run_cli("bake", hero, "--smile", "Knowing smile", "--frames", "0:23", "--fps", "12",
                   "--curve", "linear", "-o", out, "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["written"] == [str(out)] and summary["frames"] == [0, 23]
    assert summary["segments"][0]["curve"] == "linear"
    assert out.read_bytes()[:8] == b"PXR-USDC"


def _truncated_mesh(path: Path) -> None:
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Hero/Face"))
    pts = mesh.GetPointsAttr().Get()
    mesh.GetPointsAttr().Set(pts[:300])
    mesh.GetFaceVertexCountsAttr().Set([3])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2])
    stage.GetRootLayer().Save()


@pytest.mark.parametrize("args,code,message", [
    (["--frames", "10:5"], 2, "reversed"),
    (["--frames", "5:5"], 2, "empty"),
    (["--fps", "0"], 2, "--fps must be > 0"),
    (["--fps", "-24"], 2, "--fps must be > 0"),
    (["--curve", "bouncy"], 2, "unknown easing curve"),
    (["--pivot", "nose"], 2, "--pivot"),
    (["--smile", "warm"], 1, "the asset has: knowing, paper_table4"),
    (["--smile", "knowing:1-24,paper_table4:20-48"], 2, "overlap"),
    (["--smile", "knowing:1-60", "--frames", "1:48"], 2, "outside"),
    (["--as", "points", "--fps", "nan"], 2, "--fps must be > 0"),
    (["--as", "keypoints", "--smile", "warm"], 1, "no smile set 'warm'"),
    (["-o", "{asset}"], 2, "the asset itself"),
    (["-o", "{dir}/out.txt"], 2, "output must end in"),
])
def test_bad_input_is_one_clear_error_and_nothing_is_written(tmp_path, hero, capsys, args, code, message):
    before = digest(hero)
    args = [a.format(asset=hero, dir=tmp_path) for a in args]
    if "--smile" not in args:
        args += ["--smile", "knowing"]
    rc = main(["bake", str(hero), *args])
    err = capsys.readouterr().err
    assert rc == code, err
    assert message in err and err.count("\n") == 1
    assert digest(hero) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hero.usda"]


@pytest.mark.parametrize("as_", ["skel", "points"])
def test_a_mesh_that_lost_the_rigs_bound_vertices_is_refused(tmp_path, hero, as_):
    _truncated_mesh(hero)
    before = digest(hero)
    with pytest.raises(KeyPointError, match="past the mesh's 300 points"):
        bake.bake(hero, "knowing", as_=as_)
    assert digest(hero) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hero.usda"]


def test_an_asset_without_smile_sets_is_refused(villain):
    with pytest.raises(AssetError, match="no smile sets"):
        bake.bake(villain, "knowing")
    assert not villain.with_name("villain.bake.usda").exists()


def test_library_flags_are_checked_before_the_asset_is_opened(tmp_path):
    with pytest.raises(UsageError, match="--as"):
        bake.bake(tmp_path / "missing.usda", "knowing", as_="fbx")


# ---------------------------------------------------------------- optional real client


BLENDER_PROBE = r"""
import json, sys, bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.usd_import(filepath=sys.argv[1])
scene = bpy.context.scene
out = {"version": bpy.app.version_string, "fps": scene.render.fps,
       "range": [scene.frame_start, scene.frame_end], "objects": {}, "values": {}}
for o in bpy.data.objects:
    keys = o.data.shape_keys if o.type == "MESH" else None
    out["objects"][o.name] = {"type": o.type, "keys": list(keys.key_blocks.keys()) if keys else [],
                              "animated": bool(keys and keys.animation_data and keys.animation_data.action),
                              "modifiers": [m.type for m in getattr(o, "modifiers", [])]}
    if keys:
        for f in json.loads(sys.argv[2]):
            scene.frame_set(f)
            out["values"].setdefault(o.name, {})[str(f)] = {k.name: k.value for k in keys.key_blocks}
print("PROBE" + json.dumps(out))
"""


def _python_with_bpy() -> str | None:
    """This interpreter if it has bpy, else $USDSMILE_BPY_PYTHON (a separate venv: bpy
    bundles its own USD, kept out of this process)."""
    import importlib.util
    import os
    import sys

    if importlib.util.find_spec("bpy") is not None:
        return sys.executable
    return os.environ.get("USDSMILE_BPY_PYTHON") or None


@pytest.mark.optional_client
def test_blender_imports_the_blend_shape_as_an_animated_shape_key(hero_bakes):
    import subprocess

    python = _python_with_bpy()
    if python is None:
        pytest.skip("Blender's bpy is not installed (pip install bpy, or set USDSMILE_BPY_PYTHON "
                    "to a Python that has it)")
    result = hero_bakes["skel"]
    apex, hold_end = result.segments[0]["apex"], result.segments[0]["hold_end"]
    frames = [1, apex, hold_end, 48]
    proc = subprocess.run([python, "-c", BLENDER_PROBE, result.written[0], json.dumps(frames)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    probe = json.loads(proc.stdout.split("PROBE", 1)[1])
    face = probe["objects"]["Face"]
    assert "knowing" in face["keys"] and face["animated"]
    assert "ARMATURE" in face["modifiers"]  # the head joint came along
    assert probe["fps"] == 24 and probe["range"] == [1, 48]
    values = probe["values"]["Face"]
    assert values["1"]["knowing"] == pytest.approx(0.0, abs=1e-6)
    assert values[str(apex)]["knowing"] == pytest.approx(1.0, abs=1e-6)
    assert values[str(hold_end)]["knowing"] == pytest.approx(1.0, abs=1e-6)
    assert values["48"]["knowing"] == pytest.approx(0.0, abs=1e-6)
