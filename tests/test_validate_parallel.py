"""validate --jobs: worker processes give the same report as one process."""

from __future__ import annotations

import json
import shutil

from conftest import ROOT, run_cli


def test_parallel_validation_reports_exactly_what_one_process_does(tmp_path):
    data = ROOT / "tests" / "data"
    for i, src in enumerate(sorted((data / "valid").glob("*.usda")) + sorted((data / "invalid").glob("*.usda"))[:9]):
        shutil.copy(src, tmp_path / f"{i:02d}_{src.name}")
    one = run_cli("validate", tmp_path, "--json", "--jobs", "1")
    two = run_cli("validate", tmp_path, "--json", "--jobs", "2")
    assert one.returncode == two.returncode == 1
    a, b = json.loads(one.stdout), json.loads(two.stdout)
    assert a["assets"] == b["assets"] and a["summary"] == b["summary"]


def test_negative_jobs_is_a_usage_error(tmp_path):
    assert run_cli("validate", tmp_path, "--jobs", "-1").returncode == 2
