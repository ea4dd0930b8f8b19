"""Shared fixtures: the bundled samples, copies of them, bare (unrigged) face assets."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
# sample-building code (samplefaces) lives beside the samples, outside the installed package
if str(SAMPLES) not in sys.path:
    sys.path.insert(0, str(SAMPLES))

os.environ.setdefault("USDSMILE_CACHE_DIR", str(Path(os.environ.get("TMPDIR", "/tmp")) / "usdsmile-test-cache"))


@pytest.fixture(scope="session")
def samples() -> Path:
    return SAMPLES


@pytest.fixture
def hero(tmp_path) -> Path:
    """A writable copy of samples/hero.usda."""
    dst = tmp_path / "hero.usda"
    shutil.copy(SAMPLES / "hero.usda", dst)
    return dst


@pytest.fixture
def villain(tmp_path) -> Path:
    dst = tmp_path / "villain.usda"
    shutil.copy(SAMPLES / "villain.usda", dst)
    return dst


@pytest.fixture(scope="session")
def canonical_face():
    import samplefaces

    return samplefaces.canonical_face(1)


@pytest.fixture
def bare_face(tmp_path, canonical_face) -> Path:
    """A face asset with a mesh (/Face/Face) and no rig, Y-up centimetres."""
    import samplefaces

    path = tmp_path / "bare.usda"
    samplefaces.write_face_asset(path, canonical_face, name="Face", rig=False)
    return path


def run_cli(*args, cwd=None, env=None) -> subprocess.CompletedProcess:
    """``usdsmile ARGS`` in a subprocess (the real entry point, nothing shared)."""
    full_env = dict(os.environ, **(env or {}))
    full_env["PYTHONPATH"] = os.pathsep.join([str(ROOT), full_env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "usdsmile", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, env=full_env, timeout=600)


def digest(path: Path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
