"""The usdSmile codeless schema: generated files, registration, fresh-process round trips."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import usdsmile.usd
from usdsmile.usd import schemagen


def test_generated_schema_files_match_a_fresh_usdgenschema_run():
    pytest.importorskip("jinja2", reason="usdGenSchema needs jinja2 (pip install .[test])")
    assert schemagen.check(usdsmile.usd.plugin.schema_path()) == []


def test_plug_info_has_no_unresolved_placeholders():
    text = (usdsmile.usd.plugin.schema_path() / "plugInfo.json").read_text()
    assert "@PLUG_INFO" not in text
    info = json.loads("\n".join(l for l in text.splitlines() if not l.lstrip().startswith("#")))
    assert [p["Name"] for p in info["Plugins"]] == ["usdSmile"]


def test_importing_usdsmile_usd_registers_the_plugin_once_with_its_types():
    from pxr import Plug, Usd

    plugins = [p for p in Plug.Registry().GetAllPlugins() if p.name == "usdSmile"]
    assert len(plugins) == 1
    for name in ("SmileRig", "SmileKeyPoint", "SmileSetAPI"):
        assert Usd.SchemaRegistry.GetTypeFromSchemaTypeName(name), name
    assert Usd.SchemaRegistry().FindConcretePrimDefinition("SmileRig") is not None
    usdsmile.usd.plugin.register_schema_plugin()  # again: still one
    assert len([p for p in Plug.Registry().GetAllPlugins() if p.name == "usdSmile"]) == 1


def test_schema_path_cli_prints_the_plugin_folder(capsys):
    from usdsmile.cli import main

    assert main(["schema-path"]) == 0
    schema, validators = capsys.readouterr().out.strip().split(os.pathsep)
    assert os.path.isfile(os.path.join(schema, "plugInfo.json"))
    assert os.path.isfile(os.path.join(schema, "generatedSchema.usda"))
    assert os.path.isfile(os.path.join(validators, "plugInfo.json"))
    assert main(["schema-path", "--schema-only"]) == 0
    assert capsys.readouterr().out.strip() == schema


def test_the_readme_line_alone_gives_a_fresh_process_the_types_and_the_validators(hero):
    # exactly what the README's DCC line exports: the output of `usdsmile schema-path`
    from conftest import run_cli

    plugin_path = run_cli("schema-path").stdout.strip()
    code = textwrap.dedent("""
        import sys
        from pxr import Usd, UsdValidation
        assert 'usdsmile' not in sys.modules
        assert Usd.SchemaRegistry.GetTypeFromSchemaTypeName('SmileRig')
        names = [m.name for m in UsdValidation.ValidationRegistry().GetAllValidatorMetadata()
                 if 'usdsmile' in m.GetKeywords()]
        print(len(names))
    """)
    env = dict(os.environ, PXR_PLUGINPATH_NAME=plugin_path, PYTHONPATH=str(Path(plugin_path.split(os.pathsep)[0]).parent))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd="/")
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout) >= 20  # every rule but `readable` is a validator


FRESH = textwrap.dedent("""
    import sys
    from pxr import Usd, Sdf
    assert 'usdsmile' not in sys.modules
    stage = Usd.Stage.Open(sys.argv[1])
    rig = stage.GetPrimAtPath('/Hero/SmileRig')
    rigType = Usd.SchemaRegistry.GetTypeFromSchemaTypeName('SmileRig_1')
    kpType = Usd.SchemaRegistry.GetTypeFromSchemaTypeName('SmileKeyPoint_1')
    assert rigType, 'SmileRig_1 unknown'
    assert rig.IsA(rigType) and rig.IsInFamily('SmileRig')
    assert stage.GetPrimAtPath('/Hero/SmileRig/LA').IsA(kpType)
    assert rig.HasAPI('SmileSetAPI_1', 'knowing')
    assert not rig.HasAPI('SmileSetAPI_1', 'warm')
    # fallbacks come from the schema, not from the file
    assert rig.GetAttribute('smileSet:knowing:rotationOrder').Get() == 'XYZ'
    assert rig.GetAttribute('smileSet:knowing:unitsVersion').Get() == 1
    new = Usd.Stage.CreateInMemory()
    p = new.DefinePrim('/R', 'SmileRig_1')
    assert p.GetAttribute('profile').Get() == 'paper'
    assert p.GetAttribute('bindingProfile').Get() == ''
    assert not p.GetAttribute('topology')
    k = new.DefinePrim('/R/LA', 'SmileKeyPoint_1')
    assert k.GetAttribute('binding').Get() == 'none'
    assert k.GetAttribute('faceIndex').Get() == -1
    neutral = k.GetAttribute('neutralPosition')
    assert neutral.Get() is None, 'neutralPosition has no fallback'
    assert neutral.GetVariability() == Sdf.VariabilityUniform
    p.ApplyAPI('SmileSetAPI_1', 'warm')
    assert p.GetAttribute('smileSet:warm:mode').Get() == 'fapu'
    assert p.GetAttribute('smileSet:warm:unitsVersion').Get() is None, 'unitsVersion has no fallback'
    # version 0 (the layout before versioning) stays defined, with its own fallbacks
    old = new.DefinePrim('/Old', 'SmileRig')
    assert old.GetAttribute('topology').Get() == '' and not old.GetAttribute('bindingProfile')
    assert new.DefinePrim('/Old/LA', 'SmileKeyPoint').GetAttribute('neutralPosition').Get() == (0, 0, 0)
    info = Usd.SchemaRegistry.FindSchemaInfo('SmileRig_1')
    assert (info.family, info.version) == ('SmileRig', 1)
    assert 'usdsmile' not in sys.modules
    print('ok')
