"""The CLI's common flags and interfaces: versioned --json on every command, --dry-run,
usage errors, -o errors that name the asset, library functions behind author and measure,
and resolver identifiers handed to USD's asset resolver."""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, SAMPLES, digest, run_cli

from usdsmile import __version__
from usdsmile.cli import main


def run(argv, capsys) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


@pytest.fixture
def folder(tmp_path, monkeypatch) -> Path:
    for name in ("hero.usda", "villain.usda", "paper_table4.csv"):
        shutil.copy(SAMPLES / name, tmp_path / name)
    monkeypatch.chdir(tmp_path)
    return tmp_path


JSON_COMMANDS = {
    "catalogue": ["catalogue", "--json"],
    "catalogue_one": ["catalogue", "knowing", "--json"],
    "schema-path": ["schema-path", "--json"],
    "author": ["author", "villain.usda", "--mesh", "/Villain/Face", "--profile", "mediapipe468", "--dry-run",
               "--json"],
    "measure": ["measure", "paper_table4.csv", "--smile", "warm", "--into", "villain.usda", "--dry-run", "--json"],
    "transfer": ["transfer", "hero.usda", "villain.usda", "--smile", "knowing", "--dry-run", "--json"],
    "bake": ["bake", "hero.usda", "--smile", "knowing", "--dry-run", "--json"],
    "bake_keypoints": ["bake", "hero.usda", "--smile", "knowing", "--as", "keypoints", "--dry-run", "--json"],
    "validate": ["validate", "hero.usda", "--json"],
    "upgrade": ["upgrade", "hero.usda", "--json"],
    "validate_rules": ["validate", "--list-rules", "--json"],
}


@pytest.mark.parametrize("case", sorted(JSON_COMMANDS))
def test_every_command_prints_one_versioned_json_document(case, folder, capsys):
    before = {p.name: digest(p) for p in folder.iterdir()}
    argv = JSON_COMMANDS[case]
    rc, out, err = run(argv, capsys)
    assert rc == 0, err
    doc = json.loads(out)  # the whole of stdout is one document
    command = argv[0]
    want = {"validate_rules": "usdsmile.rules"}.get(case, f"usdsmile.{command}")
    assert doc["format"] == want and doc["version"] == 1
    if case != "validate_rules":
        assert doc["tool"] == f"usdsmile {__version__}"
    if "--dry-run" in argv:  # a dry run says so and writes nothing
        assert doc["dry_run"] is True and doc["written"] in (None, [])
        assert {p.name: digest(p) for p in folder.iterdir()} == before


def test_json_documents_carry_what_the_text_says(folder, capsys):
    rc, out, _ = run(JSON_COMMANDS["transfer"], capsys)
    doc = json.loads(out)
    assert doc["source_rig"] == "/Hero/SmileRig" and doc["target_rig"] == "/Villain/SmileRig"
    assert [s["name"] for s in doc["smiles"]] == ["knowing"] and doc["smiles"][0]["moving_points"] > 1000
    rc, out, _ = run(JSON_COMMANDS["bake_keypoints"], capsys)
    doc = json.loads(out)
    assert doc["outputs"] == ["hero.bake.json", "hero.bake.csv"] and not Path("hero.bake.json").exists()
    rc, out, _ = run(JSON_COMMANDS["author"], capsys)
    doc = json.loads(out)
    assert doc["rig"] == "/Villain/SmileRig" and doc["keypoints"] == 21 and doc["bound"] == 19


def test_bake_dry_run_prints_the_layer_and_writes_nothing(folder, capsys):
    rc, out, err = run(["bake", "hero.usda", "--smile", "knowing", "--dry-run"], capsys)
    assert rc == 0, err
    assert "SkelAnimation" in out and "would write hero.bake.usda" in out
    assert not (folder / "hero.bake.usda").exists()
    rc, out, err = run(["bake", "hero.usda", "--smile", "knowing", "--as", "keypoints", "--dry-run"], capsys)
    assert rc == 0 and "would write hero.bake.json" in out and not (folder / "hero.bake.json").exists()


def test_validate_json_and_junit_to_stdout_is_a_usage_error(folder, capsys):
    rc, out, err = run(["validate", "hero.usda", "--json", "--junit", "-"], capsys)
    assert rc == 2 and out == ""
    assert err.strip() == ("usdsmile validate: error: --json and --junit - both print to stdout: "
                           "write the JUnit report to a file")
    rc, out, _ = run(["validate", "hero.usda", "--json", "--junit", "r.xml"], capsys)
    assert rc == 0 and json.loads(out)["summary"]["ok"] and (folder / "r.xml").read_text().startswith("<?xml")
    rc, out, _ = run(["validate", "hero.usda", "--junit", "-"], capsys)
    assert rc == 0 and out.startswith("<?xml")


