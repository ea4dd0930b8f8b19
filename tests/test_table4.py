"""The paper's Table 4 goes through ``usdsmile measure`` and reproduces Table 5 where
the printed Table 5 is consistent with Table 4 (samples/README.md lists where not)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import SAMPLES, run_cli

from usdsmile.core import keypoints_io, params
from usdsmile.core.model import PAPER_LABELS as L

#: Table 5 as printed (Li et al.): Rotate row, then X, Y, Z parameters per key point.
TABLE5_ROTATION = (-20.417, -10.819, 15.209)
TABLE5 = {
    "LA": (-0.05, 0.16, -0.11), "LB": (-0.03, 0.02, 0.08), "LC": (0.01, -0.06, 0.01),
    "RA": (-0.05, 0.16, -0.11), "RB": (-0.03, 0.02, 0.08), "RC": (0.01, -0.06, 0.01),
    "LD": (-0.03, 5.64, 0.25), "LE": (-0.10, -0.24, 0.23), "LF": (0.00, 0.00, -0.18),
    "LG": (-0.10, -1.34, 1.42), "RD": (-0.02, -0.83, 0.28), "RE": (-0.08, -0.35, 0.14),
    "RF": (0.01, 0.29, -0.22), "RG": (-0.08, -1.25, 1.70), "LH": (-0.01, 0.11, 0.29),
    "RH": (0.01, 0.20, 0.13), "LI": (0.19, -0.09, 4.07), "RI": (0.21, -0.08, 4.58),
    "J": (-5.15, -0.15, 0.10), "K": (-5.15, 0.75, -0.78),
}
HALF = 0.005  # both tables print two decimals


def ratio_interval(x0: float, x1: float) -> tuple[float, float] | None:
    """Range of (X1-X0)/X0 over the values that round to the printed x0, x1; None if X0 may be 0."""
    if abs(x0) <= HALF:
        return None
    corners = [b / a - 1 for a in (x0 - HALF, x0 + HALF) for b in (x1 - HALF, x1 + HALF)]
    return min(corners), max(corners)


def inconsistent_entries() -> set[str]:
    t = keypoints_io.read(SAMPLES / "paper_table4.csv")
    bad = set()
    for label in L:
        for a, axis in enumerate("xyz"):
            printed = TABLE5[label][a]
            span = ratio_interval(t.positions[label][a], t.smiling[label][a])
            if span is None or not (span[0] - HALF <= printed <= span[1] + HALF):
                bad.add(f"{label}.{axis}")
    return bad


def documented_entries() -> set[str]:
    text = (SAMPLES / "README.md").read_text()
    return set(re.findall(r"^\| `([A-Z]+\.[xyz])` \|", text, flags=re.M))


def test_the_readme_lists_exactly_the_entries_where_table5_disagrees_with_table4():
    assert documented_entries() == inconsistent_entries()
    assert len(documented_entries()) == 13


def test_measure_paper_mode_on_table4_reproduces_every_consistent_table5_entry(tmp_path, hero):
    out = tmp_path / "measured.usda"
    proc = run_cli("measure", SAMPLES / "paper_table4.csv", "--smile", "paper_table4", "--custom",
                   "--mode", "paper", "--into", hero, "-o", out)
    assert proc.returncode == 0, proc.stderr
    t = keypoints_io.read(SAMPLES / "paper_table4.csv")
    neutral = np.array([t.positions[l] for l in L])
    smiling = np.array([t.smiling[l] for l in L])
    m = params.measure(L, neutral, smiling, mode="paper")
    skip = inconsistent_entries()
    checked = 0
    for i, label in enumerate(L):
        for a, axis in enumerate("xyz"):
            if f"{label}.{axis}" in skip:
                continue
            lo, hi = ratio_interval(neutral[i, a], smiling[i, a])
            assert lo - 1e-12 <= m.parameters[i, a] <= hi + 1e-12
            assert abs(m.parameters[i, a] - TABLE5[label][a]) <= (hi - lo) / 2 + 2 * HALF, (label, axis)
            checked += 1
    assert checked == 60 - 13
    # the rotation row: Table 5 prints three decimals of what Table 4 rounds to two
    assert np.allclose(t.rotation, TABLE5_ROTATION, atol=HALF)

    from usdsmile.usd import usdio

    rig = usdio.read_rig(usdio.open_stage(out))
    stored = rig.smiles["paper_table4"]
    assert stored.mode == "paper"
    # the paper's own fallbacks, and the hero's: its O is exactly the midpoint of LD and RD
    assert set(stored.paper_fallbacks) == {"J.x", "K.x", "LD.y"} | {"LD.z", "RD.y", "RD.z"}
    assert np.allclose(stored.rotation, t.rotation)
    target_only = np.zeros(m.parameters.shape, bool)
    for item in ("LD.z", "RD.y", "RD.z"):
        target_only[L.index(item[:2]), "xyz".index(item[-1])] = True
    assert np.allclose(stored.parameters[~target_only], m.parameters[~target_only])
    assert stored.provenance.method == "measured"


@pytest.mark.parametrize("mode", ["fapu", "paper"])
def test_measure_from_table4_then_apply_returns_table4_smiling_points(mode):
    t = keypoints_io.read(SAMPLES / "paper_table4.csv")
    neutral = np.array([t.positions[l] for l in L])
    smiling = np.array([t.smiling[l] for l in L])
    m = params.measure(L, neutral, smiling, mode=mode)
    back = params.apply(L, neutral, m.parameters, mode=mode, paper_fallbacks=m.paper_fallbacks)
    assert np.abs(back - smiling).max() <= 1e-9 * np.abs(smiling).max()


def test_the_bundled_samples_are_what_build_samples_makes(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, str(SAMPLES / "build_samples.py"), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    for name in ("hero.usda", "villain.usda"):
        strip = lambda p: [l for l in p.read_text().splitlines() if "provenance:created" not in l]  # noqa: E731
        assert strip(tmp_path / name) == strip(SAMPLES / name), f"samples/{name} is stale: rebuild it"