""")


def test_a_fresh_process_without_usdsmile_sees_the_types_through_pxr_pluginpath(hero):
    env = dict(os.environ, PXR_PLUGINPATH_NAME=str(usdsmile.usd.plugin.schema_path()))
    env.pop("PYTHONPATH", None)
    proc = subprocess.run([sys.executable, "-c", FRESH, str(hero)], capture_output=True, text=True, env=env,
                          cwd="/")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


def test_without_the_plugin_path_a_fresh_process_does_not_know_the_types(hero):
    env = {k: v for k, v in os.environ.items() if k not in ("PXR_PLUGINPATH_NAME", "PYTHONPATH")}
    code = "from pxr import Usd; print(bool(Usd.SchemaRegistry.GetTypeFromSchemaTypeName('SmileRig')))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd="/")
    assert proc.stdout.strip() == "False"


def test_save_and_reopen_in_a_fresh_process_round_trips_the_rig(tmp_path):
    from pxr import Usd, UsdGeom

    from usdsmile.usd import rigwrite, usdio

    stage = usdio.open_stage(usdsmile.usd.plugin.schema_path().parent / "samples" / "hero.usda")
    rig = usdio.read_rig(stage)
    out = tmp_path / "copy.usdc"
    new = Usd.Stage.CreateNew(str(out))
    UsdGeom.Mesh.Define(new, rig.mesh)
    for kp in rig.keypoints.values():  # the pupils' eyes: a rig whose eye targets are missing is refused
        if kp.binding.eye:
            UsdGeom.Xform.Define(new, kp.binding.eye)
    rigwrite.define_rig(new, rig, rig.path)
    new.Save()
    code = textwrap.dedent(f"""
        import json, numpy as np, usdsmile
        from usdsmile.usd import usdio
        r = usdio.read_rig(usdio.open_stage({str(out)!r}))
        print(json.dumps(dict(n=len(r.keypoints), smiles=sorted(r.smiles), lh=r.keypoints['LH'].binding.kind,
              eye=r.keypoints['LH'].binding.eye, method=r.smiles['knowing'].provenance.method,
              frame=r.frame.tolist(), params=r.smiles['knowing'].parameters.tolist())))
    """)
    env = dict(os.environ, PYTHONPATH=str(usdsmile.usd.plugin.schema_path().parent))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert got["n"] == 21
    assert got["smiles"] == ["knowing", "paper_table4"]
    assert (got["lh"], got["eye"]) == ("eye", "/Hero/LeftEye")
    assert got["method"] == "authored"
    assert got["frame"] == rig.frame.tolist()
    assert got["params"] == rig.smiles["knowing"].parameters.tolist()


def test_after_the_schema_registry_was_built_the_pure_layers_import_and_the_usd_layer_says_what_to_do():
    """Inside a DCC whose schema registry is already built: the maths still imports; the usd
    layer refuses with a message that names the fix."""
    code = ("from pxr import Usd\n"
            "Usd.Stage.CreateInMemory().DefinePrim('/x', 'Xform')\n"
            "import usdsmile, usdsmile.core.params, usdsmile.mesh.deform\n"
            "print('pure ok', flush=True)\n"
            "import usdsmile.usd\n")
    env = dict(os.environ, PYTHONPATH=str(usdsmile.usd.plugin.schema_path().parent))
    env.pop("PXR_PLUGINPATH_NAME", None)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd="/")
    assert proc.stdout.strip() == "pure ok"
    assert proc.returncode != 0
    assert "Import usdsmile.usd before opening any stage" in proc.stderr
    assert "PXR_PLUGINPATH_NAME" in proc.stderr


def test_the_generated_schema_keeps_each_docs_essential_sentence():
    """usdGenSchema keeps only a doc's first sentence (userDocBrief, what usdview shows): each one of
    the current versions must say what matters on its own."""
    from pxr import Sdf

    from usdsmile.usd.tokens import CURRENT, identifier

    layer = Sdf.Layer.FindOrOpen(str(usdsmile.usd.plugin.schema_path() / "generatedSchema.usda"))
    brief = lambda spec: spec.customData.get("userDocBrief", "")  # noqa: E731
    for family in CURRENT:
        cls = layer.GetPrimAtPath(f"/{identifier(family)}")
        assert cls, family
        assert len(brief(cls)) > 80, (family, brief(cls))
        for prop in cls.properties:
            text = brief(prop)
            assert len(text) > 30 and "see the prim" not in text, (family, prop.name, text)
    kp = layer.GetPrimAtPath("/SmileKeyPoint_1")
    for kind in ("'vertex'", "'barycentric'", "'weights'", "'eye'", "'none'"):
        assert kind in brief(kp) and kind in brief(kp.properties["binding"]), kind
    assert "no fallback" in brief(kp.properties["neutralPosition"])
    rig = layer.GetPrimAtPath("/SmileRig_1")
    assert "'paper'" in brief(rig.properties["profile"]) and "'custom'" in brief(rig.properties["profile"])
    assert "binding profile" in brief(rig.properties["bindingProfile"])
    assert "unit definitions" in brief(layer.GetPrimAtPath("/SmileSetAPI_1").properties["smileSet:__INSTANCE_NAME__:unitsVersion"])
