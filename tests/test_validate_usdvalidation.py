"""The same rules through OpenUSD's validation framework (pxr.UsdValidation, keyword usdsmile)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import usdsmile.usd  # noqa: F401  (registers the schema and the validators)
from usdsmile.usd import validators as usdvalidators
from usdsmile.validate import runner as validation

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
EXPECTED = json.loads((DATA / "invalid" / "EXPECTED.json").read_text())["files"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def framework_rules(path: Path) -> set[str]:
    from pxr import Usd, UsdValidation

    stage = Usd.Stage.Open(os.fspath(path))
    errors = UsdValidation.ValidationContext(keywords=["usdsmile"]).Validate(stage)
    prefix = usdvalidators.PLUGIN_NAME + ":"
    return {e.GetValidator().GetMetadata().name[len(prefix):] for e in errors}


def test_the_committed_plug_info_declares_every_rule_but_readable():
    text = (usdvalidators.plugin_path() / "plugInfo.json").read_text()
    assert json.loads(text) == usdvalidators.plug_info()
    declared = json.loads(text)["Plugins"][0]["Info"]["Validators"]
    assert declared["keywords"] == ["usdsmile"]
    assert set(declared) - {"keywords"} == {r.name for r in validation.RULES} - {"readable"}


def test_importing_usdsmile_declares_the_validators_from_the_plugin():
    from pxr import UsdValidation

    names = {m.name for m in UsdValidation.ValidationRegistry().GetValidatorMetadataForKeyword("usdsmile")}
    assert names == {usdvalidators.validator_name(r) for r in usdvalidators.FRAMEWORK_RULES}
    assert set(usdvalidators.REGISTERED.values()) <= {"plugin", "present"}


readable_fixtures = sorted(n for n, e in EXPECTED.items() if e["rules"] != ["readable"])


@pytest.mark.parametrize("name", readable_fixtures)
def test_the_framework_finds_what_the_command_finds(name):
    assert framework_rules(DATA / "invalid" / name) == set(EXPECTED[name]["rules"])


def test_the_framework_reports_nothing_on_valid_assets():
    for path in sorted((DATA / "valid").glob("*.usda")):
        assert framework_rules(path) == set(), path.name


def test_framework_errors_carry_severity_site_and_rule_name():
    from pxr import Usd, UsdValidation

    stage = Usd.Stage.Open(os.fspath(DATA / "invalid" / "resculpted_mesh.usda"))
    (error,) = UsdValidation.ValidationContext(keywords=["usdsmile"]).Validate(stage)
    assert error.GetType() == UsdValidation.ValidationErrorType.Error
    assert "(fails 'binding-drift')" in error.GetMessage()
    (site,) = error.GetSites()
    assert site.IsProperty() and str(site.GetProperty().GetPath()) == "/Face/SmileRig/LI.neutralPosition"
    stage = Usd.Stage.Open(os.fspath(DATA / "invalid" / "custom_smile_type.usda"))
    (warning,) = UsdValidation.ValidationContext(keywords=["usdsmile"]).Validate(stage)
    assert warning.GetType() == UsdValidation.ValidationErrorType.Warn


def _python(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={**ENV, **env})


def test_a_plain_usd_process_with_only_the_plugin_path_runs_the_validators_like_usdchecker():
    # what usdchecker --useNewValidationFramework does: every validator of every plugin, no usdsmile import
    expected = len(usdvalidators.FRAMEWORK_RULES)
    code = f"""
import sys
from pxr import Usd, UsdValidation
reg = UsdValidation.ValidationRegistry()
meta = [m for m in reg.GetAllValidatorMetadata() if "usdsmile" in m.GetKeywords()]
assert len(meta) == {expected}, len(meta)
assert "usdsmile" not in sys.modules
stage = Usd.Stage.Open({os.fspath(DATA / 'invalid' / 'resculpted_mesh.usda')!r})
validators = reg.GetOrLoadValidatorsByName([m.name for m in meta])  # what UsdValidationContext(metadata) does
assert "usdsmile.usd.validators" in sys.modules  # Plug imported the python plugin on demand
errors = UsdValidation.ValidationContext(validators).Validate(stage)
print(sorted(e.GetIdentifier() for e in errors))
"""
    plugin_path = os.pathsep.join([os.fspath(ROOT / "schema"), os.fspath(usdvalidators.plugin_path())])
    proc = _python(code, PXR_PLUGINPATH_NAME=plugin_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "['usdsmile.usd.validators:binding-drift.Error']"


def test_when_the_registry_was_built_first_the_validators_register_programmatically():
    code = f"""
from pxr import Usd, UsdValidation
UsdValidation.ValidationRegistry().GetAllValidatorMetadata()  # built before usdsmile is imported
import usdsmile.usd.validators as u
assert set(u.REGISTERED.values()) == {{"programmatic"}}, u.REGISTERED
stage = Usd.Stage.Open({os.fspath(DATA / 'invalid' / 'no_default_prim.usda')!r})
print([e.GetIdentifier() for e in UsdValidation.ValidationContext(keywords=["usdsmile"]).Validate(stage)])
"""
    proc = _python(code)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "['usdsmile.usd.validators:default-prim.Error']"
