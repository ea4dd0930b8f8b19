"""Stages with several characters, and instanced characters, through every command.

A shot is built here as studios build them: ``/World`` (an assembly) with ``/World/Hero`` and
``/World/Villain`` referencing samples/hero.usda and samples/villain.usda, each a
``kind = "component"`` model with its own SmileRig. Without ``--rig`` (transfer:
``--src-rig``/``--dst-rig``) every command refuses it, naming the rigs and the flag; with
it, every command works on that character only, and the referenced assets are untouched.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import SAMPLES, digest

from usdsmile.cli import main

HERO_RIG, VILLAIN_RIG = "/World/Hero/SmileRig", "/World/Villain/SmileRig"


def write_shot(folder: Path, name: str = "shot.usda", *, instanceable: bool = False,
               characters=(("Hero", "hero.usda"), ("Villain", "villain.usda"))) -> Path:
    """A shot layer referencing the sample characters (copied into ``folder``) under /World."""
    import usdsmile.usd  # noqa: F401 - the schema plugin, before the first stage is made
    from pxr import Kind, Sdf, Usd, UsdGeom

    for _, asset in characters:
        if not (folder / asset).exists():
            shutil.copy(SAMPLES / asset, folder / asset)
    path = folder / name
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    world = UsdGeom.Xform.Define(stage, "/World").GetPrim()
    Usd.ModelAPI(world).SetKind(Kind.Tokens.assembly)
    stage.SetDefaultPrim(world)
    for prim_name, asset in characters:
        prim = UsdGeom.Xform.Define(stage, f"/World/{prim_name}").GetPrim()
        prim.GetReferences().AddReference(f"./{asset}")
        Usd.ModelAPI(prim).SetKind(Kind.Tokens.component)
        if instanceable:
            prim.SetInstanceable(True)
    stage.GetRootLayer().Save()
    assert Sdf.Layer.FindOrOpen(str(path))
    return path


def run(argv, capsys) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def composed_rig(path: Path, rig: str):
    from usdsmile.usd import usdio

    return usdio.read_rig(usdio.open_stage(path), rig)


@pytest.fixture
def shot(tmp_path) -> Path:
    return write_shot(tmp_path)


def test_the_shot_is_two_component_models_with_a_rig_each(shot):
    from pxr import Usd

    from usdsmile.usd import usdio

    stage = usdio.open_stage(shot)
    assert [str(p.GetPath()) for p in usdio.find_rigs(stage)] == [HERO_RIG, VILLAIN_RIG]
    for name in ("Hero", "Villain"):
        assert Usd.ModelAPI(stage.GetPrimAtPath(f"/World/{name}")).GetKind() == "component"


@pytest.mark.parametrize("argv, flag", [
    (["transfer", "hero.usda", "shot.usda", "--smile", "knowing", "-o", "out.usda"], "--dst-rig"),
    (["transfer", "shot.usda", "villain.usda", "--smile", "knowing", "-o", "out.usda"], "--src-rig"),
    (["measure", "paper_table4.csv", "--smile", "warm", "--into", "shot.usda", "-o", "out.usda"], "--rig"),
    (["measure", "shot.usda", "shot.usda", "--smile", "warm", "--into", "villain.usda", "-o", "out.usda"],
     "--pose-rig"),
    (["bake", "shot.usda", "--smile", "knowing", "-o", "out.usda"], "--rig"),
    (["bake", "shot.usda", "--smile", "knowing", "--as", "keypoints", "-o", "out"], "--rig"),
    (["transfer", "shot.usda", "shot.usda", "--smile", "knowing", "--src-rig", "/World", "--dst-rig",
      VILLAIN_RIG, "-o", "out.usda"], "--src-rig"),
])
def test_without_the_flag_a_shot_is_refused_naming_the_rigs_and_the_flag(shot, argv, flag, capsys, monkeypatch):
    shutil.copy(SAMPLES / "paper_table4.csv", shot.parent)
    monkeypatch.chdir(shot.parent)
    before = {p.name: digest(p) for p in shot.parent.iterdir()}
    rc, out, err = run(argv, capsys)
    assert rc == 1, err
    line = err.strip()
    assert "\n" not in line and line.startswith(f"usdsmile {argv[0]}: error: ")
    assert HERO_RIG in line and VILLAIN_RIG in line and f"name one with {flag}" in line
    assert "usdsmile-tmp" not in line and "internal error" not in line
    assert {p.name: digest(p) for p in shot.parent.iterdir()} == before


def test_transfer_onto_one_character_of_a_shot_edits_the_shot_only(shot, capsys):
    hero, villain = shot.parent / "hero.usda", shot.parent / "villain.usda"
    refs = digest(hero), digest(villain)
    rc, out, err = run(["transfer", hero, shot, "--smile", "knowing", "--dst-rig", "/World/Villain", "--json"],
                       capsys)
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["target_rig"] == VILLAIN_RIG and doc["source_rig"] == "/Hero/SmileRig"
    assert (digest(hero), digest(villain)) == refs  # the overs are in the shot's layer
    assert "knowing" in composed_rig(shot, VILLAIN_RIG).smiles
    assert set(composed_rig(shot, HERO_RIG).smiles) == set(composed_rig(hero, None).smiles)  # the hero as it was
    from pxr import Usd

    stage = Usd.Stage.Open(str(shot))
    assert stage.GetPrimAtPath("/World/Villain/Face/Smile_knowing").GetTypeName() == "BlendShape"
    assert not stage.GetPrimAtPath("/World/Hero/Face/Smile_knowing")  # the hero's own set has no shape yet
    rc, out, err = run(["validate", shot], capsys)
    assert rc == 0, out + err  # two characters, a rig each: a valid shot


def test_one_characters_smile_onto_another_within_one_stage(shot, capsys):
    out_layer = shot.parent / "out.usda"
    rc, out, err = run(["transfer", shot, shot, "--smile", "knowing", "--src-rig", "/World/Hero",
                        "--dst-rig", "/World/Villain", "-o", out_layer], capsys)
    assert rc == 0, err
    assert "/World/Hero/SmileRig onto /World/Villain/SmileRig" in out
    moved = composed_rig(out_layer, VILLAIN_RIG).smiles["knowing"]
    src = composed_rig(shot, HERO_RIG).smiles["knowing"]
    assert np.allclose(moved.parameters, src.parameters) and moved.provenance.method == "transferred"
    rc, out, err = run(["transfer", shot, shot, "--smile", "knowing", "--src-rig", "/World/Hero",
                        "--dst-rig", "/World/Hero/SmileRig"], capsys)
    assert rc == 2 and "same file" in err  # one rig onto itself is no transfer


def test_measure_into_one_character_and_from_rigged_poses_of_a_shot(shot, capsys, monkeypatch):
    monkeypatch.chdir(shot.parent)
    shutil.copy(SAMPLES / "paper_table4.csv", shot.parent)
    rc, out, err = run(["measure", "paper_table4.csv", "--smile", "warm", "--into", "shot.usda", "--rig",
                        "/World/Hero", "-o", "m.usda", "--json"], capsys)
    assert rc == 0, err
    assert json.loads(out)["rig"] == HERO_RIG and "warm" in composed_rig(shot.parent / "m.usda", HERO_RIG).smiles
    assert "warm" not in composed_rig(shot.parent / "m.usda", VILLAIN_RIG).smiles
    rc, out, err = run(["measure", "shot.usda", "shot.usda", "--pose-rig", "/World/Villain", "--smile", "warm",
                        "--into", "villain.usda", "-o", "m2.usda"], capsys)
    assert rc == 0, err  # the villain's neutral against itself: a zero smile, measured through its rig
    assert np.allclose(composed_rig(shot.parent / "m2.usda", None).smiles["warm"].parameters, 0, atol=1e-9)


def test_bake_one_character_makes_its_model_root_the_skel_root(shot, capsys):
    from pxr import Usd, UsdSkel

    out_layer = shot.parent / "shot.bake.usda"
    rc, out, err = run(["bake", shot, "--smile", "knowing", "--rig", "/World/Hero", "--dry-run"], capsys)
    assert rc == 0, err
    assert "would write" in out and not out_layer.exists()
    rc, out, err = run(["bake", shot, "--smile", "knowing", "--rig", HERO_RIG, "--json"], capsys)
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["format"] == "usdsmile.bake" and doc["rig"] == HERO_RIG and doc["written"] == [str(out_layer)]
    stage = Usd.Stage.Open(str(out_layer))
    assert stage.GetPrimAtPath("/World/Hero").GetTypeName() == "SkelRoot"
    assert stage.GetPrimAtPath("/World").GetTypeName() == "Xform"  # not the shot's root
    assert stage.GetPrimAtPath("/World/Villain").GetTypeName() != "SkelRoot"
    binding = UsdSkel.BindingAPI(stage.GetPrimAtPath("/World/Hero/Face"))
    assert binding.GetSkeletonRel().GetTargets()
    rc, out, err = run(["validate", out_layer], capsys)
    assert rc == 0, out + err


def test_author_in_a_shot_attaches_only_the_characters_own_meshes(shot, capsys):
    out_layer = shot.parent / "rigged.usda"
    rc, out, err = run(["author", shot, "--mesh", "/World/Villain/Face", "--profile", "mediapipe468",
                        "-o", out_layer, "--json"], capsys)
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["rig"] == VILLAIN_RIG
    assert all(a["mesh"].startswith("/World/Villain/") for a in doc["attachments"]), doc["attachments"]
    rc, out, err = run(["validate", out_layer], capsys)
    assert rc == 0, out + err


def test_validate_checks_every_character_of_a_shot(tmp_path, capsys):
    shot = write_shot(tmp_path)
    villain = tmp_path / "villain.usda"
    text = villain.read_text()
    villain.write_text(text.replace('rel mesh = </Villain/Face>', 'rel mesh = </Villain/Nothing>', 1))
    rc, out, err = run(["validate", shot, "--json"], capsys)
    assert rc == 1
    findings = json.loads(out)["assets"][0]["findings"]
    assert findings and all(f["prim"] is None or f["prim"].startswith("/World/Villain") for f in findings
                            if f["severity"] == "error")


def test_two_rigs_on_one_mesh_still_fail_validate(tmp_path, capsys):
    shot = write_shot(tmp_path, characters=(("Hero", "hero.usda"),))
    from pxr import Sdf, Usd

    stage = Usd.Stage.Open(str(shot))
    copy = stage.DefinePrim("/World/Hero/SmileRig2")
    copy.GetReferences().AddInternalReference(Sdf.Path("/World/Hero/SmileRig"))
    stage.GetRootLayer().Save()
    rc, out, err = run(["validate", shot], capsys)
    assert rc == 1 and "bind one mesh" in out and "rig-present" in out


@pytest.fixture
def instanced(tmp_path) -> Path:
    return write_shot(tmp_path, "inst.usda", instanceable=True)


@pytest.mark.parametrize("argv, prim", [
    (["transfer", "hero.usda", "inst.usda", "--smile", "knowing", "--dst-rig", "/World/Villain"], VILLAIN_RIG),
    (["transfer", "hero.usda", "inst.usda", "--smile", "knowing", "--dst-rig", "/World/Villain", "-o", "o.usda"],
     VILLAIN_RIG),
    (["measure", "paper_table4.csv", "--smile", "warm", "--into", "inst.usda", "--rig", HERO_RIG], HERO_RIG),
    (["bake", "inst.usda", "--smile", "knowing", "--rig", "/World/Hero"], HERO_RIG),
    (["author", "inst.usda", "--mesh", "/World/Hero/Face", "--profile", "mediapipe468", "--rig", HERO_RIG],
     "/World/Hero/Face"),  # the mesh it would bind is refused first
    (["author", "inst.usda", "--mesh", "/World/Hero/Face", "--profile", "mediapipe468", "--rig", "/World/Rig2"],
     "/World/Hero/Face"),
])
def test_an_instanced_character_is_refused_in_one_line_naming_file_prim_and_source(instanced, argv, prim, capsys,
                                                                                     monkeypatch):
    monkeypatch.chdir(instanced.parent)
    shutil.copy(SAMPLES / "paper_table4.csv", instanced.parent)
    before = {p.name: digest(p) for p in instanced.parent.iterdir()}
    rc, out, err = run(argv, capsys)
    assert rc == 1, err
    line = err.strip()
    assert "\n" not in line and f"inst.usda:<{prim}>" in line and "instanceable" in line, line
    character = "hero.usda" if prim.startswith("/World/Hero") else "villain.usda"
    assert f"instanceable = false on /World/{prim.split('/')[2]}" in line and character in line
    assert {p.name: digest(p) for p in instanced.parent.iterdir()} == before


def test_validate_reports_an_instanced_rig_as_the_commands_refuse_it(instanced, capsys):
    rc, out, err = run(["validate", instanced, "--json"], capsys)
    assert rc == 1
    errors = [f for f in json.loads(out)["assets"][0]["findings"] if f["severity"] == "error"]
    assert {f["prim"] for f in errors} == {HERO_RIG, VILLAIN_RIG}
    assert all(f["rule"] == "rig-present" and "instanceable" in f["message"] for f in errors)
    rc, _, err = run(["transfer", instanced.parent / "hero.usda", instanced, "--smile", "knowing",
                      "--dst-rig", HERO_RIG, "--dry-run"], capsys)
    assert rc == 1 and errors[0]["message"] in err


def test_an_instanced_character_is_read_as_a_source(instanced, capsys):
    rc, out, err = run(["transfer", instanced, instanced.parent / "villain.usda", "--smile", "knowing",
                        "--src-rig", "/World/Hero", "--dry-run", "--json"], capsys)
    assert rc == 0, err
    assert json.loads(out)["source_rig"] == HERO_RIG


@pytest.mark.gl
def test_inspect_draws_one_character_of_a_shot_and_of_an_instanced_shot(shot, tmp_path, capsys):
    from test_inspect import gl_problem

    if problem := gl_problem():
        pytest.skip(problem)
    inst = write_shot(tmp_path, "inst.usda", instanceable=True)
    for stage, flags in ((shot, ["--rig", "/World/Hero", "--compare", inst, "--compare-rig", HERO_RIG]),
                         (inst, ["--rig", HERO_RIG])):
        out = tmp_path / f"{stage.stem}.png"
        rc, text, err = run(["inspect", stage, "--size", "320x180", "-o", out, "--json", *flags], capsys)
        assert rc == 0, err
        doc = json.loads(text)
        assert doc["format"] == "usdsmile.inspect" and doc["written"] == [str(out)] and out.stat().st_size > 0
    rc, _, err = run(["inspect", shot, "--size", "320x180", "-o", tmp_path / "x.png"], capsys)
    assert rc == 1 and "name one with --rig" in err
