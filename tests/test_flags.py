"""Flags that no other test exercises end to end: each does what its help says."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import SAMPLES, run_cli

from usdsmile.cli import main


def _weights(path):
    return np.array(json.loads(path.read_text())["weights"]["knowing"])


def test_bake_onset_offset_and_fps_shape_the_envelope(hero, tmp_path):
    slow = tmp_path / "slow"
    fast = tmp_path / "fast"
    assert main(["bake", str(hero), "--smile", "knowing", "--as", "keypoints", "-o", str(slow)]) == 0
    assert main(["bake", str(hero), "--smile", "knowing", "--as", "keypoints", "--onset", "0.125",
                 "--offset", "0", "--fps", "48", "-o", str(fast)]) == 0
    w_slow, w_fast = _weights(slow.with_suffix(".json")), _weights(fast.with_suffix(".json"))
    assert json.loads(fast.with_suffix(".json").read_text())["fps"] == 48
    apex_slow, apex_fast = int(np.argmax(w_slow >= 1.0)), int(np.argmax(w_fast >= 1.0))
    assert apex_fast == 6 and apex_slow > apex_fast  # 0.125 s at 48 fps: six frames to the apex
    assert w_fast[-1] == 1.0 and w_slow[-1] == 0.0  # --offset 0: the smile ends at its apex


def test_validate_quiet_prints_the_summary_line_only():
    proc = run_cli("validate", SAMPLES, "-q")
    assert proc.returncode == 0
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("usdsmile validate: PASSED: 3 assets")


def test_fsync_on_still_writes_atomically(hero, villain):
    proc = run_cli("transfer", hero, villain, "--smile", "knowing", "--no-mesh", env={"USDSMILE_FSYNC": "1"})
    assert proc.returncode == 0, proc.stderr
    from usdsmile.usd import usdio

    assert "knowing" in usdio.read_rig(usdio.open_stage(villain)).smiles


@pytest.mark.gl
def test_inspect_no_pose_and_no_labels_change_the_picture(tmp_path):
    from test_inspect import gl_problem

    problem = gl_problem()
    if problem:
        pytest.skip(problem)
    import OpenImageIO as oiio

    def render(*flags):
        out = tmp_path / f"img{len(flags)}{'_'.join(f.strip('-') for f in flags)}.png"
        assert main(["inspect", str(SAMPLES / "hero.usda"), "--smile", "knowing", "--size", "320x180",
                     "-o", str(out), *flags]) == 0
        return oiio.ImageBuf(str(out)).get_pixels(oiio.FLOAT)

    plain, unposed, unlabelled = render(), render("--no-pose"), render("--no-labels")
    right = slice(160, 320)  # the smiling side turns with --no-pose; labels go with --no-labels
    assert np.abs(plain[:, right] - unposed[:, right]).mean() > 0.002
    assert np.abs(plain - unlabelled).mean() > 0.0005
