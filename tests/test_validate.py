"""usdsmile validate: rules on the seeded fixtures, report formats, exit codes, bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import usdsmile.usd  # noqa: F401  (registers the schema)
from usdsmile.core import params
from usdsmile.validate import report
from usdsmile.validate import runner as validation
from usdsmile.validate.rules import file, geometry

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
VALID = DATA / "valid"
INVALID = DATA / "invalid"
EXPECTED = json.loads((INVALID / "EXPECTED.json").read_text())["files"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def run_cli(*argv: str) -> int:
    """The validate command in-process, through the real entry point (``usdsmile validate ...``)."""
    from usdsmile.cli import main

    return main(["validate", *argv])


def rules_found(path: Path) -> set[str]:
    return {f.rule for f in validation.validate_file(os.fspath(path)).findings}


# ------------------------------------------------------------------ fixtures


def test_the_manifest_lists_every_invalid_fixture_and_nothing_else():
    on_disk = {p.name for p in INVALID.glob("*.usda")}
    assert on_disk == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_seeded_defect_is_found_by_its_rule_and_no_other(name):
    assert rules_found(INVALID / name) == set(EXPECTED[name]["rules"])


@pytest.mark.parametrize("path", sorted(VALID.glob("*.usda")), ids=lambda p: p.name)
def test_a_valid_asset_gets_no_finding_at_all(path):
    assert validation.validate_file(os.fspath(path)).findings == []


def test_every_rule_but_schema_registered_has_a_seeded_fixture():
    seeded = {r for e in EXPECTED.values() for r in e["rules"]}
    untested = {r.name for r in validation.RULES} - seeded
    assert untested == {"schema-registered"}  # an environment fault: see the next test


def test_when_the_schema_types_are_unknown_then_schema_registered_fails(monkeypatch):
    from usdsmile.usd.plugin import SCHEMA_TYPES

    monkeypatch.setattr(file, "_type_known", lambda name: name not in SCHEMA_TYPES)
    res = validation.validate_file(os.fspath(VALID / "hero.usda"), [file.SchemaRegistered])
    assert [f.rule for f in res.findings] == ["schema-registered"]
    assert "PXR_PLUGINPATH_NAME" in res.findings[0].hint


def test_the_fixture_generator_reproduces_the_committed_fixtures(tmp_path):
    sys.path.insert(0, str(DATA))
    try:
        import make_fixtures
    finally:
        sys.path.remove(str(DATA))
    make_fixtures.main(["--out", str(tmp_path), "--obj", str(tmp_path / "no.obj")])  # mesh from hero.usda
    for sub in ("valid", "invalid"):
        for p in (DATA / sub).iterdir():
            if p.suffix in (".usda", ".json"):
                assert (tmp_path / sub / p.name).read_text() == p.read_text(), p.name


def test_stored_smiling_positions_use_the_same_maths_as_params_apply():
    asset, _ = validation.open_asset(os.fspath(VALID / "placed_zup_metres.usda"))
    rig = asset.rigs[0]
    for s in rig.sets:
        want = params.apply(list(rig.labels), rig.neutral, s.parameters, mode=s.mode,
                            paper_fallbacks=s.paper_fallbacks)
        np.testing.assert_allclose(rig.expected_smiling(s), want, rtol=0, atol=1e-12)
    assert {s.mode for s in rig.sets} == {"fapu", "paper"}


# ------------------------------------------------------------------ rules


def test_rule_names_are_the_documented_stable_ids():
    assert [r.name for r in validation.RULES] == [
        "readable", "composition", "schema-registered", "known-types", "schema-version", "rig-present", "keypoints-complete",
        "origin-present", "keypoints-finite", "origin-at-eye-corners", "face-frame", "jaw-pivot", "mirror-symmetry",
        "binding-indices", "binding-drift", "mesh-finite", "smile-type-known", "smile-complete", "smile-finite",
        "paper-denominators", "smile-magnitude", "smile-rotation", "smile-provenance", "smile-consistent",
        "stage-metadata", "default-prim", "bake-consistent", "attachment-valid", "attachment-follows"]
    for r in validation.RULES:
        assert r.severity in validation.SEVERITIES and r.category in validation.CATEGORIES
        assert r.description and "\n" not in r.description
    doc = (ROOT / "docs" / "validate.md").read_text()
    assert all(f"`{r.name}`" in doc for r in validation.RULES)


def test_every_finding_names_its_rule_in_its_text():
    result = validation.validate_paths([os.fspath(INVALID)])
    for f in result.findings:
        assert f"[{f.rule}]" in f.text() and f"(fails '{f.rule}')" in str(f)


def test_rules_select_by_name_category_and_exclusion():
    names = lambda spec: [r.name for r in validation.select_rules(spec)]  # noqa: E731
    assert names(["binding-drift"]) == ["readable", "binding-drift"]
    assert set(names(["stage"])) == {"readable", "stage-metadata", "default-prim", "bake-consistent"}
    assert "mirror-symmetry" not in names(["-mirror-symmetry"]) and len(names(["-mirror-symmetry"])) == len(validation.RULES) - 1
    assert names(["-readable"])[0] == "readable"
    with pytest.raises(ValueError, match="did you mean binding-drift"):
        validation.select_rules(["binding-drfit"])


def test_a_rule_that_crashes_becomes_an_error_finding_not_a_traceback(monkeypatch):
    def boom(self, asset):
        raise ZeroDivisionError("bug")


    monkeypatch.setattr(geometry.MirrorSymmetry, "check", boom)
    res = validation.validate_file(os.fspath(VALID / "hero.usda"))
    assert [(f.rule, f.severity) for f in res.findings] == [("mirror-symmetry", "error")]
    assert "internal error" in res.findings[0].message


# ------------------------------------------------------------------ reports and exit codes


def _from_text(text: str) -> list[tuple]:
    out = []
    for line in text.splitlines()[:-1]:
        severity, rest = line.split(" ", 1)
        rule, rest = rest[1:].split("] ", 1)
        out.append((severity, rule, rest))
    return sorted(out)


def test_json_and_junit_carry_the_same_findings_as_the_text_report(tmp_path, capsys):
    junit = tmp_path / "report.xml"
    assert run_cli(os.fspath(INVALID), os.fspath(VALID), "--junit", os.fspath(junit)) == 1
    text = capsys.readouterr().out
    assert run_cli(os.fspath(INVALID), os.fspath(VALID), "--json") == 1
    doc = json.loads(capsys.readouterr().out)
    assert (doc["format"], doc["version"]) == ("usdsmile.validate", 1)
    from_json = []
    for a in doc["assets"]:
        for f in a["findings"]:
            finding = validation.Finding(f["rule"], f["severity"], a["file"], f["message"], f["prim"],
                                         f["attribute"], f["hint"])
            from_json.append((f["severity"], f["rule"], finding.text().split("] ", 1)[1]))
    assert sorted(from_json) == _from_text(text)
    tree = ET.parse(junit).getroot()
    failed_in_xml = sorted((c.get("classname"), c.get("name")) for c in tree.iter("testcase")
                           if c.find("failure") is not None)
    failed_in_json = sorted({(a["file"], f["rule"]) for a in doc["assets"] for f in a["findings"]
                             if f["severity"] == "error"})
    assert failed_in_xml == failed_in_json
    warned_in_xml = sorted(line for c in tree.iter("testcase") if c.find("system-out") is not None
                           for line in c.find("system-out").text.splitlines())
    assert warned_in_xml == sorted(t for t in text.splitlines() if t.startswith("warning "))
    n_assets = len(doc["assets"])
    assert len(list(tree.iter("testsuite"))) == n_assets
    assert int(tree.get("tests")) == n_assets * len(validation.RULES)
    assert doc["summary"]["assets"] == len(EXPECTED) + 3 and doc["summary"]["exit_code"] == 1
    assert text.splitlines()[-1] == report.summary_line(validation.validate_paths([os.fspath(INVALID),
                                                                                    os.fspath(VALID)]))


def test_when_every_asset_passes_then_exit_code_is_0(capsys):
    assert run_cli(os.fspath(VALID)) == 0
    assert capsys.readouterr().out.startswith("usdsmile validate: PASSED: 3 assets")


def test_when_an_asset_has_only_warnings_then_exit_code_is_0_and_with_strict_1(capsys):
    warn_only = os.fspath(INVALID / "custom_smile_type.usda")
    assert run_cli(warn_only) == 0
    assert run_cli(warn_only, "--strict") == 1
    out = capsys.readouterr().out
    assert "(strict: warnings fail)" in out


def test_when_a_flag_or_rule_is_wrong_or_no_path_is_given_then_exit_code_is_2(tmp_path, capsys):
    assert run_cli(os.fspath(VALID), "--rules", "no-such-rule") == 2
    assert run_cli() == 2
    assert run_cli(os.fspath(VALID), "--junit", os.fspath(tmp_path / "missing" / "r.xml")) == 2
    err = capsys.readouterr().err
    assert "unknown rule 'no-such-rule'" in err and "PATH" in err


def test_list_rules_prints_name_severity_category_description(capsys):
    assert run_cli("--list-rules") == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(validation.RULES)
    assert lines[0].split()[:3] == ["readable", "error", "file"]
    assert run_cli("--list-rules", "--json") == 0
    doc = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in doc["rules"]] == [r.name for r in validation.RULES]


def test_junit_marks_rules_of_an_unreadable_file_as_skipped(tmp_path):
    bad = tmp_path / "bad.usdc"
    bad.write_bytes(b"\x00garbage")
    xml = report.to_junit(validation.validate_paths([os.fspath(bad)]))
    cases = list(ET.fromstring(xml).iter("testcase"))
    assert cases[0].get("name") == "readable" and cases[0].find("failure") is not None
    assert all(c.find("skipped") is not None for c in cases[1:])


# ------------------------------------------------------------------ bad input


def _bad_inputs(tmp_path: Path) -> Path:
    root = tmp_path / "incoming"
    (root / "shots" / "a").mkdir(parents=True)
    rng = np.random.default_rng(7)
    (root / "garbage.usdc").write_bytes(rng.bytes(3000))
    (root / "truncated.usdc").write_bytes(b"PXR-USDC\x00\x07\x00\x00junk")
    good = (VALID / "hero.usda").read_bytes()
    (root / "cut.usda").write_bytes(good[: len(good) // 2])
    (root / "empty.usd").write_bytes(b"")
    (root / "notes.usd").write_text("not usd at all\n")
    (root / "package.usdz").write_bytes(rng.bytes(500))
    (root / "unknown_type.usda").write_text('#usda 1.0\n(\n defaultPrim = "X"\n metersPerUnit = 1\n upAxis = "Y"\n)\n'
                                            'def FooBarUnknown "X" {}\n')
    (root / "shots" / "a" / "loop").symlink_to(root / "shots", target_is_directory=True)
    (root / "dangling.usda").symlink_to(root / "nowhere.usda")
    (root / "self.usda").symlink_to(root / "self.usda")
    crowd = root / "crowd"
    crowd.mkdir()
    for i in range(2500):  # a folder with thousands of files, a few of them USD
        (crowd / (f"f{i:04d}.usda" if i % 500 == 0 else f"f{i:04d}.txt")).write_bytes(b"")
    return root


def test_bad_input_becomes_findings_never_a_crash(tmp_path):
    root = _bad_inputs(tmp_path)
    proc = subprocess.run([sys.executable, "-m", "usdsmile", "validate", os.fspath(root), "--json"],
                          capture_output=True, text=True, env=ENV, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "Error in" not in proc.stderr and "Warning:" not in proc.stderr
    doc = json.loads(proc.stdout)
    by_file = {Path(a["file"]).relative_to(root).as_posix(): {f["rule"] for f in a["findings"]}
               for a in doc["assets"]}
    for name in ("garbage.usdc", "truncated.usdc", "cut.usda", "empty.usd", "notes.usd", "package.usdz",
                 "dangling.usda", "self.usda", "shots/a/loop"):
        assert by_file[name] == {"readable"}, name
    assert "known-types" in by_file["unknown_type.usda"]
    assert sum(1 for f in by_file if f.startswith("crowd/")) == 5


def test_paths_that_name_nothing_are_readable_findings(tmp_path):
    (tmp_path / "empty_folder").mkdir()
    result = validation.validate_paths([os.fspath(tmp_path / "empty_folder"), os.fspath(tmp_path / "nope.usda"),
                                        os.fspath(tmp_path / "*.usdc")])
    assert [a.findings[0].rule for a in result.assets] == ["readable"] * 3
    assert result.exit_code == 1


def test_globs_and_folders_expand_to_each_file_once():
    files, problems = validation.collect([os.fspath(VALID), os.fspath(VALID / "*.usda"),
                                          os.fspath(VALID / "hero.usda")])
    assert not problems and len(files) == 3


# ------------------------------------------------------------------ command line as a process


def test_validate_never_imports_pyvista_vtk_or_openimageio():
    code = ("import sys; from usdsmile.cli import main; "
            f"rc = main(['validate', {os.fspath(INVALID)!r}, {os.fspath(VALID)!r}, '--json']); "
            "bad = [m for m in sys.modules if m.startswith(('pyvista', 'vtk', 'OpenImageIO'))]; "
            "assert not bad, bad; assert rc == 1, rc")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_the_installed_command_exits_0_on_valid_assets_and_keeps_stdout_a_report():
    proc = subprocess.run([sys.executable, "-m", "usdsmile", "validate", os.fspath(VALID)],
                          capture_output=True, text=True, env=ENV, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == ["usdsmile validate: PASSED: 3 assets, 0 failed; 0 errors, 0 warnings"]
    assert proc.stderr == ""


def test_the_shipped_samples_validate_clean_even_with_strict():
    # issue 14: the samples warned (custom set names) and --strict failed them
    result = validation.validate_paths([os.fspath(ROOT / "samples")], strict=True)
    assert [f"{f.rule}: {f.message}" for f in result.findings] == []
    assert result.exit_code == 0 and len(result.assets) >= 3


def test_custom_set_names_pass_and_names_meaning_a_type_warn():
    from usdsmile.validate.rules.smile import _near_type

    assert _near_type("duchenne") is None and _near_type("paper_table4") is None
    assert _near_type("studio_grin") is None
    assert _near_type("knowng") == "knowing" and _near_type("Knowing smile") == "knowing"
    assert _near_type("conspiratorial") == "knowing"
