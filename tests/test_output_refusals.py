"""Commands refuse an output that is one of their inputs (reached through another name, a
symlink), and the catalogue refuses options that do not go together: one line, exit 2,
nothing written, every input untouched."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

from usdsmile.cli import main

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def asset(tmp_path):
    path = tmp_path / "hero.usda"
    shutil.copy(SAMPLES / "hero.usda", path)
    return path


def refused(argv, capsys, *inputs: Path) -> str:
    before = {p: digest(p) for p in inputs}
    folder = inputs[0].parent
    listing = sorted(p.name for p in folder.iterdir())
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert {p: digest(p) for p in inputs} == before
    assert sorted(p.name for p in folder.iterdir()) == listing  # nothing written beside them
    return err[0]


def test_export_to_a_link_to_the_asset_is_refused(asset, capsys):
    link = asset.with_name("hero.glb")
    link.symlink_to(asset)
    err = refused(["export", asset, "-o", link], capsys, asset)
    assert "output is the asset itself" in err and "hero.glb" in err


def test_a_live_link_take_onto_the_asset_is_refused(asset, capsys):
    link = asset.with_name("take.csv")
    link.symlink_to(asset)
    err = refused(["bake", asset, "--smile", "knowing", "--as", "livelink", "-o", link], capsys, asset)
    assert "output is the asset itself" in err and "take.csv" in err


def test_a_trajectory_onto_the_asset_or_the_calibration_is_refused(asset, capsys):
    link = asset.with_name("motion.json")
    link.symlink_to(asset)
    err = refused(["bake", asset, "--smile", "knowing", "--as", "trajectory", "-o", link], capsys, asset)
    assert "output is the asset itself" in err and "motion.json" in err
    cal = asset.with_name("robot.json")  # a calibration (YAML reads JSON-named files too)
    shutil.copy(SAMPLES / "robot12.yaml", cal)
    err = refused(["bake", asset, "--smile", "knowing", "--as", "trajectory", "--calibration", cal,
                   "-o", asset.with_name("robot")], capsys, asset, cal)
    assert "output is the calibration file" in err and "robot.json" in err


@pytest.mark.parametrize("argv, message", [
    (["catalogue", "--match", "{asset}"], "--match FACE needs --smile NAME"),
    (["catalogue", "knowing", "--match", "{asset}", "--smile", "knowing"], "give NAME or --match FACE, not both"),
    (["catalogue", "knowing", "--smile", "knowing"], "--smile and --rig go with --match FACE"),
])
def test_catalogue_options_that_do_not_go_together(asset, capsys, argv, message):
    err = refused([a.format(asset=asset) for a in argv], capsys, asset)
    assert message in err
