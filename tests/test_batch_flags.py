"""``usdsmile batch``'s flags that the other batch tests leave out: --check, --force,
--log-dir, --format, the glob's {stem}/{name} words and --dask local, each in a real batch
run in a subprocess on copies of the samples."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from conftest import SAMPLES, digest, run_cli

EPOCH = {"SOURCE_DATE_EPOCH": "1765800000"}


def folder(tmp_path: Path, jobs_text: str, name: str) -> Path:
    faces = tmp_path / "faces"
    faces.mkdir()
    for face in ("hero", "villain"):
        shutil.copy(SAMPLES / f"{face}.usda", faces / f"{face}.usda")
    shutil.copy(SAMPLES / "villain.usda", faces / "villain2.usda")
    (tmp_path / name).write_text(jobs_text)
    return tmp_path / name


def batch(jobs: Path, *args):
    return run_cli("batch", jobs, *args, cwd=jobs.parent, env=EPOCH)


GLOB = """\
tasks:
  - transfer faces/hero.usda faces/villain*.usda --smile knowing -o out/{stem}_knowing.usda
  - validate out/{name}
"""


def test_check_prints_the_plan_in_order_and_runs_nothing(tmp_path):
    jobs = folder(tmp_path, "tasks:\n  - transfer faces/hero.usda faces/villain.usda --smile knowing -o out/v.usda\n"
                  "  - validate out/v.usda\n", "jobs.yaml")
    before = sorted(p.name for p in tmp_path.rglob("*"))
    proc = batch(jobs, "--check")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert len(lines) == 2 and lines[0].startswith("#1 ") and lines[1].startswith("#2 ")
    assert "transfer faces/hero.usda faces/villain.usda" in lines[0] and lines[1].endswith("(after #1)")
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # no output, no journal, no logs


def test_a_glob_fills_stem_and_name_and_force_runs_everything_again(tmp_path):
    jobs = folder(tmp_path, GLOB.replace("out/{name}", "out/*_knowing.usda"), "jobs.yaml")
    first = batch(jobs, "-j", "2", "--json")
    assert first.returncode == 0, first.stderr
    doc = json.loads(first.stdout)
    # one transfer per face the glob matched, and the second glob matches what they write
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["villain2_knowing.usda", "villain_knowing.usda"]
    assert [t["argv"][1] for t in doc["tasks"] if t["argv"][0] == "validate"] == [
        "out/villain2_knowing.usda", "out/villain_knowing.usda"]
    assert doc["counts"]["ok"] == 4
    outputs = {p.name: digest(p) for p in (tmp_path / "out").iterdir()}
    again = json.loads(batch(jobs, "--json").stdout)
    assert again["counts"] == {"ok": 0, "done": 4, "failed": 0, "blocked": 0}
    forced = batch(jobs, "--json", "--force")
    assert forced.returncode == 0, forced.stderr
    assert json.loads(forced.stdout)["counts"] == {"ok": 4, "done": 0, "failed": 0, "blocked": 0}
    assert {p.name: digest(p) for p in (tmp_path / "out").iterdir()} == outputs  # the same bytes


def test_an_unknown_word_in_a_glob_task_is_refused_up_front(tmp_path):
    jobs = folder(tmp_path, GLOB.replace("{stem}", "{stemm}"), "jobs.yaml")
    proc = batch(jobs)
    assert proc.returncode != 0
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and "line 2" in err[0] and "{stem}, {name} and {parent}" in err[0], err
    assert not (tmp_path / "out").exists()


def test_log_dir_holds_one_log_a_task(tmp_path):
    jobs = folder(tmp_path, "tasks:\n  - validate faces/hero.usda\n  - validate faces/villain.usda\n", "jobs.yaml")
    logs = tmp_path / "elsewhere" / "logs"
    proc = batch(jobs, "--log-dir", logs)
    assert proc.returncode == 0, proc.stderr
    written = sorted(logs.iterdir())
    assert len(written) == 2 and all(p.stat().st_size > 0 for p in written)
    assert any("hero.usda" in p.read_text() for p in written)
    assert not (tmp_path / "jobs.logs").exists()


@pytest.mark.parametrize("fmt, text", [
    ("json", json.dumps({"tasks": ["validate faces/hero.usda", ["validate", "faces/villain.usda"]]})),
    ("csv", "command\nvalidate faces/hero.usda\n# a comment\nvalidate,faces/villain.usda\n"),
])
def test_format_reads_a_jobs_file_whatever_its_name(tmp_path, fmt, text):
    jobs = folder(tmp_path, text, "tasks.txt")
    proc = batch(jobs, "--format", fmt, "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["counts"]["ok"] == 2
    assert [t["argv"][-1] for t in doc["tasks"]] == ["faces/hero.usda", "faces/villain.usda"]


def test_dask_local_gives_the_local_pools_outputs(tmp_path):
    pytest.importorskip("distributed")
    text = GLOB.replace("out/{name}", "out/*_knowing.usda")
    runs = {}
    for engine in ("pool", "dask"):
        jobs = folder(tmp_path / engine, text, "jobs.yaml") if (tmp_path / engine).mkdir() is None else None
        args = ["-j", "2", "--json"] + (["--dask", "local"] if engine == "dask" else [])
        proc = batch(jobs, *args)
        assert proc.returncode == 0, proc.stderr
        doc = json.loads(proc.stdout)
        runs[engine] = ({p.name: digest(p) for p in (tmp_path / engine / "out").iterdir()},
                        [(t["line"], t["argv"], t["status"]) for t in doc["tasks"]])
    assert runs["dask"] == runs["pool"]


def test_retry_with_openjd_is_refused_and_writes_no_bundle(tmp_path):
    jobs = folder(tmp_path, "tasks:\n  - validate faces/hero.usda\n", "jobs.yaml")
    proc = batch(jobs, "--openjd", tmp_path / "bundle", "--retry", "2")
    assert proc.returncode == 2
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and "--retry goes with" in err[0], err
    assert not (tmp_path / "bundle").exists()
    assert batch(jobs, "--openjd", tmp_path / "bundle").returncode == 0  # without --retry: the bundle
    assert (tmp_path / "bundle" / "template.yaml").is_file()
