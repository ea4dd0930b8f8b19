"""``usdsmile export``: glTF 2.0 morph targets that equal the USD BlendShapes, in metres and +Y up,
that the Khronos validator passes, with the bake's clip.

Real stages on disk: the hero (cm, Y up), the villain after a transfer (m, Z up: the axis
and unit conversion) and the ICT-FaceKit face (14 meshes: skin and attached parts).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import pytest

from usdsmile.cli import main
from usdsmile.export import export, point_offsets, read_glb, validator

SAMPLES = Path(__file__).resolve().parents[1] / "samples"
F32 = np.finfo(np.float32).eps


def _usd_shapes(path, smile):
    """prim -> (dense mesh-local BlendShape offsets, mesh points, local-to-world) of every mesh
    of the rig that has ``smile``'s BlendShape."""
    from pxr import Usd, UsdGeom

    from usdsmile.usd import skel, usdio
    from usdsmile.usd.attachments import read_attachments

    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage)
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    out = {}
    for prim in [rig.mesh] + [a.mesh for a in read_attachments(stage, rig)]:
        pts = usdio.read_mesh(stage, prim, topology=False).points
        shape = skel.read_blend_shape(stage, prim, smile, len(pts))
        if shape is not None:
            l2w = np.array(cache.GetLocalToWorldTransform(stage.GetPrimAtPath(prim)))
            out[prim] = (shape, pts, l2w)
    return out, UsdGeom.GetStageMetersPerUnit(stage), UsdGeom.GetStageUpAxis(stage)


def _equal_f32(a, b, what):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape, what
    scale = max(float(np.abs(b).max()), 1e-30)
    err = float(np.abs(a - b).max())
    assert err <= 4 * F32 * scale, f"{what}: max error {err:.3g} for offsets up to {scale:.3g}"


@pytest.fixture(scope="module")
def villain_knowing(tmp_path_factory):
    """The hero's knowing smile transferred onto the villain (a Z-up, metre stage): BlendShape."""
    from usdsmile.transfer import transfer

    out = tmp_path_factory.mktemp("villain") / "villain_knowing.usda"
    transfer(SAMPLES / "hero.usda", SAMPLES / "villain.usda", "knowing", out=out)
    return out


@pytest.fixture(scope="module")
def ict_baked(tmp_path_factory):
    """The ICT face baked (UsdSkel): BlendShapes on the skin and on the surface-attached parts."""
    from usdsmile.bake import bake

    out = tmp_path_factory.mktemp("ict") / "ict.bake.usda"
    bake(SAMPLES / "ict_face.usda", "duchenne", as_="skel", out=out)
    return out


def test_round_trip_equals_the_usd_blendshapes_z_up_metres(villain_knowing, tmp_path):
    glb = tmp_path / "villain.glb"
    result = export(villain_knowing, glb)
    assert result.sources == {"knowing": "blendshape"}
    back = read_glb(glb)
    assert back["upAxis"] == "Z" and back["metersPerUnit"] == 1.0
    shapes, mpu, up = _usd_shapes(villain_knowing, "knowing")
    assert list(shapes) == ["/Villain/Face"] and up == "Z"
    usd, pts, l2w = shapes["/Villain/Face"]
    mesh = back["meshes"]["/Villain/Face"]
    # in the mesh's USD space, as the BlendShape holds them
    _equal_f32(point_offsets(mesh, "knowing", len(pts), usd_space=True), usd, "USD space")
    # in glTF's: world Z up -> +Y, metres
    to_y_up = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=np.float64) * mpu
    _equal_f32(point_offsets(mesh, "knowing", len(pts)), usd @ l2w[:3, :3] @ to_y_up, "glTF space")
    world = pts @ l2w[:3, :3] + l2w[3, :3]
    pov = mesh["point_of_vertex"]
    expected = world @ to_y_up if pov is None else (world @ to_y_up)[pov]
    _equal_f32(mesh["positions"], expected, "positions")
    # the face stands up in glTF: its height is along +Y (the villain's is world Z)
    ext = mesh["positions"].max(axis=0) - mesh["positions"].min(axis=0)
    assert ext[1] > ext[2] and 0.05 < ext[1] < 1.0, ext


