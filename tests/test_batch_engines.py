"""The same batch on three engines: the local pool, a Dask cluster, an OpenJD farm run.

The Dask cluster is real (``dask scheduler`` and two ``dask worker`` processes on
127.0.0.1); the farm run is OpenJD's own runtime (``openjd run`` from openjd-cli) on the
bundle ``usdsmile batch --openjd`` writes. Outputs must be byte-identical and the reports
equal but for timings and the engine's name.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, SAMPLES, digest, run_cli

EPOCH = {"SOURCE_DATE_EPOCH": "1765800000"}
JOBS = """\
defaults:
  smile: knowing
tasks:
  - transfer hero.usda villain.usda -o out/villain_knowing.usda
  - bake out/villain_knowing.usda --as points -o out/villain_bake.usda
  - bake out/villain_knowing.usda --as keypoints -o out/villain_tracks
  - validate out/*.usda
  - validate hero.usda
"""


def _folder(path: Path) -> Path:
    path.mkdir()
    for face in ("hero", "villain"):
        shutil.copy(SAMPLES / f"{face}.usda", path / f"{face}.usda")
    (path / "jobs.yaml").write_text(JOBS)
    return path / "jobs.yaml"


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT), **EPOCH)


def _comparable(doc: dict) -> list[dict]:
    """Each task's report without its timing; its files' digests without the folder's name."""
    return [{**{k: v for k, v in t.items() if k not in ("seconds", "files")},
             "digests": sorted(v or "" for v in t["files"].values())} for t in doc["tasks"]]


def _outputs(folder: Path) -> dict[str, str]:
    return {p.name: digest(p) for p in sorted((folder / "out").glob("*"))}


def _report(proc) -> dict:
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(proc.stdout)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_cluster(tmp_path):
    pytest.importorskip("distributed")
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    port = _free_port()
    logs = open(tmp_path / "dask.log", "w")
    procs = [subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0"],
                              env=_env(), cwd=tmp_path, stdout=logs, stderr=logs)]
    address = f"tcp://127.0.0.1:{port}"
    for i in range(2):
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                       "--nthreads", "1", "--nworkers", "1", "--dashboard-address", ":0",
                                       "--local-directory", str(tmp_path / f"w{i}")],
                                      env=_env(), cwd=tmp_path, stdout=logs, stderr=logs))
    from distributed import Client

    with Client(address, timeout=60) as client:
        client.wait_for_workers(2, timeout=120)
    try:
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()
        logs.close()


def test_local_dask_and_openjd_give_the_same_outputs_and_report(tmp_path, dask_cluster):
    local = _folder(tmp_path / "local")
    local_doc = _report(run_cli("batch", local, "-j", "2", "--json", cwd=local.parent, env=EPOCH))

    on_dask = _folder(tmp_path / "dask")
    start = time.monotonic()
    dask_doc = _report(run_cli("batch", on_dask, "--dask", dask_cluster, "--json", cwd=on_dask.parent, env=EPOCH))
    assert time.monotonic() - start < 300
    assert dask_doc["engine"] == f"dask {dask_cluster}" and local_doc["engine"].startswith("local")

    farm = _folder(tmp_path / "farm")
    wrote = run_cli("batch", farm, "--openjd", tmp_path / "bundle", "--chunk-size", "2", cwd=farm.parent, env=EPOCH)
    assert wrote.returncode == 0, wrote.stderr
    template = tmp_path / "bundle" / "template.yaml"
    openjd = shutil.which("openjd", path=os.path.dirname(sys.executable)) or shutil.which("openjd")
    assert openjd, "openjd-cli is part of the test set-up (pyproject's test extra)"
    check = subprocess.run([openjd, "check", str(template)], capture_output=True, text=True, env=_env())
    assert check.returncode == 0, check.stdout + check.stderr
    steps = list(json.loads((tmp_path / "bundle" / "plan.json").read_text())["steps"])
    assert steps == ["d0-transfer", "d0-validate", "d1-bake", "d1-validate", "d2-validate"]
    ran = subprocess.run([openjd, "run", str(template), "--step", "summary", "--run-dependencies",
                          "-p", f"Python={sys.executable}"], capture_output=True, text=True, env=_env(),
                         cwd=farm.parent, timeout=600)
    assert ran.returncode == 0, ran.stdout[-3000:] + ran.stderr[-3000:]
    assert "6 tasks: 6 ran ok" in ran.stdout
    farm_doc = _report(run_cli("batch", "--report-plan", tmp_path / "bundle" / "plan.json", "--json",
                               cwd=farm.parent, env=EPOCH))

    assert _outputs(local.parent) == _outputs(on_dask.parent) == _outputs(farm.parent)
    assert len(_outputs(local.parent)) == 4  # two layers, the tracks' JSON and CSV
    assert _comparable(local_doc) == _comparable(dask_doc) == _comparable(farm_doc)
