"""``usdsmile author`` on a multi-part face: attachments proposed by name and geometry,
``--attach`` overrides, ``--eyes`` binds the pupils; bad input is refused in one line."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import digest, run_cli
from ictfaces import build_ict, ict_data

from usdsmile.usd import attachments, usdio

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "ict_face.usda"
EYES = "/ICTFace/EyeballLeft,/ICTFace/EyeballRight"


@pytest.fixture
def bare_ict(tmp_path):
    """The ICT sample without its rig, and a key-point file of the landmarks (pupils unbound)."""
    from pxr import Sdf, Usd

    asset = tmp_path / "bare_ict.usda"
    shutil.copy(SAMPLE, asset)
    shutil.copy(SAMPLE.parent / "ict_face_arkit.usdc", tmp_path)  # its blend shapes, which it sublayers
    layer = Sdf.Layer.FindOrOpen(str(asset))
    Usd.Stage.Open(layer).RemovePrim("/ICTFace/SmileRig")
    layer.Save()
    d = ict_data()
    lm, pts = d["landmarks68"], d["neutral"].astype(float)
    kp = {l: {"vertex": int(lm[v[0]])} if len(v) == 1 else {"position": pts[[int(lm[i]) for i in v]].mean(0).tolist()}
          for l, v in build_ict().KEYPOINT_LANDMARKS.items()}
    kp.update(LH={"vertex": None}, RH={"vertex": None})
    keys = tmp_path / "ict_keypoints.json"
    keys.write_text(json.dumps({"keypoints": kp}))
    return asset, keys


def _rig(path):
    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage)
    return stage, rig, {a.mesh: a for a in attachments.read_attachments(stage, rig)}


def test_author_proposes_the_samples_attachments_and_binds_the_pupils_to_the_eyes(bare_ict, tmp_path):
    asset, keys = bare_ict
    out = tmp_path / "rigged.usda"
    # the sample's overrides (samples/build_ict.py OVERRIDES): eye blends rigid, gums and tongue
    # on the jaw (the sample adds jaw weights read off ICT's jawOpen, which --attach cannot)
    proc = run_cli("author", asset, "--mesh", "/ICTFace/Skin", "--keypoints", keys, "--eyes", EYES, "-o", out, "--json",
                   *[a for side in ("Left", "Right") for a in ("--attach", f"/ICTFace/EyeBlend{side}=rigid")],
                   "--attach", "/ICTFace/GumsAndTongue=jaw")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["on_eye_prims"] == ["LH", "RH"] and len(summary["attachments"]) == 13
    _, rig, atts = _rig(out)
    _, want_rig, want = _rig(SAMPLE)
    assert {m: (a.mode, a.key_point) for m, a in atts.items()} == {m: (a.mode, a.key_point) for m, a in want.items()}
    for mesh, a in atts.items():
        if a.mode == "surface":
            assert np.array_equal(a.binding.vertices, want[mesh].binding.vertices), mesh
            assert np.allclose(a.binding.offsets, want[mesh].binding.offsets, atol=1e-9), mesh
    # the pupils: on their eye prims, in front of the eyeball's centre along the face's +Z
    for label, eye in zip(("LH", "RH"), EYES.split(",")):
        b = rig.keypoints[label].binding
        assert (b.kind, b.eye) == ("eye", eye)
        assert np.linalg.norm(rig.keypoints[label].neutral[:2] - want_rig.keypoints[label].neutral[:2]) < 0.15
    assert proc.returncode == 0 and run_cli("validate", out).returncode == 0


def test_attach_overrides_the_proposal_and_no_attach_attaches_nothing(bare_ict, tmp_path):
    asset, keys = bare_ict
    out = tmp_path / "jaw.usda"
    proc = run_cli("author", asset, "--mesh", "/ICTFace/Skin", "--keypoints", keys,
                   "--attach", "/ICTFace/GumsAndTongue=jaw", "--attach", "/ICTFace/EyeBlendLeft=static", "-o", out)
    assert proc.returncode == 0, proc.stderr
    _, _, atts = _rig(out)
    assert atts["/ICTFace/GumsAndTongue"].mode == "jaw" and atts["/ICTFace/EyeBlendLeft"].mode == "static"
    # without --eyes the eyeballs cannot follow a gaze: proposed rigid, and the output says why
    assert atts["/ICTFace/EyeballLeft"].mode == "rigid" and "--eyes" in proc.stdout
    none = tmp_path / "none.usda"
    assert run_cli("author", asset, "--mesh", "/ICTFace/Skin", "--keypoints", keys, "--no-attach", "-o", none).returncode == 0
    assert _rig(none)[2] == {}


def test_author_binds_the_heros_pupils_to_its_eye_spheres_where_the_sample_has_them(hero, tmp_path):
    out = tmp_path / "hero_eyes.usda"
    proc = run_cli("author", hero, "--mesh", "/Hero/Face", "--profile", "mediapipe468",
                   "--eyes", "/Hero/LeftEye,/Hero/RightEye", "-o", out)
    assert proc.returncode == 0, proc.stderr
    got, want = _rig(out)[1], _rig(hero)[1]
    for label in ("LH", "RH"):
        assert got.keypoints[label].binding == want.keypoints[label].binding
        assert np.allclose(got.keypoints[label].neutral, want.keypoints[label].neutral, atol=1e-9)


def _refused(proc, asset, before, out, *, where):
    assert proc.returncode == 1, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and where in lines[0] and str(asset) in lines[0], lines
    assert digest(asset) == before and not Path(out).exists()


def test_a_surface_mesh_with_no_skin_near_it_is_refused(bare_ict, tmp_path):
    from pxr import Gf, Sdf, Usd, UsdGeom

    asset, keys = bare_ict
    layer = Sdf.Layer.FindOrOpen(str(asset))
    stage = Usd.Stage.Open(layer)
    card = UsdGeom.Mesh.Define(stage, "/ICTFace/EyelashesStray")
    card.CreatePointsAttr([Gf.Vec3f(0, 0, 60), Gf.Vec3f(1, 0, 60), Gf.Vec3f(0, 1, 60)])
    card.CreateFaceVertexCountsAttr([3])
    card.CreateFaceVertexIndicesAttr([0, 1, 2])
    layer.Save()
    before, out = digest(asset), tmp_path / "out.usda"
    proc = run_cli("author", asset, "--mesh", "/ICTFace/Skin", "--keypoints", keys, "-o", out)
    _refused(proc, asset, before, out, where="</ICTFace/EyelashesStray>.points: no skin surface near it")
    proc = run_cli("author", asset, "--mesh", "/ICTFace/Skin", "--keypoints", keys, "--attach", "/ICTFace/UpperTeeth=surface",
                   "--attach", "/ICTFace/EyelashesStray=static", "-o", out)
    _refused(proc, asset, before, out, where="</ICTFace/UpperTeeth>.points: no skin surface near it")


def test_an_eye_prim_that_is_not_xformable_or_not_centred_is_refused(bare_ict, tmp_path):
    asset, keys = bare_ict
    before, out = digest(asset), tmp_path / "out.usda"
    proc = run_cli("author", asset, "--mesh", "/ICTFace/Skin", "--keypoints", keys,
                   "--eyes", "/ICTFace/Skin/Face,/ICTFace/EyeballRight", "-o", out)
    _refused(proc, asset, before, out, where="</ICTFace/Skin/Face>.xformOpOrder: the eye prim for LH is a GeomSubset")
    proc = run_cli("author", asset, "--mesh", "/ICTFace/Skin", "--keypoints", keys,
                   "--eyes", "/ICTFace/UpperTeeth,/ICTFace/EyeballRight", "-o", out)
    _refused(proc, asset, before, out, where="</ICTFace/UpperTeeth>.xformOpOrder: the eye prim's origin is")
    # in place (no -o) the asset is left as it was too
    proc = run_cli("author", asset, "--mesh", "/ICTFace/Skin", "--keypoints", keys, "--eyes", "/ICTFace/Nope,/ICTFace/EyeballRight")
    assert proc.returncode == 1 and "</ICTFace/Nope>: no eye prim there" in proc.stderr and digest(asset) == before


@pytest.mark.parametrize("flag", [["--attach", "UpperTeeth=rigid"], ["--attach", "/ICTFace/UpperTeeth=glued"],
                                  ["--eyes", "/ICTFace/EyeballLeft"], ["--attach", "/ICTFace/UpperTeeth=rigid", "--no-attach"]])
def test_malformed_flags_are_usage_errors(bare_ict, flag):
    asset, keys = bare_ict
    before = digest(asset)
    proc = run_cli("author", asset, "--mesh", "/ICTFace/Skin", "--keypoints", keys, *flag)
    assert proc.returncode == 2 and digest(asset) == before, proc.stderr
