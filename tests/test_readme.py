"""The README's promise: two commands on a fresh machine. Here: in a fresh venv and a
fresh copy of the repository, the set-up command installs and runs the main job, and the
test command finds the tests."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys

import pytest
from conftest import ROOT


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Two commands.*?```sh\n(.*?)```", text, flags=re.S).group(1)
    return [line.split("#")[0].strip() for line in block.splitlines() if line.strip()]


def test_the_readme_gives_two_commands_and_ci_runs_them():
    setup, tests = readme_commands()
    assert setup == "./scripts/bootstrap.sh" and tests == ".venv/bin/python -m pytest"
    ci = (ROOT / ".ci" / "run").read_text()
    assert setup in ci and tests in ci


@pytest.mark.slow
def test_the_setup_command_works_in_a_fresh_venv_and_copy(tmp_path):
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs a git checkout to copy the tracked files from")
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    copy = tmp_path / "repo"
    for name in filter(None, files.decode().split("\0")):
        src = ROOT / name
        if src.is_file():
            (copy / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, copy / name)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHONPATH", "VIRTUAL_ENV"))}
    env.update(USDSMILE_VENV=str(tmp_path / "venv"), PYTHON=sys.executable,
               USDSMILE_CACHE_DIR=str(tmp_path / "cache"))
    setup, _ = readme_commands()
    proc = subprocess.run([setup], cwd=copy, env=env, capture_output=True, text=True, timeout=1500,
                          shell=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "bootstrap: done" in proc.stdout
    out = copy / "out" / "villain_knowing.usda"
    assert out.is_file() and (copy / "out" / "villain_knowing.png").is_file()
    venv_python = tmp_path / "venv" / "bin" / "python"
    check = subprocess.run([str(venv_python), "-m", "usdsmile", "validate", str(out)], cwd=copy, env=env,
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr
    collect = subprocess.run([str(venv_python), "-m", "pytest", "--collect-only", "-q"], cwd=copy, env=env,
                             capture_output=True, text=True, timeout=600)
    assert collect.returncode == 0, collect.stdout[-2000:] + collect.stderr[-2000:]
    assert re.search(r"(\d+) tests collected", collect.stdout)
