"""ARKit blend shapes on ICT faces: the sample's UsdSkel BlendShapes, ``measure --from-blendshapes``,
``usdsmile solve --vocabulary arkit`` and its outputs (JSON, SkelAnimation, Live Link Face CSV).

Faces: the shipped sample, and another ICT identity (``narrow``: three identity modes at +-3 SD)
built here with the same shapes. UsdSkel evaluates the written animations (UsdSkel.BakeSkinning).
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from conftest import SAMPLES, digest, run_cli
from ictfaces import ict_data, ict_face, part_range

#: known ARKit weights (ICT's spellings and others): an asymmetric smile with a dimple, and an
#: open-mouthed squinting one
KNOWN = {
    "asymmetric": {"mouthSmile_L": 0.8, "mouthSmileRight": 0.5, "cheekSquint_L": 0.6, "MouthDimpleRight": 0.3},
    "open": {"mouthSmile_L": 0.7, "mouthSmile_R": 0.7, "jawOpen": 0.3, "eyeSquintLeft": 0.4, "eyeSquint_R": 0.4},
}


@pytest.fixture(scope="module")
def faces(tmp_path_factory):
    folder = tmp_path_factory.mktemp("arkit")
    sample = folder / "ict_face.usda"
    shutil.copy(SAMPLES / "ict_face.usda", sample)
    shutil.copy(SAMPLES / "ict_face_arkit.usdc", folder)
    return {"sample": sample, "narrow": ict_face(folder, "narrow", blendshapes=True)}


def _spec(weights: dict) -> str:
    return ",".join(f"{n}={w}" for n, w in weights.items())


def test_the_52_arkit_names_and_their_spellings():
    from usdsmile.core import arkit

    assert len(arkit.CHANNELS) == 52 and len(arkit.pairs()) == 20
    for name in ("mouthSmile_L", "MouthSmileLeft", "mouthSmileLeft", "mouthSmile_l", "Face:mouthSmile_L", "mouthSmile.L"):
        assert arkit.parse(name) == ("mouthSmileLeft", None), name
    assert arkit.parse("browInnerUp_R") == ("browInnerUp", "R") and arkit.parse("jawLeft") == ("jawLeft", None)
    assert arkit.parse("smirk") is None
    ict = [str(n) for n in ict_data()["expression_names"]]
    channels = arkit.channels_of(ict)
    # ICT's 53: ARKit's 52 less tongueOut, with browInnerUp and cheekPuff split into halves
    assert len(ict) == 53 and set(arkit.CHANNELS) - set(channels) == {"tongueOut"}
    assert channels["browInnerUp"] == ["browInnerUp_L", "browInnerUp_R"] and channels["mouthClose"] == ["mouthClose"]
    assert arkit.match({"browInnerUp": 0.5, "MouthSmileLeft": 1}, ict) == {
        "browInnerUp_L": 0.5, "browInnerUp_R": 0.5, "mouthSmile_L": 1}
    with pytest.raises(KeyError):
        arkit.match({"tongueOut": 1}, ict)


def test_the_sample_carries_icts_shapes_as_usdskel_blendshapes_on_the_meshes_they_move():
    import usdsmile.usd  # noqa: F401
    from pxr import Usd, UsdSkel

    from usdsmile.usd.blendshapes import MOVE_TOL

    stage = Usd.Stage.Open(str(SAMPLES / "ict_face.usda"))
    root = stage.GetDefaultPrim()
    assert root.IsA(UsdSkel.Root)
    data = ict_data()
    names = [str(n) for n in data["expression_names"]]
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(root), Usd.PrimDefaultPredicate)
    shaped = {}
    for prim in root.GetChildren():
        if prim.GetTypeName() != "Mesh":
            continue
        binding = UsdSkel.BindingAPI(prim)
        shapes = list(binding.GetBlendShapesAttr().Get() or []) if prim.HasAPI(UsdSkel.BindingAPI) else []
        span = part_range(prim.GetName())
        moving = [n for n in names if np.linalg.norm(data["expressions"][names.index(n), span.start:span.stop],
                                                     axis=1).max() > MOVE_TOL]
        assert shapes == moving, prim.GetName()  # every shape that moves the mesh, no other
        if shapes:
            shaped[prim.GetName()] = shapes
            assert cache.GetSkinningQuery(prim).HasBlendShapes()  # UsdSkel finds them
            for n in shapes[:53:13]:
                shape = UsdSkel.BlendShape(stage.GetPrimAtPath(f"{prim.GetPath()}/{n}"))
                idx = np.asarray(shape.GetPointIndicesAttr().Get())
                off = np.asarray(shape.GetOffsetsAttr().Get())
                want = data["expressions"][names.index(n), span.start:span.stop]
                assert 0 < len(idx) <= span.stop - span.start and not shape.GetInbetweens()
                np.testing.assert_array_equal(off, want[idx])  # ICT's own deltas, bit for bit
                rest = np.delete(want, idx, axis=0)
                assert np.linalg.norm(rest, axis=1).max(initial=0) <= MOVE_TOL  # only sub-micron motion left out
    skin = UsdSkel.BlendShape(stage.GetPrimAtPath("/ICTFace/Skin/eyeBlink_L"))
    assert len(skin.GetPointIndicesAttr().Get()) < 0.5 * len(part_range("Skin"))  # sparse
    assert len(shaped["Skin"]) == 53 and "jawOpen" in shaped["LowerTeeth"] and "eyeBlink_L" in shaped["EyelashesLeft"]
    assert "EyeballLeft" not in shaped  # ICT's eyeLook shapes move the lids, not the eyeballs


def _posed_keypoints(face, weights: dict) -> tuple[np.ndarray, np.ndarray, tuple]:
    """Neutral and posed key points (face frame) read independently: the BlendShape prims'
    own arrays summed in float64 with UsdSkel's float weights, the rig's bindings."""
    import usdsmile.usd  # noqa: F401
    from pxr import Usd

    from usdsmile.core import arkit
    from usdsmile.core.frame import to_face
    from usdsmile.usd import usdio

    stage = Usd.Stage.Open(str(face))
    rig = usdio.read_rig(stage)
    mesh = stage.GetPrimAtPath(rig.mesh)
    rest = np.asarray(mesh.GetAttribute("points").Get(), dtype=np.float64)
    posed = rest.copy()
    names = list(mesh.GetAttribute("skel:blendShapes").Get())
    for n, w in arkit.match(weights, names).items():
        shape = stage.GetPrimAtPath(f"{rig.mesh}/{n}")
        idx = np.asarray(shape.GetAttribute("pointIndices").Get())
        posed[idx] += float(np.float32(w)) * np.asarray(shape.GetAttribute("offsets").Get(), dtype=np.float64)

    def kps(points):
        local = [rig.keypoints[l].binding.position(points) if rig.keypoints[l].binding.on_mesh
                 else rig.keypoints[l].neutral @ rig.frame[:3, :3] + rig.frame[3, :3] for l in rig.labels]
        return to_face(np.array(local), rig.frame)

    return kps(rest), kps(posed), rig.labels


@pytest.mark.parametrize("which", ["sample", "narrow"])
def test_measuring_from_blend_shapes_equals_measuring_from_keypoint_files_of_that_pose(faces, tmp_path, which):
    from usdsmile.usd import usdio

    face, weights = faces[which], KNOWN["asymmetric"]
    before = digest(face)
    neutral, smiling, labels = _posed_keypoints(face, weights)
    for name, pts in (("neutral", neutral), ("smiling", smiling)):
        (tmp_path / f"{name}.json").write_text(json.dumps({l: [float(c) for c in p] for l, p in zip(labels, pts)}))
    out_bs, out_kp = tmp_path / "bs.usda", tmp_path / "kp.usda"
    proc = run_cli("measure", face, "--from-blendshapes", _spec(weights), "--smile", "warm", "--into", face, "-o", out_bs)
    assert proc.returncode == 0, proc.stderr
    proc = run_cli("measure", tmp_path / "neutral.json", tmp_path / "smiling.json", "--smile", "warm",
                   "--into", face, "-o", out_kp)
    assert proc.returncode == 0, proc.stderr
    a, b = (usdio.read_rig(usdio.open_stage(p)).smiles["warm"] for p in (out_bs, out_kp))
    assert a.labels == b.labels and np.abs(a.parameters).max() > 0.05
    assert np.abs(a.parameters - b.parameters).max() <= 1e-9
    assert "blend shapes" in a.provenance.source and digest(face) == before
    assert run_cli("validate", out_bs, "--strict").returncode == 0


def test_the_blend_shape_pose_is_icts_own_expression_and_usdskels(faces):
    """The pose agrees with ICT's linear model (neutral + sum of w * delta) and with UsdSkel's own
    float evaluation of the same weights."""
    from ictfaces import ict_points, skin_range

    from usdsmile.rigshapes import open_face
    from usdsmile.usd.blendshapes import MOVE_TOL

    f = open_face(faces["narrow"])
    weights = {"mouthSmile_L": 1.0, "cheekSquint_L": 0.5, "jawOpen": 0.25}
    mine = f.pose(weights)
    span = skin_range()
    want = ict_points("narrow", weights)[span.start:span.stop]
    assert np.abs(mine - want).max() < 3 * MOVE_TOL + 1e-5  # left-out sub-micron motion, float32 storage
    posed = _usdskel_points(faces["narrow"], f.shapes.names, weights)
    assert np.abs(posed - mine).max() < 2e-5  # float32 evaluation, cm


def _usdskel_points(face, names, weights, anim: str | None = None) -> np.ndarray:
    """The skin's points as UsdSkel.BakeSkinning computes them (an animation with ``weights``
    added in the session layer, unless the stage has one already)."""
    import usdsmile.usd  # noqa: F401
    from pxr import Gf, Sdf, Usd, UsdSkel, Vt

    stage = Usd.Stage.Open(str(face))
    stage.SetEditTarget(stage.GetSessionLayer())
    if anim is None:
        a = UsdSkel.Animation.Define(stage, "/ICTFace/FaceSkel/Test")
        a.CreateBlendShapesAttr().Set(Vt.TokenArray(list(weights)))
        a.CreateBlendShapeWeightsAttr().Set(Vt.FloatArray([float(w) for w in weights.values()]), 1.0)
        UsdSkel.BindingAPI.Apply(stage.GetPrimAtPath("/ICTFace/FaceSkel")).CreateAnimationSourceRel().SetTargets(
            [Sdf.Path("/ICTFace/FaceSkel/Test")])
    assert UsdSkel.BakeSkinning(Usd.PrimRange(stage.GetPrimAtPath("/ICTFace")), Gf.Interval(1, 1))
    return np.asarray(stage.GetSessionLayer().QueryTimeSample(Sdf.Path("/ICTFace/Skin.points"), 1.0), dtype=np.float64)


@pytest.mark.parametrize("which", ["sample", "narrow"])
@pytest.mark.parametrize("case", sorted(KNOWN))
def test_solve_recovers_known_arkit_weights_and_their_keypoints(faces, tmp_path, which, case):
    from usdsmile.core import arkit
    from usdsmile.measure import measure
    from usdsmile.solve import solve

    measured = tmp_path / "measured.usda"
    measure(faces[which], None, "warm", faces[which], out=measured, blendshapes=KNOWN[case])
    sol = solve(measured, "warm", out=tmp_path / "solved")
    want = dict.fromkeys(arkit.CHANNELS, 0.0)
    want.update({arkit.parse(n)[0]: w for n, w in KNOWN[case].items()})
    err = max(abs(sol.channels[c] - want[c]) for c in arkit.CHANNELS)
    assert err <= 0.05, {c: round(sol.channels[c] - want[c], 3) for c in arkit.CHANNELS if abs(sol.channels[c] - want[c]) > 0.01}
    assert sol.errors.max() <= 0.01 * sol.eye_separation
    doc = json.loads((tmp_path / "solved.json").read_text())
    assert doc["weights"]["mouthSmileLeft"] == pytest.approx(sol.channels["mouthSmileLeft"], abs=1e-8)
    assert doc["channels_not_on_rig"] == ["tongueOut"] and doc["fit"]["max"] <= 0.01


def test_usdskel_plays_the_written_skelanimation_as_the_solved_pose(faces, tmp_path):
    from usdsmile import rigshapes

    proc = run_cli("solve", faces["sample"], "--smile", "duchenne", "-o", tmp_path / "d", "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["format"] == "usdsmile.solve" and doc["weights"]["mouthSmileLeft"] > 0.9
    f = rigshapes.open_face(faces["sample"])
    skin = _usdskel_points(tmp_path / "d.usda", None, None, anim="written")
    mine = f.pose({n: w for n, w in doc["rig_shapes"].items() if w})
    assert np.abs(skin - mine).max() < 2e-5
    kp = rigshapes.keypoints_on(f.rig, skin)
    at = [f.rig.labels.index(l) for l in doc["fit"]["keypoints"]]
    from usdsmile.measure import fit_to

    duchenne = fit_to(f.rig, f.rig.smiles["duchenne"])
    lf, rf = f.rig.keypoints["LF"].neutral, f.rig.keypoints["RF"].neutral
    want = np.array([duchenne.smiling[duchenne.labels.index(l)] for l in doc["fit"]["keypoints"]])
    assert np.linalg.norm(kp[at] - want, axis=1).max() <= 0.01 * np.linalg.norm(lf - rf)
    assert run_cli("validate", tmp_path / "d.usda", "--strict").returncode == 0


def test_the_live_link_face_csv(faces, tmp_path):
    from usdsmile.core import livelink

    proc = run_cli("solve", faces["sample"], "--smile", "duchenne", "-o", tmp_path / "d", "--fps", "30")
    assert proc.returncode == 0, proc.stderr
    lines = (tmp_path / "d.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:3] == ["Timecode", "BlendShapeCount", "EyeBlinkLeft"] and len(header) == 63
    assert header[-9:] == ["HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
                           "RightEyeYaw", "RightEyePitch", "RightEyeRoll"] and "TongueOut" in header
    assert len(lines) == 2 and lines[1].split(",")[:2] == ["00:00:00:00.000", "61"]
    row = dict(zip(header, lines[1].split(",")))
    assert float(row["MouthSmileLeft"]) > 0.9 and float(row["TongueOut"]) == 0.0
    assert livelink.timecode(45, 30) == "00:00:01:15.000"
    assert livelink.write(tmp_path / "take.csv", [{"mouthSmile_L": 0.5}, {"JawOpen": 1, "HeadYaw": 0.1}] * 5, 60) == 10
    back = livelink.read(tmp_path / "take.csv")
    assert len(back) == 10 and back[1]["JawOpen"] == 1.0 and back[0]["MouthSmileLeft"] == 0.5


@pytest.mark.parametrize("args, message", [
    (("--from-blendshapes", "mouthSmirk_L=1"), "no blend shape mouthSmirk_L on the mesh"),
    (("--from-blendshapes", "mouthSmile_L=1.5"), "is outside [0, 1]"),
    (("--from-blendshapes", "mouthSmile_L"), "is not NAME=WEIGHT"),
])
def test_bad_blend_shape_weights_are_one_line_errors(faces, tmp_path, args, message):
    face = faces["sample"]
    before = digest(face)
    proc = run_cli("measure", face, *args, "--smile", "warm", "--into", face)
    assert proc.returncode == 1 and message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert digest(face) == before


def test_a_rig_without_blend_shapes_is_refused_in_one_line(tmp_path):
    hero = tmp_path / "hero.usda"
    shutil.copy(SAMPLES / "hero.usda", hero)
    for cmd in (("measure", hero, "--from-blendshapes", "mouthSmile_L=1", "--smile", "warm", "--into", hero),
                ("solve", hero, "--smile", "knowing")):
        proc = run_cli(*cmd)
        assert proc.returncode == 1 and "has no UsdSkel blend shapes" in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hero.usda"]


def test_validate_checks_the_blend_shape_sublayer_with_its_asset_not_alone(faces):
    folder = faces["sample"].parent
    proc = run_cli("validate", folder, "--json", "--strict")
    assets = [a["file"] for a in json.loads(proc.stdout)["assets"]]
    assert proc.returncode == 0 and not any(p.endswith("_arkit.usdc") for p in assets)
    assert any(p.endswith("ict_face.usda") for p in assets)
    alone = run_cli("validate", folder / "ict_face_arkit.usdc")  # named, it is checked: it is no asset
    assert alone.returncode == 1 and "rig-present" in alone.stdout


def test_solve_dry_run_writes_nothing_and_the_terms_are_the_flags(faces, tmp_path):
    face = faces["sample"]
    before = sorted(p.name for p in face.parent.iterdir()), digest(face)
    dry = run_cli("solve", face, "--smile", "duchenne", "-o", tmp_path / "d", "--dry-run", "--json")
    assert dry.returncode == 0, dry.stderr
    assert list(tmp_path.iterdir()) == [] and (sorted(p.name for p in face.parent.iterdir()), digest(face)) == before
    doc = json.loads(dry.stdout)
    assert doc["outputs"] == [str(tmp_path / f"d.{x}") for x in ("json", "usda", "csv")]
    assert doc["weights"]["mouthSmileLeft"] > 0.9
    # the terms each flag weighs: the JSON says what was used, and turning them off changes the fit
    loose = run_cli("solve", face, "--smile", "duchenne", "-o", tmp_path / "d", "--dry-run", "--json",
                    "--symmetry", "0", "--sparsity", "0")
    assert loose.returncode == 0, loose.stderr
    free = json.loads(loose.stdout)
    assert (free["terms"]["symmetry"], free["terms"]["sparsity"]) == (0.0, 0.0)
    assert doc["terms"]["symmetry"] > 0 and doc["terms"]["sparsity"] > 0
    used = lambda d: sum(w > 0.005 for w in d["weights"].values())  # noqa: E731
    assert used(free) >= used(doc)  # without the L1 term no fewer channels come on
    assert free["fit"]["max"] <= doc["fit"]["max"] + 1e-9  # nor does the fit get worse without the penalties
    assert free["weights"] != doc["weights"]
    for flag in ("--symmetry", "--sparsity"):
        bad = run_cli("solve", face, "--smile", "duchenne", "--dry-run", flag, "-1")
        assert bad.returncode == 2 and "--symmetry and --sparsity must be finite and not negative" in bad.stderr
    assert list(tmp_path.iterdir()) == []
