"""Nothing lost: SIGKILL mid-write, concurrent writers, fuzzed inputs, a full disk."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time

from conftest import ROOT, SAMPLES, digest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from usdsmile.core import keypoints_io
from usdsmile.core.errors import UsdSmileError
from usdsmile.usd import usdio

ENV = dict(os.environ, PYTHONPATH=str(ROOT))


def _transfer_cmd(src, dst, smile="knowing", *extra):
    return [sys.executable, "-m", "usdsmile", "transfer", str(src), str(dst), "--smile", smile, *extra]


def _working_copies(target) -> list:
    return [p for p in target.parent.iterdir() if p.name.startswith(f".{target.stem}.")]


def _kill_when(proc, ready, timeout=120.0) -> bool:
    """SIGKILL ``proc`` as soon as ``ready()`` holds; False if it exited first."""
    deadline = time.monotonic() + timeout
    while not ready():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            proc.wait()
            return False
        time.sleep(0.001)
    alive = proc.poll() is None
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return alive


def test_sigkill_during_an_in_place_transfer_never_leaves_a_partial_file(hero, villain):
    """Kills scheduled by what the process has done, not by a timed run: at once, as soon as
    its working copy beside the asset exists, once the copy is whole; then an unkilled run."""
    original = villain.read_bytes()
    size = len(original)
    moments = {
        "at once": lambda: True,
        "working copy made": lambda: bool(_working_copies(villain)),
        "copy whole": lambda: any(p.stat().st_size >= size for p in _working_copies(villain)
                                  if p.exists()),
    }
    mid_edit_originals = 0
    for name, ready in list(moments.items()) * 3:
        for stale in _working_copies(villain):  # a killed process cannot clean up after itself
            stale.unlink()
        proc = subprocess.Popen(_transfer_cmd(hero, villain), env=ENV, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        killed_mid_run = _kill_when(proc, ready)
        data = villain.read_bytes()
        if data == original:
            mid_edit_originals += killed_mid_run and name != "at once"
            continue
        # the rename happened before the kill: the new file must be whole, with the smile
        assert "knowing" in usdio.read_rig(usdio.open_stage(villain)).smiles, name
        villain.write_bytes(original)
    assert mid_edit_originals >= 3  # kills did land mid-edit, and left the asset as it was
    for stale in _working_copies(villain):
        stale.unlink()
    proc = subprocess.run(_transfer_cmd(hero, villain), env=ENV, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert villain.read_bytes() != original and "knowing" in usdio.read_rig(usdio.open_stage(villain)).smiles
    assert _working_copies(villain) == []  # a run that finishes leaves nothing beside the asset


def test_two_transfers_into_one_target_at_once_leave_one_complete(hero, villain):
    procs = [subprocess.Popen(_transfer_cmd(hero, villain, smile), env=ENV, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for smile in ("knowing", "paper_table4")]
    codes = [p.wait(timeout=300) for p in procs]
    assert codes == [0, 0], [p.stderr.read() for p in procs]
    rig = usdio.read_rig(usdio.open_stage(villain))
    assert set(rig.smiles) & {"knowing", "paper_table4"}
    for name in rig.smiles:
        s = rig.smiles[name]
        assert len(s.labels) == 20 and s.smiling is not None and len(s.smiling) == 20
    leftovers = [p for p in villain.parent.iterdir() if p.name.startswith(".villain.")]
    assert leftovers == []


FUZZ_COUNT = {"readers": 0, "assets": 0}


@settings(max_examples=400, deadline=2000, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(
    st.text(max_size=400),
    st.builds(lambda rows: "label,x,y,z\n" + "\n".join(rows), st.lists(st.text(max_size=40), max_size=25)),
    st.builds(lambda rows: "label,X0,Y0,Z0,X1,Y1,Z1\n" + "\n".join(",".join(r) for r in rows),
              st.lists(st.lists(st.sampled_from(["LA", "J", "Rotate", "1", "-0", "nan", "1e400", "", "x", "0"]),
                                min_size=0, max_size=8), max_size=25)),
    st.builds(lambda d: __import__("json").dumps(d), st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
        lambda kids: st.lists(kids, max_size=4) | st.dictionaries(
            st.sampled_from(["keypoints", "LA", "LH", "vertex", "position", "rotation", "rotation_order", "K"]),
            kids, max_size=5), max_leaves=20)),
), st.sampled_from(["json", "csv"]))
def _fuzz_keypoint_file(text, kind):
    FUZZ_COUNT["readers"] += 1
    parse = keypoints_io.parse_json if kind == "json" else keypoints_io.parse_csv
    try:
        table = parse(text, file=f"fuzz.{kind}")
    except UsdSmileError as exc:
        assert str(exc).startswith(f"fuzz.{kind}")
        assert "\n" not in str(exc)
    else:
        assert table.labels


def test_fuzzed_keypoint_files_give_a_table_or_a_clear_error():
    before = FUZZ_COUNT["readers"]
    _fuzz_keypoint_file()
    assert FUZZ_COUNT["readers"] - before >= 400  # the cases really ran (counted here, not by another test)


_HERO_LINES = (SAMPLES / "hero.usda").read_text().splitlines()
_MUTABLE = [i for i, l in enumerate(_HERO_LINES) if len(l) < 400]


@settings(max_examples=60, deadline=10000, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@given(mutations=st.lists(st.tuples(st.sampled_from(_MUTABLE), st.sampled_from(
    ["delete", "nan", "huge", "garbage", "truncate", "dup", "type"])), min_size=1, max_size=4),
    seed=st.integers(0, 10_000))
def _mutated_sample(tmp_path_factory, mutations, seed):
    FUZZ_COUNT["assets"] += 1
    lines = list(_HERO_LINES)
    rng = random.Random(seed)
    for index, how in mutations:
        if index >= len(lines):
            continue
        line = lines[index]
        if how == "delete":
            lines[index] = ""
        elif how == "nan":
            lines[index] = line.replace("1", "nan", 1)
        elif how == "huge":
            lines[index] = line.replace("0.", "1e300", 1)
        elif how == "garbage":
            lines[index] = line[: rng.randrange(len(line) + 1)] + "%$#@{"
        elif how == "truncate":
            lines = lines[:index]
            break
        elif how == "dup":
            lines.insert(index, line)
        elif how == "type":
            lines[index] = line.replace("SmileKeyPoint", "SmileKeyPointX").replace("Mesh", "Cube")
    folder = tmp_path_factory.mktemp("mut")
    asset = folder / "mutant.usda"
    asset.write_text("\n".join(lines))
    before = digest(asset)
    from usdsmile.transfer import transfer
    from usdsmile.validate import runner as validation

    report = validation.validate_paths([str(asset)])
    findings = [f for r in report.assets for f in r.findings]
    crashed = [str(f) for f in findings if "internal error" in f.message]
    assert not crashed  # a rule that crashes on the mutant is a bug (the runner would hide it)
    try:
        transfer(SAMPLES / "hero.usda", asset, "knowing", out=folder / "out.usda", mesh=False)
    except UsdSmileError as exc:
        assert "\n" not in str(exc)
    assert digest(asset) == before  # never written
    assert digest(asset) == before


def test_mutated_samples_never_crash_never_write(tmp_path_factory, capsys):
    before = FUZZ_COUNT["assets"]
    _mutated_sample(tmp_path_factory)
    ran = FUZZ_COUNT["assets"] - before
    with capsys.disabled():
        print(f"\nfuzz cases: {FUZZ_COUNT['readers']} key-point files, {ran} mutated assets")
    assert ran >= 60


def test_a_full_disk_is_a_clear_error_and_the_original_stays(hero, villain, monkeypatch, capsys):
    import errno
    import shutil

    from usdsmile.cli import main

    original = villain.read_bytes()

    def no_space(src, dst, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(shutil, "copyfile", no_space)
    assert main(["transfer", str(hero), str(villain), "--smile", "knowing"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.endswith("villain.usda: could not write: No space left on device")
    assert villain.read_bytes() == original
    assert [p for p in villain.parent.iterdir() if p.name.startswith(".villain.")] == []


def test_relative_asset_paths_stay_relative_after_edits(hero, villain, tmp_path):
    from pxr import Sdf

    (tmp_path / "tex").mkdir()
    (tmp_path / "tex" / "skin.png").write_bytes(b"\x89PNG")
    layer = Sdf.Layer.FindOrOpen(str(villain))
    prim = layer.GetPrimAtPath("/Villain/Face")
    attr = Sdf.AttributeSpec(prim, "primvars:skinTexture", Sdf.ValueTypeNames.Asset)
    attr.default = Sdf.AssetPath("./tex/skin.png")
    layer.Save()
    from usdsmile.transfer import transfer

    transfer(hero, villain, "knowing", mesh=False)
    transfer(hero, villain, "paper_table4", mesh=False, out=tmp_path / "over.usda")
    text = villain.read_text()
    assert "@./tex/skin.png@" in text
    assert "@./villain.usda@" in (tmp_path / "over.usda").read_text()


def test_ctrl_c_mid_transfer_exits_130_and_leaves_the_asset_as_it_was(hero, villain, monkeypatch, capsys):
    from usdsmile.cli import main
    from usdsmile.usd import skel as skelio

    original = villain.read_bytes()

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(skelio, "write_blend_shape", interrupted)  # mid-edit, before any write
    assert main(["transfer", str(hero), str(villain), "--smile", "knowing"]) == 130
    assert capsys.readouterr().err.strip() == "usdsmile transfer: interrupted; nothing was written"
    assert villain.read_bytes() == original
    assert [p for p in villain.parent.iterdir() if p.name.startswith(".villain.")] == []


def test_in_place_errors_name_the_asset_never_its_working_copy(tmp_path):
    from conftest import run_cli

    junk = tmp_path / "junk.usda"
    junk.write_text("#usda 1.0\ndef Xform \"A\" {\n  this is not usda\n")
    proc = run_cli("author", junk, "--mesh", "/A", "--profile", "mediapipe468")
    assert proc.returncode == 1
    assert proc.stderr.startswith(f"usdsmile author: error: {junk}:") and ".tmp" not in proc.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["junk.usda"]


def test_a_sigterm_just_after_the_rename_says_the_output_was_written_whole(tmp_path, hero, villain, monkeypatch,
                                                                           capsys):
    from usdsmile.cli import main
    from usdsmile.core import atomic

    real = atomic.os.replace

    out = tmp_path / "out.usda"

    def replace_then_signal(src, dst):  # a real SIGTERM, the instant the output's rename is done
        real(src, dst)
        if os.fspath(dst) == os.fspath(out):
            os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(atomic.os, "replace", replace_then_signal)
    assert main(["transfer", str(hero), str(villain), "--smile", "knowing", "-o", str(out)]) == 143
    monkeypatch.undo()
    err = capsys.readouterr().err.strip()
    assert err == f"usdsmile transfer: terminated (SIGTERM); it had already written {out} (complete); " \
                  "nothing else was written"
    assert main(["validate", str(out)]) == 0


def test_a_sigterm_another_thread_receives_during_the_rename_lands_after_the_bookkeeping():
    """The kernel may hand a process's SIGTERM to any thread (USD's workers do not block it);
    Python then runs the handler in the main thread at its next step. The hold must cover that."""
    import threading

    from usdsmile.core import atomic

    steps: list[str] = []
    seen: list[list[str]] = []
    go = threading.Event()

    def signal_this_thread():
        go.wait()
        signal.pthread_kill(threading.get_ident(), signal.SIGTERM)

    worker = threading.Thread(target=signal_this_thread)
    worker.start()  # started before the hold: its signal mask is the process's, SIGTERM open
    old = signal.signal(signal.SIGTERM, lambda *_: seen.append(list(steps)))
    try:
        with atomic.signals_held():
            go.set()
            worker.join()
            for i in range(10_000):  # many steps in which a merely masked main thread would run it
                steps.append(str(i)) if i % 5000 == 0 else None
            steps.append("bookkeeping done")
        assert seen == [["0", "5000", "bookkeeping done"]]
    finally:
        signal.signal(signal.SIGTERM, old)
