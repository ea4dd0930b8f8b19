"""The bad-input battery (tests/battery.py) through every command, in-process.

For each case: exit 1 or 2, one clear line and no traceback or "internal error",
every input file byte-identical afterwards, no case over 60 s, and anything a
case wrote with exit 0 passes ``usdsmile validate``. A small sample also runs
through the real entry point in a subprocess.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import time
from pathlib import Path

import pytest
from battery import all_cases, tolerated
from conftest import run_cli

from usdsmile.cli import main

CASES = all_cases()
# cases whose remaining fault is file safety (issue 11, branch `mend`), not input checking
MEND: dict[str, str] = {}
USD = (".usd", ".usda", ".usdc", ".usdz")
COUNT = {"cases": 0, "exit1": 0, "exit2": 0}


def _hashes(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir() if p.is_file()}


def _run(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def check_case(folder: Path, setup, may_succeed: bool = False) -> None:
    argv = setup(folder)
    before = _hashes(folder)
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        t0 = time.perf_counter()
        code, out, err = _run(argv)
        elapsed = time.perf_counter() - t0
        after = _hashes(folder)
        written = sorted(set(after) - set(before))
        validations = {name: _run(["validate", name]) for name in written
                       if code == 0 and name.endswith(USD)}
    finally:
        os.chdir(cwd)
    COUNT["cases"] += 1
    COUNT[f"exit{code}"] = COUNT.get(f"exit{code}", 0) + 1
    assert elapsed < 60, f"took {elapsed:.0f} s"
    assert "Traceback" not in err and "internal error" not in err, err
    assert ".usdsmile-tmp-" not in err + out, f"a message names a temporary file: {err}"
    changed = [name for name, digest in before.items() if after.get(name) != digest]
    assert not changed, f"inputs changed: {changed}"
    for name, (vcode, vout, verr) in validations.items():
        assert vcode == 0, f"exit 0 wrote {name}, which fails validate:\n{vout}{verr}"
    if may_succeed and code == 0:
        return
    assert code in (1, 2), f"exit {code} on a bad input; stdout: {out[-500:]} stderr: {err[-500:]}"
    said = [l for l in (err + out).splitlines() if l.startswith("usdsmile") or "usage:" in l]
    assert said, f"no error line: {err!r} {out[-300:]!r}"


@pytest.mark.parametrize("case", [
    pytest.param(setup, id=name, marks=[pytest.mark.xfail(strict=False, reason=MEND[name])] if name in MEND else [])
    for name, setup in CASES])
def test_bad_input(case, tmp_path, request):
    check_case(tmp_path, case, may_succeed=tolerated(request.node.callspec.id))


def test_the_battery_is_large_and_covers_every_command():
    assert len(CASES) >= 300
    commands = {name.split("-")[0].split("_")[0] for name, _ in CASES} | {
        name.split("-")[1].split("_")[0] for name, _ in CASES if name.startswith("flags-")}
    for command in ("catalogue", "author", "measure", "transfer", "validate", "bake", "inspect", "schema"):
        assert command in commands, command


SAMPLE = ["transfer_into-points_nan", "bake-set_rotation_nan", "author-json_huge_int", "validate-usdc-truncated_half",
          "measure_posed-t4_rotation_nan", "flags-author_long_name", "flags-bake_onset_huge"]


@pytest.mark.parametrize("name", SAMPLE)
def test_a_sample_through_the_real_entry_point(name, tmp_path):
    setup = dict(CASES)[name]
    argv = setup(tmp_path)
    before = _hashes(tmp_path)
    proc = run_cli(*argv, cwd=tmp_path)
    assert proc.returncode in (1, 2), proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr, proc.stderr
    assert _hashes(tmp_path) == before or proc.returncode == 0