def test_multi_part_face_every_mesh_and_the_bake_agree(ict_baked, tmp_path):
    """Every mesh of the ICT rig is in the file; each morph target equals the BlendShape the bake
    wrote on that mesh, and exporting the unbaked asset (offsets computed as the bake computes
    them) gives the same targets."""
    baked = export(ict_baked, tmp_path / "baked.glb")
    computed = export(SAMPLES / "ict_face.usda", tmp_path / "computed.glb")
    assert baked.sources == {"duchenne": "blendshape"} and computed.sources == {"duchenne": "computed"}
    a, b = read_glb(tmp_path / "baked.glb"), read_glb(tmp_path / "computed.glb")
    assert len(a["meshes"]) == 14 and set(a["meshes"]) == set(b["meshes"])
    shapes, _, _ = _usd_shapes(ict_baked, "duchenne")
    assert "/ICTFace/Skin" in shapes and len(shapes) >= 2  # the skin and surface-attached parts
    for prim, (usd, pts, _) in shapes.items():
        got = point_offsets(a["meshes"][prim], "duchenne", len(pts), usd_space=True)
        _equal_f32(got, usd, prim)
        _equal_f32(point_offsets(b["meshes"][prim], "duchenne", len(pts), usd_space=True), usd, f"{prim} computed")
    skin = a["meshes"]["/ICTFace/Skin"]
    assert skin["point_of_vertex"] is not None  # faceVarying UVs split the skin's points
    assert len(np.unique(skin["point_of_vertex"])) == len(shapes["/ICTFace/Skin"][1])
    moving = [p for p, m in a["meshes"].items() if m["targets"]]
    assert set(moving) == set(shapes)  # rigid, eye and static parts carry no target


def test_key_points_head_rotation_and_the_baked_clip(tmp_path):
    from pygltflib import GLTF2

    from usdsmile.core import timing
    from usdsmile.core.frame import to_mesh
    from usdsmile.usd import usdio

    glb = tmp_path / "hero.glb"
    result = export(SAMPLES / "hero.usda", glb, smile="knowing", bake="1:48")
    assert result.animations == ["knowing", "bake"]
    g = GLTF2.load_binary(str(glb))
    back = read_glb(glb)
    stage = usdio.open_stage(SAMPLES / "hero.usda")
    rig = usdio.read_rig(stage)
    # key points: named nodes at the neutral positions, in metres (the hero is in cm, Y up)
    neutral = to_mesh(rig.neutral(rig.labels), rig.frame) * 0.01
    for label, p in zip(rig.labels, neutral):
        np.testing.assert_allclose(back["keypoints"][label], p, atol=1e-9)
    # the clip's weights are the bake's timing curve, frame by frame
    tl = timing.build("knowing", frames=(1, 48))
    anim = next(a for a in g.animations if a.name == "bake")
    blob = g.binary_blob()

    def data(i):
        acc = g.accessors[i]
        view = g.bufferViews[acc.bufferView]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc.type]
        return np.frombuffer(blob, np.float32, acc.count * width, view.byteOffset).reshape(acc.count, -1)

    face_node = next(i for i, n in enumerate(g.nodes) if n.name == "/Hero/Face")
    head_node = next(i for i, n in enumerate(g.nodes) if n.name == "Head")
    by_target = {(c.target.node, c.target.path): anim.samplers[c.sampler] for c in anim.channels}
    weights = by_target[(face_node, "weights")]
    np.testing.assert_allclose(data(weights.input)[:, 0], tl.times, atol=1e-6)
    np.testing.assert_allclose(data(weights.output)[:, 0], tl.weights[:, 0], atol=1e-6)
    quats = data(by_target[(head_node, "rotation")].output)
    apex = tl.apex_frames()[0] - tl.start
    head = g.nodes[head_node].extras["usdsmile"]["rotation"]["knowing"]
    assert abs(abs(float(np.dot(quats[apex], head))) - 1.0) < 1e-6  # the apex turns the head fully
    np.testing.assert_allclose(quats[0], [0, 0, 0, 1], atol=1e-7)  # and the first frame not at all
    assert np.degrees(2 * np.arccos(min(1.0, abs(head[3])))) > 1.0  # knowing turns the head


def _validator_or_skip():
    why = validator.available()
    if why:
        if os.environ.get("CI"):
            pytest.fail(f"CI must run the glTF validator: {why}")
        pytest.skip(why)


def test_khronos_validator_passes_the_samples_exports(villain_knowing, tmp_path):
    _validator_or_skip()
    files = [tmp_path / "hero.glb", tmp_path / "ict.glb", tmp_path / "villain.glb", tmp_path / "plain.glb"]
    export(SAMPLES / "hero.usda", files[0], bake="1:48")
    export(SAMPLES / "ict_face.usda", files[1], bake="1:24")
    export(villain_knowing, files[2])
    export(SAMPLES / "villain.usda", files[3])  # no smile at all
    reports = validator.reports(*files)
    for report in reports:
        issues = report["issues"]
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, (report["file"], issues["messages"][:5])
    assert reports[1]["info"]["hasMorphTargets"] and reports[1]["info"]["drawCallCount"] == 14
    assert reports[0]["info"]["animationCount"] == 3


