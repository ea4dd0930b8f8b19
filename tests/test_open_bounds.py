"""The last two bounds on what a command reads: a byte budget for the whole layer tree, and
a wall-clock guard on opening a stage (USD's composition cannot be interrupted from Python).

Each case runs the real command in a subprocess on copies of the samples and checks that the
inputs are byte-for-byte unchanged and that no temporary file is left beside them.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from conftest import ROOT, digest, run_cli


def _leftovers(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".usdsmile-tmp-" in p.name)


def _shot_with_sublayer(tmp_path, villain):
    """shot.usda (a few hundred bytes) sublayering villain.usda (about 750 KB)."""
    shot = tmp_path / "shot.usda"
    shot.write_text('#usda 1.0\n(\n    subLayers = [@./villain.usda@]\n)\n')
    return shot


def test_a_layer_tree_over_the_byte_budget_is_refused_naming_the_layer(tmp_path, hero, villain):
    shot = _shot_with_sublayer(tmp_path, villain)
    budget = hero.stat().st_size + 100  # hero (709 KB) and shot.usda fit; shot + villain (750 KB) do not
    assert shot.stat().st_size + villain.stat().st_size > budget
    before = digest(shot), digest(villain), digest(hero)
    proc = run_cli("transfer", hero, shot, "--smile", "knowing",
                   env={"USDSMILE_MAX_INPUT_BYTES": str(budget)})
    assert proc.returncode == 1, proc.stderr
    line, = proc.stderr.strip().splitlines()
    assert f"{shot}: its layers hold more than {budget:,} bytes" in line
    assert str(villain) in line and "USDSMILE_MAX_INPUT_BYTES" in line
    assert (digest(shot), digest(villain), digest(hero)) == before
    assert _leftovers(tmp_path) == []
    # the same tree within a budget that holds both opens as usual
    ok = run_cli("transfer", hero, shot, "--smile", "knowing", "--dry-run",
                 env={"USDSMILE_MAX_INPUT_BYTES": str(budget + villain.stat().st_size)})
    assert ok.returncode == 0, ok.stderr


def test_validate_reports_an_asset_over_the_budget_and_goes_on(tmp_path, hero, villain):
    shot = _shot_with_sublayer(tmp_path, villain)
    budget = villain.stat().st_size + 10  # villain alone fits, shot + villain does not
    proc = run_cli("validate", villain, shot, env={"USDSMILE_MAX_INPUT_BYTES": str(budget)})
    assert proc.returncode == 1
    assert "more than" in proc.stdout and str(shot) in proc.stdout
    assert "2 assets" in proc.stdout or "2 files" in proc.stdout or proc.stdout.count(".usda") >= 2
    assert "2 assets, 1 failed" in proc.stdout  # the asset within the budget was still checked


@pytest.mark.parametrize("name, value, what", [
    ("USDSMILE_MAX_INPUT_BYTES", "12GB", "positive whole number of bytes"),
    ("USDSMILE_MAX_INPUT_BYTES", "0", "positive whole number of bytes"),
    ("USDSMILE_OPEN_TIMEOUT", "soon", "number of seconds"),
    ("USDSMILE_OPEN_TIMEOUT", "-1", "number of seconds"),
])
def test_bad_limits_in_the_environment_are_usage_errors(hero, villain, name, value, what):
    before = digest(villain)
    proc = run_cli("transfer", hero, villain, "--smile", "knowing", env={name: value})
    assert proc.returncode == 2, proc.stderr
    line, = proc.stderr.strip().splitlines()
    assert name in line and what in line
    assert digest(villain) == before


def test_an_open_that_runs_over_the_guard_ends_the_command_cleanly(tmp_path, hero, villain):
    before = digest(hero), digest(villain)
    proc = run_cli("transfer", hero, villain, "--smile", "knowing",
                   env={"USDSMILE_OPEN_TIMEOUT": "0.000001"})
    assert proc.returncode == 124, (proc.returncode, proc.stderr)
    line, = proc.stderr.strip().splitlines()
    assert line.startswith("usdsmile transfer: error: ") and "opening the stage did not finish within" in line
    assert (str(hero) in line) or (str(villain) in line)  # the asset, never a temporary copy
    assert ".usdsmile-tmp-" not in line
    assert (digest(hero), digest(villain)) == before
    assert _leftovers(tmp_path) == []


def test_the_guard_removes_the_temporary_of_an_edit_in_progress(tmp_path):
    # a guarded block inside an atomic write: the watchdog must remove the temporary, then exit
    target = tmp_path / "out.usda"
    script = (
        "import time\n"
        "from usdsmile.core import atomic, deadline\n"
        f"deadline.arm(0.2, 'usdsmile test')\n"
        f"with atomic.replacing({str(target)!r}) as tmp:\n"
        "    tmp.write_text('partial')\n"
        f"    with deadline.guarded('opening the stage', {str(target)!r}):\n"
        "        time.sleep(30)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 124, proc.stderr
    assert "usdsmile test: error: " in proc.stderr and "within 0.2 s" in proc.stderr
    assert list(tmp_path.iterdir()) == []  # neither the target nor a temporary


def test_one_watchdog_guards_block_after_block_and_a_forked_worker_too(tmp_path):
    # blocks that finish in time leave the process alone; after many of them, and in a child
    # forked once the watchdog runs (a batch worker), a block that runs over still ends it
    script = (
        "import os, sys, threading, time\n"
        "from usdsmile.core import deadline\n"
        "deadline.arm(0.3, 'usdsmile test')\n"
        "for _ in range(200):\n"
        "    with deadline.guarded('opening the stage', 'quick.usda'):\n"
        "        pass\n"
        "time.sleep(0.5)  # past every finished block's deadline: nothing fires\n"
        "watchdogs = [t for t in threading.enumerate() if t.name == 'usdsmile-deadline']\n"
        "print(len(watchdogs), flush=True)\n"
        "pid = os.fork()\n"
        "if pid == 0:\n"
        "    with deadline.guarded('opening the stage', 'slow.usda'):\n"
        "        time.sleep(30)\n"
        "    os._exit(0)\n"
        "_, status = os.waitpid(pid, 0)\n"
        "print(os.waitstatus_to_exitcode(status))\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["1", "124"]
    assert "usdsmile test: error: slow.usda: opening the stage did not finish within 0.3 s" in proc.stderr
    assert "quick.usda" not in proc.stderr


def test_a_guard_of_zero_is_off_and_the_library_is_never_guarded(tmp_path, hero, villain):
    ok = run_cli("transfer", hero, villain, "--smile", "knowing", "--dry-run",
                 env={"USDSMILE_OPEN_TIMEOUT": "0"})
    assert ok.returncode == 0, ok.stderr
    # importing and calling the library with a tiny limit in the environment never arms it
    script = ("from usdsmile.core import deadline\nfrom usdsmile.usd.usdio import open_stage\n"
              f"open_stage({str(villain)!r})\nprint(deadline.is_armed())\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT), USDSMILE_OPEN_TIMEOUT="0.000001")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "False", proc.stderr


def test_the_layer_count_bound_is_enforced(tmp_path, monkeypatch):
    # a chain of 8 sublayers against a bound lowered to 5 (the real bound, 10,000, works the same)
    from usdsmile.core.errors import InputError
    from usdsmile.usd import inputs

    for i in range(8):
        sub = f'(\n    subLayers = [@./l{i + 1}.usda@]\n)\n' if i < 7 else ""
        (tmp_path / f"l{i}.usda").write_text(f"#usda 1.0\n{sub}")
    monkeypatch.setattr(inputs, "MAX_LAYERS", 5)
    with pytest.raises(InputError, match=r"l0\.usda: uses more than 5 layers"):
        inputs.check_layer_tree(str(tmp_path / "l0.usda"), file=str(tmp_path / "l0.usda"))
    monkeypatch.setattr(inputs, "MAX_LAYERS", 10)
    assert len(inputs.check_layer_tree(str(tmp_path / "l0.usda"), file="l0.usda")) == 8


def test_a_file_that_vanishes_before_it_is_locked_is_a_clear_error(tmp_path):
    from usdsmile.core import atomic
    from usdsmile.core.errors import OutputError

    gone = tmp_path / "gone.usda"
    with pytest.raises(OutputError, match=r"gone\.usda: cannot open to lock it: No such file"):
        with atomic.locked(gone):
            pass
