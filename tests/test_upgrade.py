"""Schema versions and ``usdsmile upgrade`` on assets written by the version-0 schema.

``tests/data/v0/`` holds assets exactly as usdsmile wrote them before the schema was versioned
(the valid fixtures of commit cd795aa, frozen): SmileRig, SmileKeyPoint with a varying
``neutralPosition``, SmileSetAPI without ``unitsVersion``, ``topology``.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from conftest import digest
from usdsmile import upgrade as upgrading
from usdsmile.cli import main
from usdsmile.usd import usdio
from usdsmile.validate import runner as validation

V0 = Path(__file__).resolve().parent / "data" / "v0"
V0_FILES = sorted(V0.glob("*.usda"))


def copy(name: str, folder: Path) -> Path:
    dst = folder / name
    shutil.copy(V0 / name, dst)
    return dst


def model(path) -> dict:
    return upgrading._model(usdio.read_rig(usdio.open_stage(path)))


@pytest.mark.parametrize("path", V0_FILES, ids=lambda p: p.name)
def test_the_frozen_fixtures_are_version_0(path):
    text = path.read_text()
    assert 'def SmileRig "SmileRig"' in text and 'def SmileKeyPoint "LA"' in text
    assert '"SmileSetAPI:knowing"' in text and "uniform string topology" in text
    assert "unitsVersion" not in text and "_1" not in text.split("def SmileRig", 1)[1][:40]
    assert "\n            point3d neutralPosition" in text  # varying, as version 0 declared it


@pytest.mark.parametrize("path", V0_FILES, ids=lambda p: p.name)
def test_a_v0_asset_reads_validates_with_one_warning_and_upgrades_to_the_same_numbers(path, tmp_path):
    asset = copy(path.name, tmp_path)
    before = model(asset)
    assert before["binding_profile"] == "mediapipe468"  # version 0's topology, read as the binding profile
    assert all(s[7] == 1 for s in before["sets"].values())  # version-0 sets: unit definitions 1
    findings = validation.validate_file(os.fspath(asset)).findings
    assert [(f.rule, f.severity) for f in findings] == [("schema-version", "warning")]
    assert "usdsmile upgrade" in findings[0].hint

    result = upgrading.upgrade(asset)
    assert result.written == str(asset) and len(result.changes) == 2 + len(before["sets"])
    assert upgrading.same(model(asset), before)
    assert validation.validate_file(os.fspath(asset)).findings == []
    text = asset.read_text()
    assert 'def SmileRig_1 "SmileRig"' in text and '"SmileSetAPI_1:knowing"' in text
    assert "uniform string bindingProfile" in text and "topology" not in text
    assert "uniform int smileSet:knowing:unitsVersion = 1" in text
    assert text.count("uniform point3d neutralPosition") == 21 and "\n            point3d neutralPosition" not in text


def test_upgrading_twice_is_a_no_op(tmp_path, capsys):
    asset = copy("hero.usda", tmp_path)
    assert main(["upgrade", str(asset)]) == 0
    first, mtime = digest(asset), os.stat(asset).st_mtime_ns
    capsys.readouterr()
    assert main(["upgrade", str(asset), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["format"], summary["version"]) == ("usdsmile.upgrade", 1)
    assert summary["changes"] == [] and summary["written"] is None
    assert summary["current"]["SmileRig"] == "SmileRig_1"
    assert digest(asset) == first and os.stat(asset).st_mtime_ns == mtime
    assert upgrading.upgrade(asset).changes == []


def test_nothing_is_lost_custom_attributes_metadata_and_other_prims_survive(tmp_path):
    from pxr import Sdf

    asset = copy("hero.usda", tmp_path)
    layer = Sdf.Layer.FindOrOpen(os.fspath(asset))
    rig = layer.GetPrimAtPath("/Face/SmileRig")
    rig.properties["topology"].SetInfo("documentation", "bound by the pipeline's MediaPipe step")
    rig.SetInfo("documentation", "the hero's rig")
    note = Sdf.AttributeSpec(rig, "studio:note", Sdf.ValueTypeNames.String)
    note.default = "approved 2026-12-01"
    la = layer.GetPrimAtPath("/Face/SmileRig/LA")
    la.customData = {"reviewed": True}
    la.properties["neutralPosition"].customData = {"source": "scan"}
    layer.Save()
    expected = {(str(p.path), n) for p in _prims(layer) for n in p.properties.keys()}
    assert upgrading.upgrade(asset).changes

    after = Sdf.Layer.FindOrOpen(os.fspath(asset))
    after.Reload()
    got = {(str(p.path), n) for p in _prims(after) for n in p.properties.keys()}
    renamed = {(p, "bindingProfile" if n == "topology" else n) for p, n in expected}
    units = {("/Face/SmileRig", "smileSet:knowing:unitsVersion")}
    assert got == renamed | units
    rig = after.GetPrimAtPath("/Face/SmileRig")
    assert rig.properties["bindingProfile"].GetInfo("documentation") == "bound by the pipeline's MediaPipe step"
    assert rig.properties["bindingProfile"].default == "mediapipe468"
    assert rig.GetInfo("documentation") == "the hero's rig"
    assert rig.properties["studio:note"].default == "approved 2026-12-01"
    la = after.GetPrimAtPath("/Face/SmileRig/LA")
    assert la.customData["reviewed"] is True
    assert la.properties["neutralPosition"].customData["source"] == "scan"
    assert la.properties["neutralPosition"].variability == Sdf.VariabilityUniform
    original = Sdf.Layer.FindOrOpen(os.fspath(V0 / "hero.usda"))
    for prim in _prims(original):  # every value of every other property is unchanged
        for name, spec in prim.properties.items():
            new = after.GetPrimAtPath(prim.path).properties["bindingProfile" if name == "topology" else name]
            if hasattr(spec, "default"):
                assert upgrading.same(spec.default, new.default), (prim.path, name)


def _prims(layer):
    out = []
    layer.Traverse(layer.pseudoRoot.path, lambda p: out.append(layer.GetPrimAtPath(p)) if p.IsPrimPath() else None)
    return out


def test_upgrade_into_a_new_layer_leaves_the_asset_untouched(tmp_path, capsys):
    asset = copy("placed_zup_metres.usda", tmp_path)
    before, digest_before = model(asset), digest(asset)
    out = tmp_path / "up.usda"
    assert main(["upgrade", str(asset), "-o", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    assert digest(asset) == digest_before
    assert upgrading.same(model(out), before)
    assert validation.validate_file(os.fspath(out)).findings == []
    stage = usdio.open_stage(out)
    assert stage.GetPrimAtPath("/Face/SmileRig").GetTypeName() == "SmileRig_1"
    applied = sorted(str(s) for s in stage.GetPrimAtPath("/Face/SmileRig").GetAppliedSchemas())
    assert applied == [f"SmileSetAPI_1:{n}" for n in sorted(before["sets"])] and len(applied) == 2
    assert upgrading.upgrade(out).changes == []


def test_dry_run_prints_the_diff_and_writes_nothing(tmp_path, capsys):
    asset = copy("hero.usda", tmp_path)
    before = digest(asset)
    assert main(["upgrade", str(asset), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert '+    def SmileRig_1 "SmileRig" (' in out and "would write" in out
    assert digest(asset) == before


def _transfer_and_bake(src: Path, dst: Path, folder: Path) -> dict:
    out = folder / "moved.usda"
    assert main(["transfer", str(src), str(dst), "--smile", "knowing", "-o", str(out)]) == 0
    stage = usdio.open_stage(out)
    rig = usdio.read_rig(stage)
    shape = stage.GetPrimAtPath(f"{rig.mesh}/Smile_knowing")
    offsets = np.asarray(shape.GetAttribute("offsets").Get())
    baked = folder / "baked.usda"
    assert main(["bake", str(src), "--smile", "knowing", "--as", "points", "--frames", "1:5", "-o", str(baked)]) == 0
    bstage = usdio.open_stage(baked)
    mesh = usdio.read_rig(bstage).mesh
    attr = bstage.GetPrimAtPath(mesh).GetAttribute("points")
    samples = [np.asarray(attr.Get(t)) for t in attr.GetTimeSamples()]
    return {"set": upgrading._model(rig)["sets"]["knowing"][:7], "offsets": offsets, "baked": samples}


def test_every_command_reads_a_v0_asset_and_its_upgrade_with_identical_numbers(tmp_path):
    old, new = tmp_path / "old", tmp_path / "new"
    old.mkdir(), new.mkdir()
    for folder in (old, new):
        for name in ("hero.usda", "placed_zup_metres.usda"):
            copy(name, folder)
    for name in ("hero.usda", "placed_zup_metres.usda"):
        assert upgrading.upgrade(new / name).changes
    a = _transfer_and_bake(old / "hero.usda", old / "placed_zup_metres.usda", old)
    b = _transfer_and_bake(new / "hero.usda", new / "placed_zup_metres.usda", new)
    assert len(a["baked"]) == 5 and a["offsets"].size
    assert upgrading.same(a, b)
    # a command that writes into a version-0 rig writes a version-0 set (no mixed versions)
    stage = usdio.open_stage(old / "moved.usda")
    applied = [str(s) for s in stage.GetPrimAtPath("/Face/SmileRig").GetAppliedSchemas()]
    assert "SmileSetAPI:knowing" in applied and all(s.startswith("SmileSetAPI:") for s in applied)
    assert stage.GetPrimAtPath("/Face/SmileRig").GetTypeName() == "SmileRig"


def _future(tmp_path, old: str, new: str) -> Path:
    asset = tmp_path / "future.usda"
    shutil.copy(V0.parent / "valid" / "hero.usda", asset)
    text = asset.read_text()
    assert old in text
    asset.write_text(text.replace(old, new, 1))
    return asset


@pytest.mark.parametrize("old, new, where", [
    ('def SmileRig_1 "SmileRig"', 'def SmileRig_2 "SmileRig"', "</Face/SmileRig>.typeName: SmileRig_2 is version 2"),
    ('def SmileKeyPoint_1 "LA"', 'def SmileKeyPoint_3 "LA"', "</Face/SmileRig/LA>.typeName: SmileKeyPoint_3 is version 3"),
    ('"SmileSetAPI_1:knowing"', '"SmileSetAPI_2:knowing"', "</Face/SmileRig>.apiSchemas: SmileSetAPI_2 is version 2"),
])
def test_an_unknown_future_version_is_refused_by_every_command(tmp_path, capsys, old, new, where):
    asset = _future(tmp_path, old, new)
    before = digest(asset)
    for argv in (["upgrade", str(asset)], ["bake", str(asset), "--smile", "knowing", "-o", str(tmp_path / "b.usda")],
                 ["transfer", str(asset), str(tmp_path / "t.usda"), "--smile", "knowing"]):
        if argv[0] == "transfer":
            shutil.copy(V0.parent / "valid" / "placed_zup_metres.usda", tmp_path / "t.usda")
        assert main(argv) == 1, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and where in err, err
        if argv[0] != "bake":  # bake reads FACE through its new layer, whose naming is the -o sweep's
            assert f"{asset}:{where}" in err, err
        assert "newer than this usdsmile reads (versions 0 to 1)" in err and "install a newer usdsmile" in err
    assert digest(asset) == before
    result = validation.validate_file(os.fspath(asset))
    assert "schema-version" in {f.rule for f in result.findings if f.severity == "error"}
    assert main(["validate", str(asset)]) == 1


def test_a_version_1_set_must_record_known_unit_definitions(tmp_path, capsys):
    asset = _future(tmp_path, "uniform int smileSet:knowing:unitsVersion = 1",
                    "uniform int smileSet:knowing:unitsVersion = 7")
    with pytest.raises(Exception, match="unit definitions version 7 is unknown to this usdsmile"):
        usdio.read_rig(usdio.open_stage(asset))
    asset.write_text(asset.read_text().replace("uniform int smileSet:knowing:unitsVersion = 7\n", ""))
    assert main(["bake", str(asset), "--smile", "knowing", "-o", str(tmp_path / "b.usda")]) == 1
    err = capsys.readouterr().err
    assert ".smileSet:knowing:unitsVersion: smile set knowing records no unitsVersion" in err


def test_an_animated_v0_neutral_position_is_refused_and_nothing_written(tmp_path, capsys):
    asset = copy("hero.usda", tmp_path)
    text = asset.read_text()
    start = text.index('def SmileKeyPoint "LA"')
    line_start = text.index("point3d neutralPosition = ", start)
    line_end = text.index("\n", line_start)
    text = text[:line_end] + "\n            point3d neutralPosition.timeSamples = {1: (1, 2, 3)}" + text[line_end:]
    asset.write_text(text)
    before = digest(asset)
    assert main(["upgrade", str(asset)]) == 1
    err = capsys.readouterr().err
    assert "</Face/SmileRig/LA>.neutralPosition: is animated (time samples)" in err
    assert digest(asset) == before