def _digest(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_cli_errors_are_one_line_and_write_nothing(tmp_path, capsys):
    hero = SAMPLES / "hero.usda"
    before = _digest(hero)
    out = tmp_path / "x.glb"
    assert main(["export", str(hero), "-o", str(tmp_path / "x.usda")]) == 2
    assert main(["export", str(hero), "-o", str(out), "--smile", "bogus"]) == 1
    assert main(["export", str(SAMPLES / "villain.usda"), "-o", str(out), "--bake", "1:48"]) == 1
    assert main(["export", str(hero), "-o", str(out), "--bake", "9:3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all(l.startswith("usdsmile export: error: ") for l in err), err
    assert "unknown smile name 'bogus'" in err[1] and "no smile sets to bake" in err[2]
    assert not out.exists() and _digest(hero) == before
    assert main(["export", str(hero), "-o", str(out), "--smile", "knowing", "--json"]) == 0
    import json

    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == "usdsmile.export" and doc["smiles"] == ["knowing"]
    assert doc["meshes"]["/Hero/Face"]["targets"] == ["knowing"] and out.stat().st_size == doc["bytes"]


def test_without_pygltflib_or_three_it_says_so_in_one_line(tmp_path, monkeypatch, capsys):
    import subprocess
    import sys

    out = tmp_path / "face.glb"
    code = ("import sys; sys.modules['pygltflib'] = None\n"  # as if not installed
            "from usdsmile.cli import main\n"
            f"sys.exit(main(['export', {str(SAMPLES / 'hero.usda')!r}, '-o', {str(out)!r}]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(SAMPLES.parent)))
    assert proc.returncode == 1 and not out.exists()
    assert proc.stderr.strip() == ("usdsmile export: error: glTF needs pygltflib, which is not installed: "
                                   "pip install 'usdsmile[export]'")
    monkeypatch.setenv("USDSMILE_WEB_DIR", str(tmp_path / "no-web"))
    page = tmp_path / "face.html"
    assert main(["inspect", str(SAMPLES / "hero.usda"), "--html", str(page)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "three.js is not vendored" in err[0] and not page.exists()


def test_the_eyeballs_turn_with_the_gaze_as_bake_turns_them(tmp_path):
    """The hero's knowing smile moves the pupils (2.5 mm); on the ICT face the eyeballs are the
    pupils' eye prims. The glTF clip's gaze is the bake's ``xformOp:orient:smileGaze``, frame
    by frame: the same angle about the same world axis."""
    from pxr import Gf, Usd, UsdGeom
    from pygltflib import GLTF2

    from usdsmile.bake import bake
    from usdsmile.transfer import transfer

    face, baked, glb = tmp_path / "ict_knowing.usda", tmp_path / "ict_knowing.bake.usda", tmp_path / "g.glb"
    transfer(SAMPLES / "hero.usda", SAMPLES / "ict_face.usda", "knowing", out=face)
    bake(face, "knowing", frames="1:48", out=baked)
    export(face, glb, smile="knowing", bake="1:48")
    g = GLTF2.load_binary(str(glb))
    blob = g.binary_blob()
    anim = next(a for a in g.animations if a.name == "bake")
    stage = Usd.Stage.Open(str(baked))
    w2g = np.eye(3) * UsdGeom.GetStageMetersPerUnit(stage)  # the ICT face is Y up
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    turned = 0.0
    for label, prim in (("LH", "/ICTFace/EyeballLeft"), ("RH", "/ICTFace/EyeballRight")):
        node = next(i for i, n in enumerate(g.nodes) if n.name == f"Gaze_{label}")
        assert [g.nodes[c].name for c in g.nodes[g.nodes[node].children[0]].children] == [prim]
        sampler = next(anim.samplers[c.sampler] for c in anim.channels
                       if c.target.node == node and c.target.path == "rotation")
        acc = g.accessors[sampler.output]
        quats = np.frombuffer(blob, np.float32, acc.count * 4, g.bufferViews[acc.bufferView].byteOffset).reshape(-1, 4)
        attr = stage.GetPrimAtPath(prim).GetAttribute("xformOp:orient:smileGaze")
        eye_axes = np.array(Gf.Matrix4d(cache.GetLocalToWorldTransform(stage.GetPrimAtPath(prim))))[:3, :3]
        for i, frame in enumerate(range(1, 49)):
            q = attr.Get(frame)
            usd_angle = 2 * np.arctan2(np.linalg.norm(np.array(q.GetImaginary())), abs(q.GetReal()))
            gl_angle = 2 * np.arctan2(np.linalg.norm(quats[i, :3].astype(np.float64)), abs(float(quats[i, 3])))
            assert abs(usd_angle - gl_angle) < 1e-5, (label, frame, usd_angle, gl_angle)
            if usd_angle > 1e-4:
                axis_usd = np.array(q.GetImaginary()) @ eye_axes @ w2g * np.sign(q.GetReal())
                axis_gl = quats[i, :3] * np.sign(quats[i, 3])
                cos = axis_usd @ axis_gl / np.linalg.norm(axis_usd) / np.linalg.norm(axis_gl)
                assert cos > 0.9999, (label, frame, cos)
            turned = max(turned, usd_angle)
    assert np.degrees(turned) > 0.5  # the eyes did turn


def test_export_validate_runs_the_khronos_validator_and_reports_it(tmp_path, capsys):
    _validator_or_skip()
    out = tmp_path / "hero.glb"
    assert main(["export", str(SAMPLES / "hero.usda"), "-o", str(out), "--validate", "--json"]) == 0
    import json

    doc = json.loads(capsys.readouterr().out)
    assert doc["validator"]["errors"] == 0 and doc["validator"]["warnings"] == 0, doc["validator"]
    assert main(["export", str(SAMPLES / "hero.usda"), "-o", str(out), "--validate"]) == 0
    text = capsys.readouterr().out
    assert "gltf-validator " in text and ": 0 errors, 0 warnings" in text, text


def test_inspect_html_refuses_the_picture_flags_it_would_ignore(tmp_path, capsys):
    page = tmp_path / "hero.html"
    for extra in (["-o", str(tmp_path / "x.png")], ["--turntable", "12"], ["--view", "side"], ["--no-labels"]):
        assert main(["inspect", str(SAMPLES / "hero.usda"), "--html", str(page), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--html writes a page and takes no picture flags: " + extra[0] in err[0], err
    assert not page.exists() and not (tmp_path / "x.png").exists()


def _outward_fraction(glb) -> float:
    """Of the face mesh's glTF triangles (counter-clockwise = front), the share whose front
    faces away from the mesh's centre."""
    import pygltflib

    from usdsmile.export.gltfio import _accessor_array

    gltf = pygltflib.GLTF2.load_binary(str(glb))
    blob = gltf.binary_blob()
    node = next(n for n in gltf.nodes if (n.extras or {}).get("usdsmile", {}).get("prim", "").endswith("/Face"))
    prim = gltf.meshes[node.mesh].primitives[0]
    pts = _accessor_array(gltf, blob, prim.attributes.POSITION).astype(np.float64)
    tris = _accessor_array(gltf, blob, prim.indices).astype(np.int64).reshape(-1, 3)
    a, b, c = (pts[tris[:, k]] for k in range(3))
    normal = np.cross(b - a, c - a)
    return float(np.mean(np.einsum("ij,ij->i", normal, (a + b + c) / 3 - pts.mean(axis=0)) > 0))


@pytest.mark.parametrize("mirror, left", [(False, False), (True, False), (False, True), (True, True)],
                         ids=["as is", "mirrored", "leftHanded", "mirrored leftHanded"])
def test_a_mirrored_or_left_handed_face_keeps_usds_front_faces_in_gltf(villain_knowing, tmp_path, mirror, left):
    """glTF's counter-clockwise front must be the side USD shows as the front: a mirroring
    transform reverses the winding of the baked positions but not which side is the front (the
    villain's face still faces out), ``orientation = "leftHanded"`` declares the other side."""
    shot = tmp_path / "shot.usda"
    scale = "(-1, 1, 1)" if mirror else "(1, 1, 1)"
    orient = '\n            uniform token orientation = "leftHanded"' if left else ""
    shot.write_text(f'''#usda 1.0
(
    defaultPrim = "Shot"
    metersPerUnit = 1
    upAxis = "Z"
)
def Xform "Shot"
{{
    double3 xformOp:scale = {scale}
    uniform token[] xformOpOrder = ["xformOp:scale"]
    def "Villain" (prepend references = @{villain_knowing}@</Villain>)
    {{
        over "Face"
        {{{orient}
        }}
    }}
}}
''')
    out = tmp_path / "shot.glb"
    assert main(["export", str(shot), "-o", str(out), "--smile", "knowing"]) == 0
    outward = _outward_fraction(out)
    assert outward > 0.8 if not left else outward < 0.2, outward  # the villain's own front faces out


def test_a_face_under_a_shear_is_refused_in_one_line(villain_knowing, tmp_path, capsys):
    shot = tmp_path / "sheared.usda"
    shot.write_text(f'''#usda 1.0
(
    defaultPrim = "Shot"
    metersPerUnit = 1
    upAxis = "Z"
)
def Xform "Shot"
{{
    double3 xformOp:scale = (1, 2, 1)
    uniform token[] xformOpOrder = ["xformOp:scale"]
    def "Villain" (prepend references = @{villain_knowing}@</Villain>)
    {{
    }}
}}
''')
    out = tmp_path / "sheared.glb"
    assert main(["export", str(shot), "-o", str(out), "--smile", "knowing"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "shears or scales unevenly" in err[0] and "/Shot/Villain/Face" in err[0]
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["sheared.usda"]
