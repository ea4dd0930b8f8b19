"""Progress bars: drawn on a terminal (a real pseudo-terminal here), never into a pipe or a
log unless forced, never from the library unless asked."""

from __future__ import annotations

import io
import os
import pty
import shutil
import subprocess
import sys

import pytest

from conftest import ROOT, SAMPLES, run_cli
from usdsmile.core import progress
from usdsmile.core.errors import UsageError


@pytest.fixture
def many(tmp_path):
    folder = tmp_path / "assets"
    folder.mkdir()
    for i in range(12):
        shutil.copy(SAMPLES / "villain.usda", folder / f"v{i:02d}.usda")
    return folder


def test_a_bar_counts_to_the_total_with_an_eta_and_ends_its_line():
    progress.configure("always")
    try:
        out = io.StringIO()
        with progress.bar(4, "bake", stream=out, delay=0.0) as bar:
            for _ in range(4):
                bar.advance()
        text = out.getvalue()
        assert text.endswith("\n") and "bake [" in text and "4/4" in text
        assert "\r" in text
    finally:
        progress.configure("never")


def test_the_library_is_quiet_and_auto_draws_only_on_a_terminal():
    out = io.StringIO()
    with progress.bar(3, "x", stream=out, delay=0.0) as bar:  # default mode: never
        bar.advance(3)
    assert out.getvalue() == ""
    progress.configure("auto")
    try:
        with progress.bar(3, "x", stream=out, delay=0.0) as bar:  # StringIO is no terminal
            bar.advance(3)
        assert out.getvalue() == ""
    finally:
        progress.configure("never")
    with pytest.raises(UsageError, match="USDSMILE_PROGRESS"):
        progress.mode_from_env({"USDSMILE_PROGRESS": "sometimes"})


def test_validate_of_many_files_draws_a_bar_on_a_terminal_and_nothing_into_a_pipe(many):
    piped = run_cli("validate", "-q", many)
    assert piped.returncode == 0 and piped.stderr == ""
    forced = run_cli("--progress", "validate", "-q", many)
    assert forced.returncode == 0 and "validate [" in forced.stderr and "12/12" in forced.stderr
    assert run_cli("--no-progress", "validate", "-q", many).stderr == ""
    # a real terminal: stderr on a pseudo-terminal, USDSMILE_PROGRESS unset (auto)
    leader, follower = pty.openpty()
    env = {k: v for k, v in os.environ.items() if k != "USDSMILE_PROGRESS"}
    env.update(PYTHONPATH=str(ROOT), USDSMILE_PROGRESS_DELAY="0")  # draw however fast the run
    proc = subprocess.run([sys.executable, "-m", "usdsmile", "validate", "-q", str(many)], stdout=subprocess.PIPE,
                          stderr=follower, env=env, timeout=300)
    os.close(follower)
    seen = b""
    while True:
        try:
            chunk = os.read(leader, 65536)
        except OSError:
            break
        if not chunk:
            break
        seen += chunk
    os.close(leader)
    assert proc.returncode == 0
    assert b"validate [" in seen and b"12/12" in seen, seen[-300:]


def test_a_cold_basis_build_says_what_it_is_doing_and_a_warm_transfer_says_nothing(tmp_path, hero, villain):
    env = {"USDSMILE_CACHE_DIR": str(tmp_path / "cache")}
    cold = run_cli("--progress", "transfer", hero, villain, "--smile", "knowing", "-o", tmp_path / "a.usda", env=env)
    assert cold.returncode == 0, cold.stderr
    assert "building the deformation basis of /Villain/Face (6,990 points" in cold.stderr
    assert cold.stderr.rstrip().splitlines()[-1].split("\r")[-1].split(": done in ")[-1].endswith("s")
    warm = run_cli("--progress", "transfer", hero, villain, "--smile", "knowing", "-o", tmp_path / "b.usda", env=env)
    assert warm.returncode == 0 and "building" not in warm.stderr
    piped = run_cli("transfer", hero, villain, "--smile", "knowing", "-o", tmp_path / "c.usda",
                    env={"USDSMILE_CACHE_DIR": str(tmp_path / "cache2")})
    assert piped.returncode == 0 and piped.stderr == ""


def test_a_step_without_a_count_ticks_and_ends_with_done_or_stopped():
    import time

    progress.configure("always")
    try:
        out = io.StringIO()
        with progress.working("building", stream=out, delay=0.0):
            time.sleep(0.7)
        text = out.getvalue()
        assert "building ... " in text and text.endswith("s\n") and "building: done in " in text
        out = io.StringIO()
        with pytest.raises(KeyboardInterrupt):
            with progress.working("building", stream=out, delay=0.0):
                time.sleep(0.2)
                raise KeyboardInterrupt
        assert "building: stopped in " in out.getvalue()
        out = io.StringIO()
        with progress.working("quick", stream=out, delay=5.0):  # done before its delay: silent
            pass
        assert out.getvalue() == ""
    finally:
        progress.configure("never")


def test_a_points_bake_counts_its_frames_and_says_when_it_writes_the_layer(tmp_path, hero):
    out = tmp_path / "bake.usda"
    forced = run_cli("--progress", "bake", hero, "--smile", "knowing", "--as", "points", "--frames", "1:12",
                     "-o", out)
    assert forced.returncode == 0, forced.stderr
    lines = [ln.split("\r")[-1] for ln in forced.stderr.splitlines()]
    assert any(ln.startswith("bake Face [") and "12/12" in ln for ln in lines), forced.stderr
    assert lines[-1].startswith("writing bake.usda: done in "), forced.stderr
    quiet = run_cli("bake", hero, "--smile", "knowing", "--as", "points", "-o", tmp_path / "quiet.usda")
    assert quiet.returncode == 0 and quiet.stderr == ""
