"""Nothing lost: no command writes over an input, concurrent edits keep every change,
temporary files stay out of the way, and no input can make a command block or fill memory.

Every case runs the real command in a subprocess (or in-process through ``cli.main`` where
many cases need speed) on copies of the bundled samples, and checks the inputs byte for byte.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, digest, run_cli


def _one_error_line(proc, code: int) -> str:
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0] and "internal error" not in lines[0], proc.stderr
    return lines[0]


# --------------------------------------------------------------------------- inputs never overwritten


def test_transfer_refuses_an_output_that_is_its_source(hero, villain):
    before = digest(hero), digest(villain)
    line = _one_error_line(run_cli("transfer", hero, villain, "--smile", "knowing", "-o", hero), 2)
    assert "one of the command's inputs" in line and str(hero) in line
    assert (digest(hero), digest(villain)) == before


def test_an_output_that_is_a_sublayer_of_the_target_is_refused(tmp_path, hero, villain):
    # villain.usda sublayered by shot.usda: -o villain.usda would replace a layer the stage reads
    shot = tmp_path / "shot.usda"
    shot.write_text('#usda 1.0\n(\n    subLayers = [@./villain.usda@]\n)\n')
    before = digest(villain)
    line = _one_error_line(run_cli("transfer", hero, shot, "--smile", "knowing", "-o", villain), 2)
    assert "one of the command's inputs" in line
    assert digest(villain) == before


def test_measure_refuses_an_output_that_is_one_of_its_poses(tmp_path, samples, hero):
    table = tmp_path / "table4.csv"
    shutil.copy(samples / "paper_table4.csv", table)
    before = digest(table), digest(hero)
    proc = run_cli("measure", table, "--smile", "knowing", "--into", hero, "-o", table)
    assert proc.returncode == 2
    assert (digest(table), digest(hero)) == before


def test_validate_never_writes_its_junit_report_over_an_asset(tmp_path, villain):
    before = digest(villain)
    line = _one_error_line(run_cli("validate", villain, "--junit", villain), 2)
    assert "--junit" in line and digest(villain) == before
    # an input without a USD suffix is refused too (symbolic link to the asset)
    alias = tmp_path / "report.xml"
    alias.symlink_to(villain)
    line = _one_error_line(run_cli("validate", villain, "--junit", alias), 2)
    assert "one of the command's inputs" in line and digest(villain) == before


@pytest.mark.parametrize("rig", ["/Villain/Face", "/Villain", "/"])
def test_author_never_removes_a_prim_that_is_not_a_rig(villain, samples, rig):
    before = digest(villain)
    proc = run_cli("author", villain, "--mesh", "/Villain/Face", "--profile", "mediapipe468", "--rig", rig)
    line = _one_error_line(proc, 2)
    assert "--rig" in line and digest(villain) == before


def test_author_replaces_an_existing_rig(villain):
    proc = run_cli("author", villain, "--mesh", "/Villain/Face", "--profile", "mediapipe468",
                   "--rig", "/Villain/SmileRig")
    assert proc.returncode == 0, proc.stderr
    from usdsmile.usd import usdio

    stage = usdio.open_stage(villain)
    assert stage.GetPrimAtPath("/Villain/Face").GetTypeName() == "Mesh"
    assert stage.GetPrimAtPath("/Villain/SmileRig").GetTypeName() == "SmileRig_1"


# --------------------------------------------------------------------------- concurrent writers


def _source_with_sets(hero: Path, n: int) -> list[str]:
    """Give the hero copy ``n`` distinct smile sets (known type names); return their names."""
    from usdsmile.core import catalogue
    from usdsmile.usd import rigwrite, usdio

    stage = usdio.open_stage(hero)
    rig = usdio.read_rig(stage)
    knowing = rig.smiles["knowing"]
    names = [t.id for t in catalogue.types() if t.id != "knowing"][:n]
    prim = stage.GetPrimAtPath(rig.path)
    for i, name in enumerate(names):
        rigwrite.write_smile_set(prim, knowing.with_(name=name, parameters=knowing.parameters * (0.5 + i / n)))
    stage.GetRootLayer().Save()
    return names


@pytest.mark.slow
def test_thirty_concurrent_transfers_into_one_target_lose_nothing(hero, villain):
    names = _source_with_sets(hero, 30)
    assert len(names) == 30
    src_before = digest(hero)
    warm = run_cli("transfer", hero, villain, "--smile", "knowing")  # builds the basis once
    assert warm.returncode == 0, warm.stderr
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    procs = [subprocess.Popen([sys.executable, "-m", "usdsmile", "transfer", str(hero), str(villain),
                               "--smile", name], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=env) for name in names]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e for _, e in outs if e]
    assert all(o.startswith("wrote ") for o, _ in outs)
    from usdsmile.usd import usdio

    rig = usdio.read_rig(usdio.open_stage(villain))
    assert set(names) | {"knowing"} <= set(rig.smiles), sorted(set(names) - set(rig.smiles))
    assert digest(hero) == src_before
    assert not [p for p in villain.parent.iterdir() if ".usdsmile-tmp-" in p.name]
    proc = run_cli("validate", villain, "-q")
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_a_writer_waits_for_the_lock_and_times_out_with_a_clear_error(villain, hero):
    import fcntl

    before = digest(villain)
    with open(villain, "rb") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)  # someone else is editing villain.usda
        start = time.monotonic()
        proc = run_cli("transfer", hero, villain, "--smile", "knowing", env={"USDSMILE_LOCK_TIMEOUT": "1"})
        waited = time.monotonic() - start
    line = _one_error_line(proc, 1)
    assert "another process is editing it" in line and waited >= 1.0
    assert digest(villain) == before


def test_the_lock_follows_a_file_replaced_while_waiting(tmp_path):
    from usdsmile.core import atomic

    target = tmp_path / "a.usda"
    target.write_text("#usda 1.0\n")

    def second():
        with atomic.locked(target, timeout=10) as locked:
            return os.stat(locked).st_ino

    pool = ThreadPoolExecutor(1)
    with atomic.locked(target):
        fut = pool.submit(second)
        time.sleep(0.2)
        assert not fut.done()  # waits for us
        new = tmp_path / "new.usda"
        new.write_text("#usda 1.0\n")
        os.replace(new, target)  # what an in-place edit does before it lets go
        ino = os.stat(target).st_ino
    # leaving the first lock releases the old inode; the waiter must have locked the new file
    pool.shutdown(wait=True)
    assert fut.result() == ino


# --------------------------------------------------------------------------- temporary files


def test_validate_ignores_usdsmile_temporaries_and_the_next_edit_removes_stale_ones(tmp_path, hero, villain):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    stale = villain.parent / f".villain.usda.usdsmile-tmp-{dead}-abc123.usda"
    stale.write_bytes(villain.read_bytes()[:1000])  # a killed edit's half-written copy
    proc = run_cli("validate", villain.parent, "--json")
    assert proc.returncode == 0, proc.stdout
    assert ".usdsmile-tmp-" not in proc.stdout
    assert run_cli("transfer", hero, villain, "--smile", "knowing").returncode == 0
    assert not stale.exists()


def test_an_edit_through_a_symbolic_link_keeps_the_link(tmp_path, hero, villain):
    real = tmp_path / "assets" / "villain.usda"
    real.parent.mkdir()
    shutil.move(villain, real)
    link = tmp_path / "villain.usda"
    link.symlink_to(real)
    proc = run_cli("transfer", hero, link, "--smile", "knowing")
    assert proc.returncode == 0, proc.stderr
    assert link.is_symlink() and os.readlink(link) == str(real)
    from usdsmile.usd import usdio

    assert "knowing" in usdio.read_rig(usdio.open_stage(real)).smiles


# --------------------------------------------------------------------------- bounded inputs


def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def test_a_fifo_among_the_sublayers_is_refused_without_blocking(tmp_path, hero, villain):
    pipe = _fifo(tmp_path / "pipe.usda")
    shot = tmp_path / "shot.usda"
    shot.write_text('#usda 1.0\n(\n    subLayers = [@./pipe.usda@, @./villain.usda@]\n)\n')
    for args, code in ((("validate", shot), 1), (("transfer", hero, shot, "--smile", "knowing"), 1),
                       (("validate", pipe), 1)):
        start = time.monotonic()
        proc = run_cli(*args)
        assert time.monotonic() - start < 60
        assert proc.returncode == code, proc.stdout + proc.stderr
        assert "FIFO" in proc.stdout + proc.stderr and "Traceback" not in proc.stderr


def test_a_fifo_or_device_as_a_key_point_file_is_refused(tmp_path, bare_face):
    before = digest(bare_face)
    for src in (_fifo(tmp_path / "k.json"), Path("/dev/zero")):
        proc = run_cli("author", bare_face, "--mesh", "/Face/Face", "--keypoints", src)
        line = _one_error_line(proc, 1)
        assert "not a regular file" in line
    assert digest(bare_face) == before


def _huge_clip_set(manifest: str | None = None, prim_path: str | None = None, indent: int = 8) -> str:
    """A value-clip set whose template names 1e12 clip files (usda text, ``indent`` spaces)."""
    lines = ['dictionary default = {', '    string templateAssetPath = "./clip.#.usda"',
             "    double templateStartTime = 1", "    double templateEndTime = 1e12",
             "    double templateStride = 1"]
    if manifest:
        lines.append(f"    asset manifestAssetPath = {manifest}")
    if prim_path:
        lines.append(f"    asset primPath = {prim_path}")
    lines.append("}")
    return "\n".join(" " * indent + line for line in lines)


def _refused_within_a_minute(asset: Path) -> None:
    start = time.monotonic()
    proc = run_cli("validate", asset)
    assert time.monotonic() - start < 60
    assert proc.returncode == 1 and "clip files" in proc.stdout, proc.stdout + proc.stderr


def _over_villain(path: Path, metadata: str, body: str = "") -> Path:
    """A shot layer sublayering villain.usda with one ``over "Villain"`` of these opinions."""
    path.write_text(f'#usda 1.0\n(\n    subLayers = [@./villain.usda@]\n)\nover "Villain" (\n{metadata}\n)\n{{\n{body}}}\n')
    return path


def test_a_value_clip_template_with_a_huge_end_time_is_refused(tmp_path, villain):
    clips = "    clips = {\n" + _huge_clip_set('@./villain.usda@', '"/Villain"', 8) + "\n    }"
    _refused_within_a_minute(_over_villain(tmp_path / "clips.usda", clips))


def test_a_huge_clip_template_inside_a_variant_is_refused_too(tmp_path, villain):
    # the bound check walks variants' prims as well: a clip set may hide in any variant
    variants = '    variants = {\n        string look = "plain"\n    }\n    prepend variantSets = "look"'
    body = ('    variantSet "look" = {\n        "plain" {\n        }\n        "animated" {\n'
            '            over "Clipped" (\n                clips = {\n'
            + _huge_clip_set('@./villain.usda@', '"/Villain"', 20)
            + '\n                }\n            )\n            {\n            }\n        }\n    }\n')
    _refused_within_a_minute(_over_villain(tmp_path / "clips_in_variant.usda", variants, body))


@pytest.mark.parametrize("args, what", [
    (("bake", "{face}", "--smile", "knowing:1-1000000000"), "frames"),
    (("inspect", "{face}", "--turntable", "100000", "-o", "{out}/t.png"), "--turntable"),
    (("inspect", "{face}", "--size", "16384x16384", "-o", "{out}/t.png"), "--size"),
])
def test_sizes_beyond_the_documented_bounds_are_usage_errors(tmp_path, hero, args, what):
    before = digest(hero)
    argv = [a.format(face=hero, out=tmp_path) for a in args]
    start = time.monotonic()
    line = _one_error_line(run_cli(*argv), 2)
    assert time.monotonic() - start < 60 and what in line
    assert digest(hero) == before and sorted(p.name for p in tmp_path.iterdir()) == ["hero.usda"]


def test_one_unreadable_file_does_not_end_a_validate_run(tmp_path, samples):
    folder = tmp_path / "assets"
    folder.mkdir()
    shutil.copy(samples / "villain.usda", folder / "villain.usda")
    text = (samples / "hero.usda").read_bytes().replace(b'doc = "', b'doc = "caf\xe9 ', 1)
    (folder / "latin1.usda").write_bytes(text)
    (folder / "corrupt.usdc").write_bytes(b"PXR-USDC" + b"\x00" * 8 + b"\xff" * 200)
    proc = run_cli("validate", folder, "--json")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    import json

    doc = json.loads(proc.stdout)
    by_file = {Path(a["file"]).name: a for a in doc["assets"]}
    assert set(by_file) == {"villain.usda", "latin1.usda", "corrupt.usdc"}
    assert by_file["villain.usda"]["errors"] == 0
    assert "UTF-8" in str(by_file["latin1.usda"]) and by_file["corrupt.usdc"]["errors"] >= 1


# --------------------------------------------------------------------------- composition studios have


def _skel_binding_errors(path) -> list[str]:
    from usdsmile.usd import usdio
    from pxr import UsdValidation

    validator = UsdValidation.ValidationRegistry().GetOrLoadValidatorByName(
        "usdSkelValidators:SkelBindingApiValidator")
    stage = usdio.open_stage(path)
    return [e.GetMessage() for prim in stage.Traverse() for e in validator.Validate(prim)]


def test_transfer_output_passes_openusds_skel_binding_validator(tmp_path, hero, villain):
    out = tmp_path / "out.usda"
    assert run_cli("transfer", hero, villain, "--smile", "knowing", "-o", out).returncode == 0
    assert _skel_binding_errors(out) == []
    from usdsmile.usd import usdio

    assert usdio.open_stage(out).GetPrimAtPath("/Villain").GetTypeName() == "SkelRoot"


def test_bake_in_a_shot_makes_the_characters_model_root_the_skel_root(tmp_path, hero, villain):
    assert run_cli("transfer", hero, villain, "--smile", "knowing").returncode == 0
    shot = tmp_path / "shot.usda"
    shot.write_text('''#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Z"
)
def Xform "World" (
    kind = "assembly"
)
{
    def "Villain" (
        kind = "component"
        references = @./villain.usda@</Villain>
    )
    {
    }
}
''')
    out = tmp_path / "shot.bake.usda"
    proc = run_cli("bake", shot, "--smile", "knowing", "-o", out)
    assert proc.returncode == 0, proc.stderr
    from usdsmile.usd import usdio

    stage = usdio.open_stage(out)
    assert stage.GetPrimAtPath("/World/Villain").GetTypeName() == "SkelRoot"
    assert stage.GetPrimAtPath("/World").GetTypeName() == "Xform"
    assert _skel_binding_errors(out) == []


def test_sigterm_mid_transfer_leaves_no_temporary_copy(tmp_path, hero, villain):
    import signal

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    for attempt in range(8):  # a loaded machine may finish the transfer before the signal lands
        out = tmp_path / f"out{attempt}.usda"
        env["USDSMILE_CACHE_DIR"] = str(tmp_path / f"cold-cache{attempt}")  # the basis is built: slow
        proc = subprocess.Popen([sys.executable, "-m", "usdsmile", "transfer", str(hero), str(villain),
                                 "--smile", "knowing", "-o", str(out)], stderr=subprocess.PIPE, text=True,
                                env=env)
        deadline = time.monotonic() + 120
        while not list(tmp_path.glob(f".{out.name}.usdsmile-tmp-*")) and proc.poll() is None:
            assert time.monotonic() < deadline
            time.sleep(0.002)
        if proc.poll() is not None:
            proc.communicate()
            continue
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
        if proc.returncode == 0:  # it had just finished: the signal came too late to mean anything
            continue
        assert proc.returncode == 143 and "terminated (SIGTERM)" in err, err
        assert not list(tmp_path.glob(".*usdsmile-tmp-*"))
        if "already written" in err:  # it landed after the rename: the output is whole, and said so
            assert f"already written {out} (complete)" in err and run_cli("validate", out).returncode == 0
            continue
        assert "nothing was written" in err and not out.exists()
        return
    pytest.fail("eight transfers finished before SIGTERM could reach them mid-write")


def test_a_clip_template_inside_a_variant_is_found_too(tmp_path):
    asset = tmp_path / "variant_clips.usda"
    asset.write_text('''#usda 1.0
def "A" (
    variantSets = "v"
    variants = {{ string v = "x" }}
)
{{
    variantSet "v" = {{
        "x" {{
            def "B" (
                clips = {{
{HUGE_CLIPS_NESTED}
                }}
            )
            {{
            }}
        }}
    }}
}}
'''.format(HUGE_CLIPS_NESTED=_huge_clip_set(indent=20)))
    _refused_within_a_minute(asset)


# --------------------------------------------------------------------------- the cache is checked, not trusted


def _offsets(path) -> "np.ndarray":
    import numpy as np

    from usdsmile.usd import usdio
    from usdsmile.usd.skel import read_blend_shape

    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage)
    n = len(usdio.read_mesh(stage, rig.mesh, topology=False).points)
    return np.asarray(read_blend_shape(stage, rig.mesh, "knowing", n))


def _plant(cache_dir: Path, change) -> int:
    """Rewrite every cached basis with ``change(weights)`` and a matching checksum."""
    import numpy as np

    from usdsmile.mesh import cache

    planted = 0
    for entry in cache_dir.glob("basis-*.npz"):
        with np.load(entry) as data:
            arrays = {k: data[k] for k in data.files}
        arrays["weights"] = np.ascontiguousarray(change(arrays["weights"]), dtype=np.float32)
        arrays["crc"] = cache._checksum(arrays["weights"], arrays["static"])
        cache.save_npz(entry, **arrays)
        planted += 1
    return planted


@pytest.mark.parametrize("change", [lambda w: w[::-1], lambda w: w * np.float32("nan"), lambda w: w * 2])
def test_planted_cache_entries_are_detected_and_rebuilt(tmp_path, hero, villain, change):
    import numpy as np  # noqa: F811

    env = {"USDSMILE_CACHE_DIR": str(tmp_path / "cache")}
    assert run_cli("transfer", hero, villain, "--smile", "knowing", "-o", tmp_path / "a.usda", env=env).returncode == 0
    clean = _offsets(tmp_path / "a.usda")
    assert _plant(tmp_path / "cache", change) >= 1
    proc = run_cli("transfer", hero, villain, "--smile", "knowing", "-o", tmp_path / "b.usda", env=env)
    assert proc.returncode == 0, proc.stderr
    assert np.array_equal(_offsets(tmp_path / "b.usda"), clean)


def test_the_fast_path_confirms_the_points_content(tmp_path, hero, villain):
    import numpy as np  # noqa: F811

    env = {"USDSMILE_CACHE_DIR": str(tmp_path / "cache")}
    assert run_cli("transfer", hero, villain, "--smile", "knowing", "--no-mesh").returncode == 0
    assert run_cli("transfer", hero, villain, "--smile", "knowing", "-o", tmp_path / "a.usda", env=env).returncode == 0
    # move one point, keeping the file's size, modification time and inode
    st = os.stat(villain)
    text = villain.read_bytes()
    at = text.index(b"point3f[] points = [(") + len(b"point3f[] points = [(")
    digit = next(i for i in range(at, at + 40) if text[i:i + 1].isdigit() and text[i:i + 1] != b"7")
    with open(villain, "r+b") as fh:
        fh.seek(digit)
        fh.write(b"7")
    os.utime(villain, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert (os.stat(villain).st_size, os.stat(villain).st_mtime_ns, os.stat(villain).st_ino) == \
        (st.st_size, st.st_mtime_ns, st.st_ino)
    assert run_cli("transfer", hero, villain, "--smile", "knowing", "-o", tmp_path / "b.usda", env=env).returncode == 0
    fresh = tmp_path / "fresh"
    assert run_cli("transfer", hero, villain, "--smile", "knowing", "-o", tmp_path / "c.usda",
                   env={"USDSMILE_CACHE_DIR": str(fresh)}).returncode == 0
    assert np.array_equal(_offsets(tmp_path / "b.usda"), _offsets(tmp_path / "c.usda"))
    assert not np.array_equal(_offsets(tmp_path / "a.usda"), _offsets(tmp_path / "b.usda"))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_a_killed_writers_temporary_is_stale_even_while_it_is_an_unreaped_zombie(tmp_path):
    from usdsmile.core import atomic

    target = tmp_path / "face.usda"
    target.write_text("#usda 1.0\n")
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    tmp = tmp_path / f".face.usda{atomic.TEMP_MARK}{child.pid}-0000abcd.usda"
    tmp.write_text("half")
    assert atomic.remove_stale_temporaries(target) == []  # its writer runs: not stale
    child.kill()
    deadline = time.monotonic() + 10
    while Path(f"/proc/{child.pid}/stat").read_bytes().rsplit(b")", 1)[1].split()[0] != b"Z":
        assert time.monotonic() < deadline
        time.sleep(0.01)
    assert atomic.remove_stale_temporaries(target) == [tmp]  # killed, not reaped: still stale
    child.wait()
