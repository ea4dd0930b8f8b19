"""Every kind of file usdsmile writes passes *all* of OpenUSD's registered validators
(UsdValidation: usdGeom, usdSkel, usdShade, usdUtils … and usdsmile's own), as a studio
gate built on ``usdchecker --useNewValidationFramework`` would run them.

Each output is made by the real command in a subprocess, then the whole registry runs on it.
"""

from __future__ import annotations

import shutil

import pytest

from conftest import SAMPLES, run_cli


def _all_validator_errors(path) -> list[str]:
    import usdsmile.usd  # noqa: F401 - registers the schema and usdsmile's validators
    from pxr import Usd, UsdValidation

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) > 30  # OpenUSD's own, not only ours
    stage = Usd.Stage.Open(str(path))
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [f"{e.GetIdentifier()}: {e.GetMessage()[:200]}" for e in errors]


def _ok(proc):
    assert proc.returncode == 0, proc.stderr
    return proc


@pytest.fixture
def ict(tmp_path):
    dst = tmp_path / "ict_face.usda"
    shutil.copy(SAMPLES / "ict_face.usda", dst)
    shutil.copy(SAMPLES / "ict_face_arkit.usdc", tmp_path)  # its blend shapes, which it sublayers
    return dst


@pytest.mark.parametrize("kind", ["transfer-in-place", "transfer-o", "transfer-multipart", "bake-skel",
                                  "bake-points", "bake-multipart", "author-in-place", "author-o",
                                  "measure-in-place", "measure-o", "measure-blendshapes", "solve"])
def test_every_output_kind_passes_every_registered_validator(tmp_path, hero, villain, ict, bare_face, kind):
    out = tmp_path / "out.usda"
    if kind == "transfer-in-place":
        _ok(run_cli("transfer", hero, villain, "--smile", "knowing"))
        out = villain
    elif kind == "transfer-o":
        _ok(run_cli("transfer", hero, villain, "--smile", "knowing", "-o", out))
    elif kind == "transfer-multipart":
        _ok(run_cli("transfer", hero, ict, "--smile", "knowing", "-o", out))
    elif kind == "bake-skel":
        _ok(run_cli("bake", hero, "--smile", "knowing:1-24,paper_table4:25-60", "-o", out))
    elif kind == "bake-points":
        _ok(run_cli("bake", hero, "--smile", "knowing", "--as", "points", "-o", out))
    elif kind == "bake-multipart":
        _ok(run_cli("bake", ict, "--smile", "duchenne", "-o", out))
    elif kind == "author-in-place":
        _ok(run_cli("author", bare_face, "--mesh", "/Face/Face", "--profile", "mediapipe468"))
        out = bare_face
    elif kind == "author-o":
        _ok(run_cli("author", bare_face, "--mesh", "/Face/Face", "--profile", "mediapipe468", "-o", out))
    elif kind == "measure-in-place":
        _ok(run_cli("measure", SAMPLES / "paper_table4.csv", "--smile", "warm", "--into", hero))
        out = hero
    elif kind == "measure-blendshapes":
        _ok(run_cli("measure", ict, "--from-blendshapes", "mouthSmile_L=1,mouthSmileRight=0.8,jawOpen=0.2",
                    "--smile", "warm", "--into", ict, "-o", out))
    elif kind == "solve":
        _ok(run_cli("solve", ict, "--smile", "duchenne", "-o", tmp_path / "out"))
    else:
        _ok(run_cli("measure", SAMPLES / "paper_table4.csv", "--smile", "warm", "--into", hero, "-o", out))
    assert _all_validator_errors(out) == []


def test_the_shipped_samples_pass_every_registered_validator():
    for name in ("hero.usda", "villain.usda", "ict_face.usda"):
        assert _all_validator_errors(SAMPLES / name) == [], name
