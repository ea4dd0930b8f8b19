"""validate and the commands read assets with one reader (usdsmile.usd.usdio): they accept and
refuse the same assets. Every fixture under tests/data goes through both."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from usdsmile.cli import main
from usdsmile.core.errors import UsdSmileError
from usdsmile.usd import usdio
from usdsmile.validate.runner import validate_file

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
HERO, VILLAIN = ROOT / "samples" / "hero.usda", ROOT / "samples" / "villain.usda"
FIXTURES = sorted((DATA / "valid").glob("*.usda")) + sorted((DATA / "invalid").glob("*.usda"))


def validate_errors(path: Path) -> list:
    return [f for f in validate_file(os.fspath(path)).findings if f.severity == "error"]


def command(argv, capsys) -> tuple[int, str]:
    rc = main([str(a) for a in argv])
    return rc, capsys.readouterr().err.strip()


def strict_read(path: Path) -> None:
    """What every editing command reads first: the stage, its one editable rig, its mesh, the bindings."""
    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage, editable=True)
    usdio.check_bindings(rig, usdio.read_mesh(stage, rig.mesh))


def test_there_are_fixtures_of_both_kinds():
    assert len(FIXTURES) > 30 and any(p.parent.name == "valid" for p in FIXTURES)


@pytest.mark.parametrize("path", FIXTURES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_a_command_refuses_only_what_validate_fails_and_the_reader_says_the_same(path, capsys):
    errors = validate_errors(path)
    for argv in (["transfer", HERO, path, "--smile", "knowing", "--dry-run"],   # onto the fixture
                 ["transfer", path, VILLAIN, "--smile", "all", "--dry-run"]):   # from it
        rc, err = command(argv, capsys)
        assert "internal error" not in err, err
        assert rc in (0, 1), err
        if rc:
            assert errors, f"transfer refuses {path.name} ({err}) but validate passes it"
    try:
        strict_read(path)
    except UsdSmileError as exc:  # the reader refuses: validate reports that defect, at that place
        where = (exc.prim, exc.attribute)
        assert any((f.prim, f.attribute) == where or exc.message in f.message for f in errors) or \
            (where == (None, None) and errors), (str(exc), [str(f) for f in errors])
    else:
        assert all(f.rule != "readable" for f in errors)


@pytest.mark.parametrize("name, rule, says", [
    ("two_vertex_face.usda", "mesh-finite", "face 0 has fewer than 3 vertices"),
    ("two_rigs.usda", "rig-present", "several SmileRig prims"),
    ("instanced_rig.usda", "rig-present", "inside an instance"),
])
def test_the_cases_validate_used_to_pass_are_refused_by_both_in_the_same_words(name, rule, says, capsys):
    path = DATA / "invalid" / name
    errors = validate_errors(path)
    assert [f.rule for f in errors] == [rule] and says in errors[0].message
    rc, err = command(["transfer", HERO, path, "--smile", "knowing", "--dry-run"], capsys)
    assert rc == 1 and says in err and "internal error" not in err
