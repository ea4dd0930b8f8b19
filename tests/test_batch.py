"""``usdsmile batch``: many tasks from one JOBS file, resumable, ordered by what they read and write."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from conftest import ROOT, SAMPLES, digest, run_cli

EPOCH = {"SOURCE_DATE_EPOCH": "1765800000"}  # provenance stamps equal across runs: byte-identical outputs

JOBS = """\
defaults:
  smile: knowing
tasks:
  - validate hero.usda
  - transfer hero.usda villain.usda -o out/villain_knowing.usda
  - bake out/villain_knowing.usda --as points -o out/villain_bake.usda
  - validate out/*.usda
"""


def _folder(tmp_path: Path, text: str = JOBS, name: str = "jobs.yaml", faces=("hero", "villain")) -> Path:
    for face in faces:
        shutil.copy(SAMPLES / f"{face}.usda", tmp_path / f"{face}.usda")
    (tmp_path / name).write_text(text)
    return tmp_path / name


def _batch(jobs: Path, *args, env=None):
    return run_cli("batch", jobs, *args, cwd=jobs.parent, env={**EPOCH, **(env or {})})


def _body(proc) -> dict:
    doc = json.loads(proc.stdout)
    assert doc["format"] == "usdsmile.batch" and doc["version"] == 1
    return doc


def _outputs(folder: Path) -> dict[str, str]:
    return {p.name: digest(p) for p in sorted((folder / "out").glob("*"))}


def test_a_batch_runs_its_tasks_in_the_order_their_files_need_and_a_rerun_skips_them(tmp_path):
    jobs = _folder(tmp_path)
    first = _batch(jobs, "-j", "2", "--json", "--junit", tmp_path / "report.xml")
    assert first.returncode == 0, first.stderr
    doc = _body(first)
    assert doc["counts"] == {"ok": 5, "done": 0, "failed": 0, "blocked": 0}
    tasks = {(t["line"], " ".join(t["argv"])): t for t in doc["tasks"]}
    assert ("--smile", "knowing") == tuple(doc["tasks"][1]["argv"][-2:])  # the defaults were applied
    assert len(tasks) == 5 and (7, "validate out/villain_bake.usda") in {(t["line"], " ".join(t["argv"][:2]))
                                                                         for t in doc["tasks"]}
    finished = [" ".join(json.loads(r)["argv"][:2])  # the journal is in the order tasks finished
                for r in (tmp_path / "jobs.yaml.journal").read_text().splitlines()]
    assert finished.index("transfer hero.usda") < finished.index("bake out/villain_knowing.usda") \
        < finished.index("validate out/villain_bake.usda")
    assert sorted(_outputs(tmp_path)) == ["villain_bake.usda", "villain_knowing.usda"]
    assert run_cli("validate", tmp_path / "out").returncode == 0
    junit = ET.parse(tmp_path / "report.xml").getroot()
    assert junit.get("tests") == "5" and junit.get("failures") == "0"
    assert len(list((tmp_path / "jobs.yaml.logs").glob("*.log"))) == 5

    again = _batch(jobs, "-j", "2", "--json")
    assert again.returncode == 0 and _body(again)["counts"] == {"ok": 0, "done": 5, "failed": 0, "blocked": 0}

    # an edited input reruns the tasks that depend on it, and only those
    villain = tmp_path / "villain.usda"
    villain.write_text(villain.read_text() + "\n# edited by hand\n")
    third = _body(_batch(jobs, "-j", "2", "--json"))
    ran = sorted(" ".join(t["argv"][:2]) for t in third["tasks"] if t["status"] == "ok")
    # the transfer reads it; the bake and the validates read layers that sublayer it
    assert "transfer hero.usda" in ran and "validate hero.usda" not in ran
    assert ran == ["bake out/villain_knowing.usda", "transfer hero.usda", "validate out/villain_bake.usda",
                   "validate out/villain_knowing.usda"]


def test_a_layer_a_task_pulls_in_counts_as_its_input(tmp_path):
    """``validate out/v.usda`` reads the villain.usda that out/v.usda sublayers: editing the
    villain reruns it even when no task that writes out/v.usda is in the batch."""
    _folder(tmp_path)
    (tmp_path / "out").mkdir()
    assert run_cli("transfer", tmp_path / "hero.usda", tmp_path / "villain.usda", "--smile", "knowing",
                   "--no-mesh", "-o", tmp_path / "out" / "v.usda").returncode == 0
    jobs = tmp_path / "check.yaml"
    jobs.write_text("tasks:\n  - validate out/v.usda\n")
    assert _body(_batch(jobs, "--json"))["counts"]["ok"] == 1
    record = json.loads((tmp_path / "check.yaml.journal").read_text().splitlines()[-1])
    assert str(tmp_path / "villain.usda") in record["files"]  # the sublayer's digest is kept
    assert _body(_batch(jobs, "--json"))["counts"]["done"] == 1
    villain = tmp_path / "villain.usda"
    villain.write_text(villain.read_text() + "\n# edited by hand\n")
    assert _body(_batch(jobs, "--json"))["counts"] == {"ok": 1, "done": 0, "failed": 0, "blocked": 0}


@pytest.mark.parametrize("text,why", [
    ("tasks:\n  - validate hero.usda\n  - transfrom hero.usda villain.usda --smile knowing\n",
     "line 3: unknown command 'transfrom'"),
    ("tasks:\n  - validate chars/*/face.usda\n", "line 2: 'chars/*/face.usda' matches no file"),
    ("tasks:\n  - validate missing.usda\n", "line 2: validate: missing.usda does not exist and no task writes it"),
    ("tasks:\n  - transfer hero.usda villain.usda --smlie knowing\n", "line 2: transfer: unrecognized arguments: --smlie"),
    ("tasks:\n  - transfer a.usda hero.usda --smile knowing -o b.usda\n"
     "  - transfer b.usda villain.usda --smile knowing -o a.usda\n", "in a cycle: line 2 -> line 3 -> line 2"),
    ("tasks: [\n", "line 2: not valid YAML"),
])
def test_a_bad_jobs_file_is_refused_up_front_naming_the_line_and_nothing_runs(tmp_path, text, why):
    jobs = _folder(tmp_path, text)
    before = {p.name: digest(p) for p in tmp_path.glob("*.usda")}
    proc = _batch(jobs)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "jobs.yaml" in lines[0] and why in lines[0], proc.stderr
    assert {p.name: digest(p) for p in tmp_path.glob("*.usda")} == before
    assert not (tmp_path / "jobs.yaml.journal").exists() and not (tmp_path / "jobs.yaml.logs").exists()


