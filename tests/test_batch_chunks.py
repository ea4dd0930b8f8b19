"""The local pool sends tasks in chunks, and the worker journals each task as it finishes:
a worker killed mid-chunk (the OOM killer, a stray ``kill -9``) loses none of the chunk's
finished tasks, and the rest run again on a new worker."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from conftest import ROOT, SAMPLES


def test_chunks_shrink_as_the_ready_tasks_run_out():
    from usdsmile.batch.engines import MAX_CHUNK, chunks

    got = chunks(list(range(1000)), 2)
    assert [n for c in got for n in c] == list(range(1000))  # every task once, in order
    sizes = [len(c) for c in got]
    assert sizes[0] == MAX_CHUNK and sizes[-7:] == [1] * 7  # big first, single tasks last
    assert sizes == sorted(sizes, reverse=True)
    assert chunks([1, 2, 3], 2) == [[1], [2], [3]]  # few tasks: one a message, both workers busy
    assert chunks([5, 6, 7, 8], 1, chunked=False) == [[5], [6], [7], [8]]  # Dask: one task a Dask task
    assert chunks([], 4) == []


def _workers(pid: int) -> list[int]:
    """The pool's worker processes of batch ``pid`` (not multiprocessing's resource tracker)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            cmd = Path(f"/proc/{entry}/cmdline").read_bytes()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid and b"spawn_main" in cmd:
            out.append(int(entry))
    return out


def test_a_worker_killed_mid_chunk_loses_no_finished_task(tmp_path):
    count = 240
    (tmp_path / "faces").mkdir()
    for i in range(count):
        shutil.copy(SAMPLES / "hero.usda", tmp_path / "faces" / f"face{i:03d}.usda")
    jobs = tmp_path / "jobs.yaml"
    jobs.write_text("tasks:\n  - validate faces/face*.usda\n")
    journal = Path(str(jobs) + ".journal")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "usdsmile", "batch", str(jobs), "-j", "1", "--json"],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = None
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        lines = len(journal.read_text().splitlines()) if journal.exists() else 0
        if lines >= 20:  # the first chunks (16 tasks each) are done and the worker is inside another
            workers = _workers(proc.pid)
            if workers:
                killed = lines
                os.kill(workers[0], signal.SIGKILL)
                break
        time.sleep(0.005)
    out, err = proc.communicate(timeout=240)
    assert killed is not None, "the batch ended before its worker could be killed"
    assert proc.returncode == 0, err
    doc = json.loads(out)
    assert doc["counts"] == {"ok": count, "done": 0, "failed": 0, "blocked": 0}
    records = [json.loads(r) for r in journal.read_text().splitlines()]
    keys = [r["key"] for r in records]
    assert len(keys) == count and len(set(keys)) == count  # no finished task ran (or was journaled) twice
    assert {t["attempts"] for t in doc["tasks"]} == {1}  # the task the worker died in was not its attempt
    again = json.loads(subprocess.run([sys.executable, "-m", "usdsmile", "batch", str(jobs), "--json"],
                                      cwd=tmp_path, env=env, capture_output=True, text=True).stdout)
    assert again["counts"] == {"ok": 0, "done": count, "failed": 0, "blocked": 0}


def test_the_pool_gives_each_worker_its_share_of_the_cpus_and_keeps_usds_banner_off(tmp_path, monkeypatch):
    from usdsmile.batch.engines import _worker_env
    from usdsmile.batch.run import default_jobs

    monkeypatch.delenv("PXR_WORK_THREAD_LIMIT", raising=False)
    with _worker_env(2):
        assert os.environ["PXR_WORK_THREAD_LIMIT"] == str(max(1, default_jobs() // 2))
    assert "PXR_WORK_THREAD_LIMIT" not in os.environ  # the batch process's own is untouched
    with _worker_env(1):  # one worker: USD's own default (all CPUs)
        assert "PXR_WORK_THREAD_LIMIT" not in os.environ
    monkeypatch.setenv("PXR_WORK_THREAD_LIMIT", "3")
    with _worker_env(2):  # the user's limit stands
        assert os.environ["PXR_WORK_THREAD_LIMIT"] == "3"
    monkeypatch.delenv("PXR_WORK_THREAD_LIMIT")
    for face in ("hero", "villain"):
        shutil.copy(SAMPLES / f"{face}.usda", tmp_path / f"{face}.usda")
    jobs = tmp_path / "jobs.yaml"
    jobs.write_text("tasks:\n  - validate hero.usda\n  - validate villain.usda\n")
    env = {k: v for k, v in os.environ.items() if k != "PXR_WORK_THREAD_LIMIT"}
    proc = subprocess.run([sys.executable, "-m", "usdsmile", "batch", str(jobs), "-j", "2"], cwd=tmp_path,
                          env=dict(env, PYTHONPATH=str(ROOT)), capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "PXR_WORK_THREAD_LIMIT" not in proc.stderr and "####" not in proc.stderr, proc.stderr
    assert "2 ran ok" in proc.stdout
