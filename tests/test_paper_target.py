"""Paper mode decides its near-zero fallbacks on the target face too (issue 10)."""

from __future__ import annotations

import numpy as np

from usdsmile.core import params
from usdsmile.usd import usdio
from usdsmile.cli import main
from usdsmile.core.model import PAPER_LABELS
from usdsmile.validate.runner import validate_file

from conftest import SAMPLES


def _errors(path):
    result = validate_file(str(path))
    return [f for f in result.findings if f.severity == "error"]


def _set(path, name):
    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage)
    return rig, rig.smiles[name]


def test_the_readme_command_writes_an_asset_that_validates(hero, tmp_path):
    out = tmp_path / "hero_paper.usda"
    assert main(["measure", str(SAMPLES / "paper_table4.csv"), "--smile", "paper_table4", "--custom",
                 "--mode", "paper", "--into", str(hero), "-o", str(out)]) == 0
    assert not _errors(out), _errors(out)
    rig, s = _set(out, "paper_table4")
    # the hero's O is exactly the midpoint of LD and RD: LD.z, RD.y, RD.z are 0 there
    near = params.near_zero(rig.labels, rig.neutral())
    for i, a in np.argwhere(near):
        assert f"{rig.labels[i]}.{'xyz'[a]}" in s.paper_fallbacks
    assert {"LD.z", "RD.y", "RD.z", "J.x", "K.x", "LD.y"} <= set(s.paper_fallbacks)
    # the inner eye corners keep their depth motion (it was 0 before: X0 (1 + p) with X0 = 0)
    assert abs(s.smiling[s.labels.index("LD"), 2] - rig.keypoints["LD"].neutral[2]) > 1e-3


def test_a_target_fallback_moves_as_the_same_smile_in_fapu_mode(hero, tmp_path):
    paper, fapu = tmp_path / "p.usda", tmp_path / "f.usda"
    for mode, out in (("paper", paper), ("fapu", fapu)):
        assert main(["measure", str(SAMPLES / "paper_table4.csv"), "--smile", "paper_table4", "--custom",
                     "--mode", mode, "--into", str(hero), "-o", str(out)]) == 0
    _, p = _set(paper, "paper_table4")
    _, f = _set(fapu, "paper_table4")
    for item in ("LD.z", "RD.y", "RD.z"):
        label, _, axis = item.partition(".")
        i, a = p.labels.index(label), "xyz".index(axis)
        assert abs(p.smiling[i, a] - f.smiling[i, a]) < 1e-9


def test_transfer_in_paper_mode_records_the_targets_fallbacks_and_validates(hero, villain, tmp_path):
    out = tmp_path / "villain_paper.usda"
    assert main(["transfer", str(hero), str(villain), "--smile", "knowing", "--mode", "paper",
                 "-o", str(out)]) == 0
    assert not _errors(out), _errors(out)
    rig, s = _set(out, "knowing")
    near = params.near_zero(rig.labels, rig.neutral())
    assert near.any()
    for i, a in np.argwhere(near):
        assert f"{rig.labels[i]}.{'xyz'[a]}" in s.paper_fallbacks


def test_with_target_fallbacks_leaves_every_other_component_exactly():
    rng = np.random.default_rng(3)
    rig = usdio.read_rig(usdio.open_stage(SAMPLES / "hero.usda"))
    src = rig.neutral(PAPER_LABELS) + rng.normal(size=(20, 3)) * 0.05
    src[6, 2] = 0.4  # LD.z: clear of zero on the source
    dst = src * [1.3, 0.8, 1.1]
    dst[6, 2] = 0.0  # ... and 0 on the target
    near_src = params.near_zero(PAPER_LABELS, src)
    p = rng.normal(size=(20, 3)) * 0.1
    out, fb = params.with_target_fallbacks(PAPER_LABELS, src, p, ("J.x",), dst)
    assert "LD.z" in fb and "J.x" in fb and not near_src[6, 2]
    changed = {tuple(c) for c in np.argwhere(out != p)}
    near_dst = params.near_zero(PAPER_LABELS, dst)
    assert (6, 2) in changed
    assert changed == {tuple(c) for c in np.argwhere(near_dst) if f"{PAPER_LABELS[c[0]]}.{'xyz'[c[1]]}" != "J.x"}
    units = params.unit_table(PAPER_LABELS, src)
    assert np.isclose(out[6, 2] * units[6, 2], p[6, 2] * src[6, 2])