def test_a_failing_task_is_reported_retried_and_the_others_go_on(tmp_path):
    text = ("command\n"
            "transfer hero.usda villain.usda --smile warm -o out/warm.usda\n"
            "bake out/warm.usda --smile warm -o out/warm_bake.usda\n"
            "transfer hero.usda villain.usda --smile knowing -o out/knowing.usda\n")
    jobs = _folder(tmp_path, text, name="jobs.csv")
    proc = _batch(jobs, "-j", "2", "--retry", "1", "--json")
    assert proc.returncode == 1
    by = {t["line"]: t for t in _body(proc)["tasks"]}
    assert by[2]["status"] == "failed" and by[2]["attempts"] == 2 and "warm" in by[2]["message"]
    assert by[3]["status"] == "blocked" and "line 2 failed" in by[3]["message"]
    assert by[4]["status"] == "ok" and (tmp_path / "out" / "knowing.usda").exists()
    text_report = _batch(jobs, "-j", "1")
    assert "FAILED  line 2" in text_report.stdout and "BLOCKED line 3" in text_report.stdout
    assert "1 done before" in text_report.stdout  # the good transfer is not redone


def test_jobs_from_standard_input_as_json_with_a_glob_over_existing_files(tmp_path):
    _folder(tmp_path, "", faces=("hero", "villain"))
    jobs = json.dumps({"tasks": [["validate", "*.usda"]]})
    env = dict(os.environ, PYTHONPATH=str(ROOT), **EPOCH)
    proc = subprocess.run([sys.executable, "-m", "usdsmile", "batch", "-", "--json", "--journal",
                           str(tmp_path / "j.journal")], input=jobs, text=True, capture_output=True,
                          cwd=tmp_path, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert [t["argv"] for t in _body(proc)["tasks"]] == [["validate", "hero.usda"], ["validate", "villain.usda"]]


def test_a_batch_on_the_multi_part_ict_face(tmp_path):
    for name in ("ict_face.usda", "ict_face_arkit.usdc"):  # the face and its blend-shape sublayer
        shutil.copy(SAMPLES / name, tmp_path / name)
    jobs = _folder(tmp_path, "tasks:\n  - transfer hero.usda ict_face.usda --smile knowing -o out/ict.usda\n"
                             "  - validate out/ict.usda --strict\n", faces=("hero",))
    proc = _batch(jobs, "--json")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert _body(proc)["counts"]["ok"] == 2


def _run_until(jobs: Path, finished: int) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT), **EPOCH)
    proc = subprocess.Popen([sys.executable, "-m", "usdsmile", "batch", str(jobs), "-j", "1"], cwd=jobs.parent,
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    journal = Path(str(jobs) + ".journal")
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.exists() and len(journal.read_text().splitlines()) >= finished:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the batch ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)