def _fsize_limit(limit: int):
    def preexec():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG), even as root
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


@pytest.mark.parametrize("argv, named", [
    (["transfer", "hero.usda", "villain.usda", "--smile", "knowing", "-o", "out.usda"], "out.usda"),
    (["bake", "hero.usda", "--smile", "knowing", "-o", "bake.usda"], "bake.usda"),
    (["bake", "hero.usda", "--smile", "knowing", "--as", "keypoints", "-o", "kp"], "kp.csv"),
    (["transfer", "hero.usda", "villain.usda", "--smile", "knowing"], "villain.usda"),
    (["transfer", "hero.usda", "villain.usda", "--smile", "knowing", "--compact"], "villain.usda"),
    (["measure", "paper_table4.csv", "--smile", "warm", "--into", "villain.usda"], "villain.usda"),
])
def test_a_failed_write_names_the_asset_or_output_never_the_temporary_layer(folder, argv, named):
    """A file-size limit (RLIMIT_FSIZE) makes every write past 20 kB fail, whoever runs the test."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    before = {p.name: digest(p) for p in folder.iterdir()}
    proc = subprocess.run([sys.executable, "-m", "usdsmile", *argv], capture_output=True, text=True, cwd=folder,
                          env=env, preexec_fn=_fsize_limit(20_000), timeout=600)
    line = proc.stderr.strip()
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "\n" not in line and line.startswith(f"usdsmile {argv[0]}: error: {named}: "), line
    assert "usdsmile-tmp" not in line and "internal error" not in line and "File too large" in line, line
    assert {p.name: digest(p) for p in folder.iterdir()} == before  # nothing half-written, no temp left


def test_errors_while_the_new_layer_is_open_name_the_asset(folder, capsys):
    text = (folder / "hero.usda").read_text()
    (folder / "bad.usda").write_text(text.replace("rel mesh = </Hero/Face>", "rel mesh = </Hero/Nothing>", 1))
    for argv in (["bake", "bad.usda", "--smile", "knowing", "-o", "o.usda"],
                 ["transfer", "hero.usda", "bad.usda", "--smile", "knowing", "-o", "o.usda"]):
        rc, _, err = run(argv, capsys)
        assert rc == 1 and err.startswith(f"usdsmile {argv[0]}: error: bad.usda:</Hero/Nothing>"), err
        assert "usdsmile-tmp" not in err


def test_author_and_measure_are_library_functions(folder):
    from usdsmile.author import author
    from usdsmile.measure import measure
    from usdsmile.usd import usdio

    done = author("villain.usda", "/Villain/Face", profile="mediapipe468", out="a.usda")
    assert done.written == "a.usda" and done.rig_path == "/Villain/SmileRig" and done.bound == 19
    assert digest(folder / "villain.usda") == digest(SAMPLES / "villain.usda")
    measured = measure("paper_table4.csv", None, "warm", "a.usda", out="m.usda")
    stored = usdio.read_rig(usdio.open_stage("m.usda")).smiles["warm"]
    assert measured.rig == "/Villain/SmileRig" and np.allclose(stored.parameters, measured.smile.parameters)
    dry = measure("paper_table4.csv", None, "warm", "a.usda", dry_run=True)
    assert dry.written is None and any("smileSet:warm" in line for line in dry.diff)
    from usdsmile.core.errors import UsageError

    with pytest.raises(UsageError, match="give one of"):
        author("villain.usda", "/Villain/Face", out="b.usda")


def test_the_cli_modules_hold_no_workflow():
    """Thin CLI: each command module parses flags and prints; the work is one library call."""
    for module in (ROOT / "usdsmile" / "cli").glob("*.py"):
        text = module.read_text()
        assert "editing(" not in text and "read_rig(" not in text and "open_stage(" not in text, module.name


# ---- resolver identifiers


@pytest.fixture
def package(folder) -> Path:
    with zipfile.ZipFile(folder / "pkg.usdz", "w", zipfile.ZIP_STORED) as z:  # usdz: an uncompressed zip
        z.write(folder / "hero.usda", "hero.usda")
    return folder / "pkg.usdz"


def test_a_file_inside_a_package_is_opened_by_usds_resolver(package, capsys):
    before = digest(package)
    rc, out, err = run(["validate", "pkg.usdz[hero.usda]"], capsys)
    assert rc == 0, out + err
    rc, out, err = run(["transfer", "villain.usda", "pkg.usdz[hero.usda]", "--smile", "knowing", "-o", "t.usda"],
                       capsys)
    assert rc == 1 and "has no smile sets" in err  # read through the package: villain.usda has none
    rc, out, err = run(["transfer", "hero.usda", "pkg.usdz[hero.usda]", "--smile", "knowing", "-o", "t.usda"],
                       capsys)
    assert rc == 0, err
    assert "@./pkg.usdz[hero.usda]@" in Path("t.usda").read_text()
    rc, out, err = run(["validate", "t.usda"], capsys)
    assert rc == 0, out + err
    rc, out, err = run(["bake", "pkg.usdz[hero.usda]", "--smile", "knowing", "--json"], capsys)
    assert rc == 0, err
    assert json.loads(out)["written"] == ["pkg.bake.usda"]  # beside the package
    for dst in ("pkg.usdz[hero.usda]", "pkg.usdz"):  # USD writes no packages: in place is refused, in one line
        rc, _, err = run(["transfer", "hero.usda", dst, "--smile", "knowing"], capsys)
        assert rc == 2 and "cannot be edited in place" in err and "-o OUT" in err
    assert digest(package) == before


def test_a_package_that_is_a_fifo_is_refused_before_the_resolver_opens_it(folder, capsys):
    os.mkfifo(folder / "pipe.usdz")
    (folder / "uses.usda").write_text("#usda 1.0\n(\n    subLayers = [@./pipe.usdz[hero.usda]@]\n)\n")
    rc, out, _ = run(["validate", "pipe.usdz[hero.usda]", "uses.usda", "--json"], capsys)
    assert rc == 1
    messages = [f["message"] for a in json.loads(out)["assets"] for f in a["findings"]]
    assert len(messages) == 2 and all("is a FIFO (named pipe), not a regular file" in m for m in messages)
    rc, _, err = run(["transfer", "hero.usda", "pipe.usdz[hero.usda]", "--smile", "knowing", "-o", "o.usda"], capsys)
    assert rc == 1 and "FIFO" in err


def test_a_search_path_asset_is_resolved_then_checked_and_edited_where_it_resolves(tmp_path):
    library = tmp_path / "library"
    shot = tmp_path / "shot"
    library.mkdir()
    shot.mkdir()
    shutil.copy(SAMPLES / "villain.usda", library / "libvillain.usda")
    shutil.copy(SAMPLES / "hero.usda", shot / "hero.usda")
    env = {"PXR_AR_DEFAULT_SEARCH_PATH": str(library)}
    proc = run_cli("validate", "libvillain.usda", cwd=shot, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr  # no such file here: the resolver finds it
    proc = run_cli("transfer", "hero.usda", "libvillain.usda", "--smile", "knowing", "-o", "out.usda", cwd=shot,
                   env=env)
    assert proc.returncode == 0, proc.stderr
    assert "@libvillain.usda@" in (shot / "out.usda").read_text()  # resolved again through the search path
    assert run_cli("validate", "out.usda", cwd=shot, env=env).returncode == 0
    before = digest(library / "libvillain.usda")
    proc = run_cli("transfer", "hero.usda", "libvillain.usda", "--smile", "knowing", cwd=shot, env=env)
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {library / 'libvillain.usda'}" in proc.stdout and digest(library / "libvillain.usda") != before
    os.unlink(library / "libvillain.usda")
    os.mkfifo(library / "libvillain.usda")  # a FIFO the resolver finds: refused after resolving, no hang
    proc = run_cli("validate", "libvillain.usda", cwd=shot, env=env)
    assert proc.returncode == 1 and "not a regular file" in proc.stdout
    proc = run_cli("validate", "nothing-anywhere.usda", cwd=shot, env=env)
    assert proc.returncode == 1 and "no such file or folder" in proc.stdout


def test_an_anonymous_layer_identifier_opens_through_usd():
    from pxr import Sdf

    from usdsmile.usd import usdio
    from usdsmile.validate.runner import validate_paths

    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.TransferContent(Sdf.Layer.FindOrOpen(str(SAMPLES / "hero.usda")))
    stage = usdio.open_stage(layer.identifier)
    assert usdio.read_rig(stage).path == "/Hero/SmileRig"
    assert validate_paths([layer.identifier]).ok
