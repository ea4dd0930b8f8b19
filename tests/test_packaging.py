"""Packaging: `pip install usdsmile` is the light core (no VTK); pictures are the `inspect` extra."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import usdsmile

ROOT = Path(__file__).resolve().parents[1]
HEAVY = {"vtk", "pyvista", "openimageio"}


@pytest.fixture(scope="module")
def core_install(tmp_path_factory) -> dict:
    """pip's report of what `pip install .` (no extras) would install: metadata built by the
    real build backend and resolved against the index, nothing installed."""
    report = tmp_path_factory.mktemp("pip") / "report.json"
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--dry-run", "--ignore-installed",
                           "--quiet", "--report", str(report), str(ROOT)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return {i["metadata"]["name"].lower(): i["metadata"] for i in json.loads(report.read_text())["install"]}


def test_installing_the_core_pulls_usd_core_numpy_scipy_and_no_vtk(core_install):
    # fast-simplification: the large-mesh solver's decimation (a small C++ extension on numpy);
    # PyYAML: batch JOBS files
    names = {name.replace("_", "-") for name in core_install}
    assert names == {"usdsmile", "usd-core", "numpy", "scipy", "fast-simplification", "pyyaml"}
    assert not HEAVY & set(core_install)


def test_the_inspect_extra_holds_pyvista_and_openimageio_and_the_version_has_one_source(core_install):
    meta = core_install["usdsmile"]
    reqs = meta["requires_dist"]
    core = sorted(r.split(">")[0].split("=")[0].strip().lower() for r in reqs if "extra ==" not in r)
    inspect = sorted(r.split(">")[0].strip().lower() for r in reqs if 'extra == "inspect"' in r)
    assert core == ["fast-simplification", "numpy", "pyyaml", "scipy", "usd-core"]
    assert inspect == ["openimageio", "pyvista"]
    export = sorted(r.split(">")[0].strip().lower() for r in reqs if 'extra == "export"' in r)
    assert export == ["pygltflib"]  # usdsmile export / inspect --html
    assert meta["version"] == usdsmile.__version__
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert 'dynamic = ["version"]' in pyproject and "\nversion =" not in pyproject.split("[tool.")[0]


def test_the_declared_usd_core_minimum_is_the_one_ci_installs():
    import re
    from importlib.metadata import version

    pyproject = (ROOT / "pyproject.toml").read_text()
    declared = re.search(r'"usd-core>=([0-9.]+)"', pyproject).group(1)
    pinned = re.search(r"^usd-core==([0-9.]+)$", (ROOT / "constraints.txt").read_text(), re.M).group(1)
    assert pinned == declared
    assert "-c constraints.txt" in (ROOT / "scripts" / "bootstrap.sh").read_text()
    installed = tuple(int(x) for x in re.findall(r"\d+", version("usd-core"))[:2])
    assert installed >= tuple(int(x) for x in declared.split(".")[:2])
    # what the validators need is there at the minimum
    from pxr import UsdValidation

    assert hasattr(UsdValidation.ValidationRegistry(), "RegisterPluginStageValidator")


@pytest.mark.parametrize("blocked", ["pyvista", "OpenImageIO"])
def test_inspect_without_the_extra_fails_in_one_line_naming_it(tmp_path, blocked):
    out = tmp_path / "face.png"
    code = (f"import sys; sys.modules[{blocked!r}] = None\n"  # as if not installed
            "from usdsmile.cli import main\n"
            f"sys.exit(main(['inspect', {str(ROOT / 'samples' / 'hero.usda')!r}, '-o', {str(out)!r}]))")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert blocked in lines[0] and "pip install 'usdsmile[inspect]'" in lines[0]
    assert not out.exists()


def test_sample_building_code_is_not_in_the_installed_package():
    assert not (ROOT / "usdsmile" / "samplefaces.py").exists()
    assert (ROOT / "samples" / "samplefaces.py").is_file()
    assert "reshape_face" not in "".join(p.read_text() for p in (ROOT / "usdsmile").rglob("*.py"))