def test_a_batch_killed_halfway_loses_no_finished_task_and_ends_as_an_uninterrupted_one(tmp_path):
    lines = "\n".join(f"  - transfer hero.usda villain.usda --smile knowing --no-mesh -o out/v{i}.usda"
                      for i in range(6))
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    whole.mkdir(), killed.mkdir()
    assert _batch(_folder(whole, "tasks:\n" + lines + "\n"), "-j", "1").returncode == 0
    jobs = _folder(killed, "tasks:\n" + lines + "\n")
    _run_until(jobs, finished=2)
    done_first = [json.loads(r)["key"] for r in Path(str(jobs) + ".journal").read_text().splitlines()]
    assert 2 <= len(done_first) < 6
    rerun = _body(_batch(jobs, "-j", "1", "--json"))
    assert rerun["counts"]["done"] == len(done_first) and rerun["counts"]["failed"] == 0
    keys = [json.loads(r)["key"] for r in Path(str(jobs) + ".journal").read_text().splitlines()]
    assert all(keys.count(k) == 1 for k in done_first)  # no finished task ran twice
    assert _outputs(killed) == _outputs(whole) and len(_outputs(whole)) == 6
    assert not [p for p in (killed / "out").iterdir() if ".usdsmile-tmp-" in p.name]


def test_a_batch_stopped_by_sigterm_stops_its_tasks_leaves_no_temporary_and_resumes(tmp_path):
    lines = "\n".join(f"  - transfer hero.usda villain.usda --smile knowing -o out/v{i}.usda" for i in range(8))
    jobs = _folder(tmp_path, "tasks:\n" + lines + "\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT), **EPOCH)
    proc = subprocess.Popen([sys.executable, "-m", "usdsmile", "batch", str(jobs), "-j", "2"], cwd=tmp_path,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = Path(str(jobs) + ".journal")
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None and not journal.exists():
        time.sleep(0.05)
    assert proc.poll() is None, "the batch ended before it could be stopped"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "terminated (SIGTERM)" in err.strip().splitlines()[-1]
    assert not [p for p in tmp_path.rglob("*") if ".usdsmile-tmp-" in p.name]
    finished = len(journal.read_text().splitlines())
    assert 1 <= finished < 8
    rerun = _body(_batch(jobs, "-j", "2", "--json"))
    assert rerun["counts"] == {"ok": 8 - finished, "done": finished, "failed": 0, "blocked": 0}


def test_the_batch_knows_what_every_command_writes(tmp_path):
    from usdsmile.batch import jobs as jobsfile, plan

    _folder(tmp_path, "", faces=("hero",))
    (tmp_path / "robot.yaml").write_text("x")
    lines = ["bake hero.usda --smile knowing --as trajectory --calibration robot.yaml -o out/traj",
             "solve hero.usda --smile knowing",
             "export hero.usda -o out/hero.glb",
             "inspect hero.usda --html out/hero.html",
             "upgrade hero.usda -o out/up.usda"]
    entries = [jobsfile.Entry(i + 1, line.split()) for i, line in enumerate(lines)]
    tasks = plan.plan(entries, [], tmp_path, "jobs.yaml")
    rel = [[os.path.relpath(p, tmp_path) for p in t.writes] for t in tasks]
    assert rel == [["out/traj.json", "out/traj.joint_trajectory.json", "out/traj.rosbag2"],
                   ["hero.knowing.arkit.json", "hero.knowing.arkit.usda", "hero.knowing.arkit.csv"],
                   ["out/hero.glb"], ["out/hero.html"], ["out/up.usda"]]
    assert str(tmp_path / "robot.yaml") in tasks[0].reads



def test_a_task_whose_open_times_out_is_reported_as_such_and_costs_its_neighbours_nothing(tmp_path):
    """The open-timeout guard ends the worker process (exit 124): the task says so in its own
    words, and the tasks the dead worker took down with it (running beside it, or waiting in the
    pool) run again instead of failing as 'the worker running it failed'."""
    jobs = _folder(tmp_path, "tasks:\n  - validate hero.usda\n  - validate villain.usda\n  - validate hero.usda --strict\n")
    proc = _batch(jobs, "-j", "2", "--json", env={"USDSMILE_OPEN_TIMEOUT": "0.000001"})
    assert proc.returncode == 1
    doc = _body(proc)
    assert doc["counts"] == {"ok": 0, "done": 0, "failed": 3, "blocked": 0}
    for task in doc["tasks"]:
        assert task["exit"] == 124, task
        assert "opening the stage did not finish within 1e-06 s" in task["message"], task
        assert task["attempts"] == 1
    again = _body(_batch(jobs, "-j", "2", "--json"))  # without the limit: nothing was lost
    assert again["counts"] == {"ok": 3, "done": 0, "failed": 0, "blocked": 0}
