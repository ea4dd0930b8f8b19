"""The command line as a contract: --version, --help everywhere, exit codes 0/1/2."""

from __future__ import annotations

import pytest
from conftest import digest, run_cli

from usdsmile import __version__
from usdsmile.cli import COMMANDS, build_parser, main

COMMAND_NAMES = [m.replace("_", "-") for m, _ in COMMANDS]


def test_version_in_process_and_as_a_subprocess(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"usdsmile {__version__}"
    proc = run_cli("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"usdsmile {__version__}"


def test_help_lists_every_command(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in COMMAND_NAMES:
        assert name in out


@pytest.mark.parametrize("command", COMMAND_NAMES)
def test_every_command_has_help(command, capsys):
    assert main([command, "--help"]) == 0
    assert "usage: usdsmile " + command in capsys.readouterr().out


def test_no_command_is_a_usage_error(capsys):
    assert main([]) == 2


@pytest.mark.parametrize("argv", [
    ["frobnicate"], ["transfer"], ["transfer", "a.usda"], ["author", "x.usda"],
    ["measure", "a.csv", "--into", "x.usda"], ["catalogue", "--bogus"],
])
def test_bad_arguments_exit_2(argv, capsys):
    assert main(argv) == 2
    assert "usage:" in capsys.readouterr().err


def test_subprocess_exit_codes_match_in_process(tmp_path):
    assert run_cli("catalogue", "knowing").returncode == 0
    assert run_cli("catalogue", "happy").returncode == 1
    assert run_cli("transfer").returncode == 2
    missing = run_cli("transfer", tmp_path / "nope.usda", tmp_path / "nope2.usda", "--smile", "knowing")
    assert missing.returncode == 1
    assert missing.stderr.strip().endswith("nope.usda: no such file")
    assert "Traceback" not in missing.stderr


def test_parser_builds_without_heavy_imports():
    import subprocess
    import sys

    code = ("import sys; from usdsmile.cli import build_parser; build_parser(); "
            "bad=[m for m in sys.modules if m.split('.')[0] in ('pyvista','vtk','vtkmodules','OpenImageIO')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    from conftest import ROOT

    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    import argparse

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert list(sub.choices) == [m.replace("_", "-") for m, _ in COMMANDS]  # every command, in order


def test_debug_shows_the_traceback_that_the_one_line_error_hides(tmp_path):
    plain = run_cli("transfer", tmp_path / "a.usda", tmp_path / "b.usda", "--smile", "knowing")
    debug = run_cli("--debug", "transfer", tmp_path / "a.usda", tmp_path / "b.usda", "--smile", "knowing")
    assert plain.returncode == 1 and "Traceback" not in plain.stderr
    assert debug.returncode == 1 and "Traceback" in debug.stderr and "InputError" in debug.stderr


def test_a_closed_pipe_is_not_an_error():
    import subprocess
    import sys

    from conftest import ROOT

    proc = subprocess.run(f"{sys.executable} -m usdsmile catalogue | head -n 2", shell=True, cwd=ROOT,
                          capture_output=True, text=True)
    assert len(proc.stdout.splitlines()) == 2
    assert "error" not in proc.stderr


def test_a_mistyped_flag_is_named_even_when_a_required_flag_is_then_missing(hero, villain):
    before = digest(villain)
    proc = run_cli("transfer", hero, villain, "--smlie", "knowing")
    assert proc.returncode == 2
    assert "unrecognized arguments: --smlie (did you mean --smile?)" in proc.stderr
    assert "required" not in proc.stderr and digest(villain) == before
    # an abbreviation argparse accepts is no unknown flag
    assert run_cli("transfer", hero, villain, "--smi", "knowing", "--dry-run").returncode == 0


def test_a_dry_run_summarises_arrays_instead_of_printing_them(hero, villain):
    before = digest(villain)
    proc = run_cli("transfer", hero, villain, "--smile", "knowing", "--dry-run")
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout) < 8000  # the whole offsets array was ~320 KB
    offsets = next(line for line in proc.stdout.splitlines() if "offsets = [" in line)
    count = int(offsets.split("= [")[1].split(" values")[0].replace(",", ""))
    assert count == 6990 and " x3, " in offsets and "blake2b " in offsets
    keys = next(line for line in proc.stdout.splitlines() if ":keyPoints = [" in line)
    assert "20 strings: LA, LB, LC" in keys
    assert all(len(line) <= 200 + 2 * len(str(villain)) for line in proc.stdout.splitlines())
    assert digest(villain) == before


def test_a_dry_run_on_the_multi_part_ict_face_stays_a_page(tmp_path, hero):
    # the general case: 26,719 skin points and thirteen attached meshes, not our own face
    import shutil

    from conftest import SAMPLES

    ict = tmp_path / "ict_face.usda"
    shutil.copy(SAMPLES / "ict_face.usda", ict)
    shutil.copy(SAMPLES / "ict_face_arkit.usdc", tmp_path)  # its blend shapes, which it sublayers
    before = digest(ict)
    proc = run_cli("transfer", hero, ict, "--smile", "knowing", "--dry-run")
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout) < 8000
    assert any("offsets = [" in line and " values x3, " in line for line in proc.stdout.splitlines())
    assert all(len(line) <= 200 + 2 * len(str(ict)) for line in proc.stdout.splitlines())
    assert digest(ict) == before
