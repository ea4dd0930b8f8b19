"""The package layout: pure layers load no pxr, and no module grows past ~400 lines."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "usdsmile"


def _modules(layer: str) -> list[str]:
    return sorted("usdsmile." + p.relative_to(PACKAGE).with_suffix("").as_posix().replace("/", ".")
                  .removesuffix(".__init__") for p in (PACKAGE / layer).rglob("*.py"))


def loaded_after(code: str) -> list[str]:
    """Top-level package names in sys.modules after running ``code`` in a fresh interpreter."""
    script = code + "\nimport sys, json\nprint(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("PXR_PLUGINPATH_NAME", None)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, cwd="/")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_importing_core_params_loads_no_pxr():
    loaded = loaded_after("import usdsmile.core.params")
    assert "usdsmile" in loaded  # the import did happen
    assert "pxr" not in loaded


@pytest.mark.parametrize("layer", ["core", "mesh", "robot"])
def test_every_module_of_the_pure_layers_loads_no_pxr_and_nothing_heavy(layer):
    modules = _modules(layer)
    assert len(modules) > 5
    loaded = loaded_after("\n".join(f"import {m}" for m in modules))
    assert not {"pxr", "pyvista", "vtk", "vtkmodules", "OpenImageIO"} & set(loaded)


def test_importing_the_usd_layer_registers_the_schema_before_any_stage_is_opened():
    loaded = loaded_after("import usdsmile.usd\nfrom pxr import Usd\n"
                          "assert Usd.SchemaRegistry.GetTypeFromSchemaTypeName('SmileRig')")
    assert "pxr" in loaded


def test_no_module_is_over_420_lines():
    sizes = {p.relative_to(ROOT).as_posix(): len(p.read_text().splitlines()) for p in PACKAGE.rglob("*.py")}
    assert len(sizes) > 40
    assert {p: n for p, n in sizes.items() if n > 420} == {}
