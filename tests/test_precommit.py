"""The pre-commit recipe docs/validate.md gives, run for real: `pre-commit install` in a
scratch asset repository, then `git commit` of a good asset passes and of a bad one is blocked."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, SAMPLES


def _recipe() -> str:
    text = (ROOT / "docs" / "validate.md").read_text()
    return re.search(r"```yaml\n(# \.pre-commit-config\.yaml, local.*?)```", text, flags=re.S).group(1)


def _git(repo: Path, *args, env) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=repo, env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_the_documented_local_hook_blocks_a_bad_asset_and_passes_a_good_one(tmp_path):
    pytest.importorskip("pre_commit", reason="pre-commit is in the test extra: pip install -e '.[test]'")
    repo = tmp_path / "assets"
    repo.mkdir()
    bin_dir = Path(sys.executable).parent  # usdsmile and pre-commit of this environment
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
               PRE_COMMIT_HOME=str(tmp_path / "pre-commit-home"), GIT_AUTHOR_NAME="t",
               GIT_AUTHOR_EMAIL="t@example.com", GIT_COMMITTER_NAME="t", GIT_COMMITTER_EMAIL="t@example.com",
               PYTHONPATH=str(ROOT))
    assert _git(repo, "init", "-q", env=env).returncode == 0
    (repo / ".pre-commit-config.yaml").write_text(_recipe())
    install = subprocess.run([str(bin_dir / "pre-commit"), "install"], cwd=repo, env=env,
                             capture_output=True, text=True, timeout=300)
    assert install.returncode == 0, install.stdout + install.stderr

    shutil.copy(SAMPLES / "villain.usda", repo / "villain.usda")
    _git(repo, "add", ".pre-commit-config.yaml", "villain.usda", env=env)
    good = _git(repo, "commit", "-q", "-m", "good face", env=env)
    assert good.returncode == 0, good.stdout + good.stderr

    shutil.copy(ROOT / "tests" / "data" / "invalid" / "no_default_prim.usda", repo / "broken.usda")
    _git(repo, "add", "broken.usda", env=env)
    bad = _git(repo, "commit", "-q", "-m", "broken face", env=env)
    assert bad.returncode != 0
    assert "error [default-prim] broken.usda" in bad.stdout + bad.stderr
    log = _git(repo, "log", "--oneline", env=env).stdout.splitlines()
    assert len(log) == 1  # the bad commit did not happen


def test_the_shipped_hook_and_the_local_recipe_are_the_same_hook():
    yaml = pytest.importorskip("yaml")
    shipped, = yaml.safe_load((ROOT / ".pre-commit-hooks.yaml").read_text())
    local, = yaml.safe_load(_recipe())["repos"][0]["hooks"]
    for key in ("id", "entry", "files"):
        assert shipped[key] == local[key], key
    assert shipped["language"] == "python" and local["language"] == "system"
