"""``usdsmile inspect``: real off-screen renders, checked by their pixels.

GL tests (``@pytest.mark.gl``) need an off-screen OpenGL context (EGL/Mesa or
OSMesa). A subprocess probes for one once per session, so a GL crash cannot take
pytest down; without one they are skipped with the probe's reason.

Golden images live in tests/golden/ (480x270 PNG). They are compared with
OpenImageIO's ``ImageBufAlgo.compare``: a pixel fails when a channel differs by
more than ``GOLDEN_FAIL`` (0..1); the test fails when more than
``GOLDEN_FRACTION`` of the pixels fail (renders differ slightly between Mesa
versions: anti-aliased edges, text hinting). Regenerate them with::

    USDSMILE_UPDATE_GOLDEN=1 pytest tests/test_inspect.py
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, SAMPLES, run_cli

from usdsmile.preview import command, drawing, scene

GOLDEN = Path(__file__).resolve().parent / "golden"
GOLDEN_SIZE = (480, 270)
GOLDEN_FAIL = 0.10  # a pixel fails if a channel is off by more than 10 % (about 25/255)
GOLDEN_WARN = 0.02
GOLDEN_FRACTION = 0.02  # ... and the image fails if more than 2 % of its pixels fail
UPDATE = os.environ.get("USDSMILE_UPDATE_GOLDEN") == "1"
HEAVY = ("vtk", "vtkmodules", "pyvista", "OpenImageIO")

PROBE = r"""
import numpy as np, pyvista as pv
p = pv.Plotter(off_screen=True, window_size=(64, 48))
p.set_background("black")
p.add_mesh(pv.Sphere(), color="white", lighting=False)
img = np.asarray(p.screenshot(return_img=True))
p.close()
assert img.shape[:2] == (48, 64) and img.max() > 200, (img.shape, img.max())
print("ok")
"""


@lru_cache(maxsize=1)
def gl_problem() -> str | None:
    """None if an off-screen GL context renders here, else why not (one line)."""
    try:
        proc = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        return "off-screen GL probe timed out"
    if proc.returncode == 0 and "ok" in proc.stdout:
        return None
    text = re.sub(r"\x1b\[[0-9;]*m", "", proc.stderr or proc.stdout)
    lines = [re.sub(r"^.*\b(WARN|ERR)\|\s*", "", l) for l in text.splitlines()
             if l.strip() and "X server" not in l]
    why = lines[-1] if lines else f"exit code {proc.returncode}"
    if proc.returncode < 0:
        why = f"killed by signal {-proc.returncode} ({why})"
    return (f"no off-screen OpenGL context (EGL/OSMesa): {why[:200]}; "
            "on Debian install libegl1 and libgl1-mesa-dri")


@pytest.fixture
def gl():
    problem = gl_problem()
    if problem:
        pytest.skip(problem)


def heavy_modules_after(code: str, env: dict | None = None) -> tuple[int, list[str], str]:
    """Run ``code`` (which sets ``rc``) in a fresh interpreter; (rc, heavy modules loaded, stderr)."""
    script = code + "\nimport sys, json\nprint(json.dumps([rc, sorted({m.split('.')[0] for m in sys.modules} & " \
        + repr(set(HEAVY)) + ")]))\n"
    full_env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    full_env.update(env or {})
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=full_env,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    rc, heavy = json.loads(proc.stdout.strip().splitlines()[-1])
    return rc, heavy, proc.stderr


def no_display_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    return env


def read(path) -> np.ndarray:
    from usdsmile.preview import contact

    return contact.read_image(path)


# ------------------------------------------------------------------ no GL needed


def test_inspect_help_answers_without_loading_vtk():
    rc, heavy, _ = heavy_modules_after("from usdsmile.cli import main\nrc = main(['inspect', '--help'])")
    assert rc == 0
    assert heavy == [], f"usdsmile inspect --help loaded {heavy}"


OTHER_COMMANDS = [
    ["--help"], ["catalogue"], ["catalogue", "knowing"], ["schema-path"],
    ["transfer", str(SAMPLES / "hero.usda"), str(SAMPLES / "villain.usda"), "--smile", "knowing", "--dry-run"],
    ["validate", str(SAMPLES / "hero.usda")],
]


@pytest.mark.parametrize("argv", OTHER_COMMANDS, ids=lambda a: a[0])
def test_other_commands_never_import_pyvista_or_vtk(argv):
    from usdsmile.cli import COMMANDS

    if argv[0].replace("-", "_") not in {m for m, _ in COMMANDS} and argv[0] != "--help":
        pytest.skip(f"no {argv[0]} command here")
    rc, heavy, err = heavy_modules_after(f"from usdsmile.cli import main\nrc = main({argv!r})")
    assert rc in (0, 1), err  # validate may find fault with a sample; it must still not draw
    assert not {"vtk", "vtkmodules", "pyvista"} & set(heavy), f"usdsmile {' '.join(argv)} loaded {heavy}"


def test_importing_render_and_contact_loads_nothing_heavy():
    rc, heavy, _ = heavy_modules_after("import usdsmile.preview.scene, usdsmile.preview.contact, usdsmile.cli.inspect\nrc = 0")
    assert heavy == []


def test_when_image_type_is_unknown_then_exit_code_is_2_before_rendering(tmp_path):
    rc, heavy, err = heavy_modules_after(
        f"from usdsmile.cli import main\nrc = main(['inspect', {str(SAMPLES / 'hero.usda')!r}, "
        f"'-o', {str(tmp_path / 'face.gif')!r}])")
    assert rc == 2
    assert "unknown image type '.gif'" in err and ".png, .jpg or .exr" in err
    assert not {"vtk", "vtkmodules", "pyvista"} & set(heavy), "checked only after loading VTK"
    assert not (tmp_path / "face.gif").exists()


def test_when_output_folder_is_missing_then_exit_code_is_1(tmp_path):
    out = tmp_path / "no" / "such" / "face.png"
    proc = run_cli("inspect", SAMPLES / "hero.usda", "-o", out)
    assert proc.returncode == 1, proc.stderr
    assert "folder of the image does not exist" in proc.stderr and str(out) in proc.stderr


def _read_only_folder(tmp_path):
    """A folder the test's user cannot create files in, root included: a chmod 555 folder for
    other users; for root (who ignores mode bits) a /proc/<pid> folder, where nobody can."""
    if not (hasattr(os, "geteuid") and os.geteuid() == 0):
        folder = tmp_path / "ro"
        folder.mkdir()
        folder.chmod(0o555)
        return folder
    folder = Path("/proc/self")
    assert folder.is_dir() and not os.access(folder, os.W_OK), "no folder root cannot write on this system"
    return folder


def test_when_output_folder_is_read_only_then_exit_code_is_1(tmp_path):
    folder = _read_only_folder(tmp_path)
    try:
        proc = run_cli("inspect", SAMPLES / "hero.usda", "-o", folder / "face.png")
    finally:
        if folder.is_relative_to(tmp_path):
            folder.chmod(0o755)
    assert proc.returncode == 1
    assert "not writable" in proc.stderr and str(folder / "face.png") in proc.stderr
    assert not (folder / "face.png").exists()


def test_when_there_is_no_display_and_no_output_then_exit_code_is_2():
    proc = subprocess.run([sys.executable, "-m", "usdsmile", "inspect", str(SAMPLES / "hero.usda")],
                          capture_output=True, text=True, env=no_display_env(), timeout=300)
    assert proc.returncode == 2
    assert "no display: give -o OUT.png" in proc.stderr


def test_when_smile_is_unknown_then_exit_code_is_1_and_the_sets_are_listed(tmp_path):
    proc = run_cli("inspect", SAMPLES / "hero.usda", "--smile", "nonsense", "-o", tmp_path / "x.png")
    assert proc.returncode == 1
    assert "the asset has: knowing, paper_table4" in proc.stderr
    proc = run_cli("inspect", SAMPLES / "hero.usda", "--smile", "polite", "-o", tmp_path / "x.png")
    assert proc.returncode == 1
    assert "no smile set 'friendly' (from 'polite')" in proc.stderr and "knowing, paper_table4" in proc.stderr
    assert not (tmp_path / "x.png").exists()


def test_when_compared_smile_is_missing_on_other_then_both_lists_are_given(tmp_path):
    proc = run_cli("inspect", SAMPLES / "hero.usda", "--smile", "knowing", "--compare", SAMPLES / "villain.usda",
                   "-o", tmp_path / "x.png")
    assert proc.returncode == 1
    assert "hero.usda has knowing, paper_table4" in proc.stderr
    assert "villain.usda has none" in proc.stderr


@pytest.mark.parametrize("size", ["big", "1600", "0x900", "10x10"])
def test_when_size_is_bad_then_exit_code_is_2(tmp_path, size):
    proc = run_cli("inspect", SAMPLES / "hero.usda", "--size", size, "-o", tmp_path / "x.png")
    assert proc.returncode == 2
    assert "--size" in proc.stderr


def test_srgb_decoding_is_the_iec_curve():
    from usdsmile.preview.contact import srgb_to_linear

    np.testing.assert_allclose(srgb_to_linear([0.0, 0.04045, 0.5, 1.0]),
                               [0.0, 0.04045 / 12.92, 0.21404114, 1.0], rtol=1e-6)


def test_contact_grid_fits_its_sheet():
    from usdsmile.preview.contact import grid

    for n in range(1, 12):
        cols, rows, tw, th = grid(n, (1600, 900), header=30, band=20)
        assert cols * rows >= n and cols * tw <= 1600 and 30 + rows * (th + 20) <= 900


def test_frame_paths_number_the_frames():
    from usdsmile.preview.command import frame_paths

    assert [p.name for p in frame_paths("out/turn.png", 2)] == ["turn.0001.png", "turn.0002.png"]
    assert [p.name for p in frame_paths("f_%03d.exr", 2)] == ["f_001.exr", "f_002.exr"]


def test_fitted_camera_sees_every_point():
    from usdsmile.preview.drawing import fit_camera
    from usdsmile.preview.scene import VIEWS

    pts = np.random.default_rng(1).normal(size=(200, 3)) * [1.2, 1.5, 0.6] + [5, -3, 2]
    for view in VIEWS:
        pos, focal, up = (np.asarray(v) for v in fit_camera(pts, view, aspect=0.9, view_angle=30))
        w = (pos - focal) / np.linalg.norm(pos - focal)
        r = np.cross(up, w)
        rel = pts - pos
        depth = -(rel @ w)
        assert np.all(depth > 0)
        t = np.tan(np.radians(15))
        assert np.all(np.abs(rel @ up) / depth <= t * 0.761)
        assert np.all(np.abs(rel @ r) / depth <= t * 0.9 * 0.921)


def test_drawing_space_is_the_face_frame_in_es_for_any_placement(tmp_path):
    """Y-up cm hero and Z-up m villain: key points land at the same drawing coordinates."""
    hero = scene.load_face(SAMPLES / "hero.usda")
    villain = scene.load_face(SAMPLES / "villain.usda")
    assert (hero.units, villain.units) == ("cm", "m")
    a, b = scene.neutral_panel(hero), scene.neutral_panel(villain)
    for label in ("LD", "RD", "O"):
        assert abs(a.keypoints[label][1]) < 1e-6 and abs(b.keypoints[label][1]) < 1e-6
    for k in (a.keypoints, b.keypoints):  # one unit = ES, the distance between the eye centres
        es = (k["LD"][0] + k["LF"][0]) / 2 - (k["RD"][0] + k["RF"][0]) / 2
        assert es == pytest.approx(1.0, rel=1e-6)
    assert np.ptp(b.points[:, 1]) == pytest.approx(np.ptp(a.points[:, 1]), rel=0.3)  # upright, same scale


# ------------------------------------------------------------------ real renders


@pytest.fixture(scope="module")
def villain_smiling(tmp_path_factory) -> Path:
    """A copy of the villain that received both of the hero's smiles by transfer."""
    from usdsmile.transfer import transfer

    dst = tmp_path_factory.mktemp("villain") / "villain.usda"
    shutil.copy(SAMPLES / "villain.usda", dst)
    transfer(SAMPLES / "hero.usda", dst, "all")
    return dst


def is_marker(rgb: np.ndarray) -> np.ndarray:
    """Pixels of the pure-magenta, unlit key-point markers (allowing for anti-aliasing)."""
    rgb = rgb.astype(np.int32)
    return (rgb[..., 0] > 200) & (rgb[..., 2] > 200) & (rgb[..., 1] < 70)


def assert_not_blank(img: np.ndarray) -> None:
    rgb = np.asarray(img)[..., :3]
    background = np.median(rgb.reshape(-1, 3), axis=0)
    differs = np.abs(rgb - background).max(axis=-1) > 0.05 * (255 if rgb.dtype == np.uint8 else 1)
    assert differs.mean() > 0.10, f"only {differs.mean():.1%} of the image differs from the background"
    assert len(np.unique((rgb.reshape(-1, 3) * (1 if rgb.dtype == np.uint8 else 255)).astype(int),
                         axis=0)) > 200


@pytest.mark.gl
def test_cli_render_is_not_blank_and_is_the_size_asked(gl, tmp_path):
    out = tmp_path / "hero.png"
    proc = run_cli("inspect", SAMPLES / "hero.usda", "--smile", "knowing", "--size", "480x270", "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(out)
    img = read(out)
    assert img.shape == (270, 480, 3)
    assert_not_blank(img)
    for half in (img[:, :240], img[:, 240:]):  # neutral and smiling both drawn
        assert_not_blank(half)
    assert is_marker((img * 255).round()).sum() > 20
    if not os.environ.get("DISPLAY"):  # headless: VTK goes straight to EGL, nothing on stderr
        assert proc.stderr == "", proc.stderr


def rendered_scene(face_path, smile, view="front", size=GOLDEN_SIZE, **kw):
    face = scene.load_face(face_path)
    panels = [scene.neutral_panel(face), scene.smiling_panel(face, smile, **kw)]
    built = drawing.build_scene(panels, size=size, view=view, title=scene.smile_title(face, smile))
    return built, drawing.screenshot(built)


@pytest.mark.gl
@pytest.mark.parametrize("asset,view", [("hero", "front"), ("hero", "three-quarter"), ("villain", "front")])
def test_key_point_markers_appear_where_the_camera_projects_them(gl, villain_smiling, asset, view):
    path = SAMPLES / "hero.usda" if asset == "hero" else villain_smiling
    scene, img = rendered_scene(path, "knowing", view=view)
    try:
        marker = is_marker(img)
        h, w = marker.shape
        visible = ("LA", "LB", "RA", "RB", "LI", "RI", "J") if view == "front" else ("LA", "LB", "LI", "J")
        for viewport in (0, 1):
            pixels = drawing.keypoint_pixels(scene, viewport)
            assert set(visible) <= set(pixels)
            for label in visible:
                x, y = pixels[label]
                assert 0 <= x < w and 0 <= y < h, (label, x, y)
                xi, yi = int(round(x)), int(round(y))
                window = marker[max(0, yi - 3):yi + 4, max(0, xi - 3):xi + 4]
                assert window.any(), f"no marker at {label} ({x:.1f}, {y:.1f}) in viewport {viewport}"
        # and the markers are not everywhere: a corner of the picture has none
        assert not marker[:20, :20].any()
    finally:
        scene.close()


def compare_golden(actual_path: Path, name: str, tmp_path: Path) -> None:
    """Compare with tests/golden/NAME.png (or write it when USDSMILE_UPDATE_GOLDEN=1)."""
    import OpenImageIO as oiio

    golden = GOLDEN / f"{name}.png"
    if UPDATE or not golden.exists():
        if not UPDATE:
            pytest.fail(f"no golden image {golden}; create it with USDSMILE_UPDATE_GOLDEN=1")
        GOLDEN.mkdir(exist_ok=True)
        shutil.copy(actual_path, golden)
        return
    a, b = oiio.ImageBuf(str(actual_path)), oiio.ImageBuf(str(golden))
    assert (a.spec().width, a.spec().height) == (b.spec().width, b.spec().height)
    result = oiio.ImageBufAlgo.compare(a, b, GOLDEN_FAIL, GOLDEN_WARN)
    npixels = a.spec().width * a.spec().height
    fraction = result.nfail / npixels
    if fraction > GOLDEN_FRACTION:
        diff = tmp_path / f"{name}.diff.png"
        oiio.ImageBufAlgo.mul(oiio.ImageBufAlgo.absdiff(a, b), 4.0).write(str(diff))
        pytest.fail(f"{name}: {fraction:.2%} of pixels differ by more than {GOLDEN_FAIL} (allowed "
                    f"{GOLDEN_FRACTION:.0%}; mean error {result.meanerror:.4f}); render {actual_path}, "
                    f"diff {diff}; if the change is intended: USDSMILE_UPDATE_GOLDEN=1 pytest {__file__}")


GOLDENS = {
    "hero_knowing_front": lambda v: (SAMPLES / "hero.usda", ["--smile", "knowing"]),
    "hero_paper_table4_three_quarter": lambda v: (SAMPLES / "hero.usda",
                                                  ["--smile", "paper_table4", "--view", "three-quarter"]),
    "villain_knowing_front": lambda v: (v, ["--smile", "knowing"]),
    "hero_vs_villain_knowing": lambda v: (SAMPLES / "hero.usda", ["--smile", "knowing", "--compare", v]),
    "hero_all": lambda v: (SAMPLES / "hero.usda", ["--smile", "all"]),
}


@pytest.mark.gl
@pytest.mark.parametrize("name", sorted(GOLDENS))
def test_renders_match_golden_images(gl, villain_smiling, tmp_path, name):
    path, argv = GOLDENS[name](villain_smiling)
    out = tmp_path / f"{name}.png"
    kw = dict(out=out, size=GOLDEN_SIZE)
    args = iter(argv)
    for flag in args:
        kw[{"--smile": "smile", "--view": "view", "--compare": "compare"}[flag]] = next(args)
    result = command.inspect(path, **kw)
    assert result.written == [str(out)]
    compare_golden(out, name, tmp_path)


@pytest.mark.gl
def test_golden_comparison_catches_a_different_smile(gl, tmp_path):
    """The tolerance is not so loose that another smile passes for the golden one."""
    import OpenImageIO as oiio



    golden = GOLDEN / "hero_knowing_front.png"
    if not golden.exists():
        pytest.skip("no golden image yet")
    out = tmp_path / "other.png"
    command.inspect(SAMPLES / "hero.usda", smile="paper_table4", out=out, size=GOLDEN_SIZE)
    result = oiio.ImageBufAlgo.compare(oiio.ImageBuf(str(out)), oiio.ImageBuf(str(golden)), GOLDEN_FAIL, GOLDEN_WARN)
    assert result.nfail / (GOLDEN_SIZE[0] * GOLDEN_SIZE[1]) > GOLDEN_FRACTION


@pytest.mark.gl
def test_exr_keeps_linear_float_values_of_the_png(gl, tmp_path):
    import OpenImageIO as oiio

    from usdsmile.preview import contact

    png, exr, jpg = tmp_path / "a.png", tmp_path / "a.exr", tmp_path / "a.jpg"
    scene, img = rendered_scene(SAMPLES / "hero.usda", "knowing")
    scene.close()
    for path in (png, exr, jpg):
        contact.write_image(path, img)
    spec = oiio.ImageInput.open(str(exr)).spec()
    assert spec.format == oiio.FLOAT and spec.get_string_attribute("oiio:ColorSpace") == "lin_rec709_scene"
    linear, encoded = read(exr), read(png)
    np.testing.assert_allclose(linear, contact.srgb_to_linear(encoded), atol=1e-6)
    assert linear.mean() < encoded.mean()  # decoded, not copied
    assert np.abs(read(jpg) - encoded).mean() < 0.02


@pytest.mark.gl
def test_contact_sheet_tiles_every_set_with_a_label(gl, tmp_path):
    from usdsmile.preview import contact

    out = tmp_path / "sheet.png"
    proc = run_cli("inspect", SAMPLES / "hero.usda", "--smile", "all", "--size", "640x480", "-o", out)
    assert proc.returncode == 0, proc.stderr
    img = read(out)
    assert img.shape == (480, 640, 3)
    labelled = contact.font() is not None
    text = 480 // 36
    head, band = (int(text * 1.9), int(text * 1.6)) if labelled else (0, 0)
    cols, rows, tw, th = contact.grid(2, (640, 480), header=head, band=band)
    assert cols * rows == 2
    for i in range(2):  # each tile drawn, each under its label
        x, y = (i % cols) * tw, head + (i // cols) * (th + band)
        assert_not_blank(img[y + band:y + band + th, x:x + tw])
        if labelled:  # OpenImageIO's text in the band: bright pixels on the dark canvas
            assert (img[y:y + band, x:x + tw].max(axis=-1) > 0.8).sum() > 30
    if not labelled:
        assert "no font" in proc.stderr


@pytest.mark.gl
def test_asset_without_rig_draws_the_mesh_and_says_so(gl, bare_face, tmp_path):
    out = tmp_path / "bare.png"
    proc = run_cli("inspect", bare_face, "--size", "320x240", "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert "no SmileRig: drawing the mesh only" in proc.stderr
    img = read(out)
    assert_not_blank(img)
    assert not is_marker((img * 255).round()).any()  # no key points to draw


@pytest.mark.gl
def test_compare_draws_both_faces_on_one_colour_scale(gl, villain_smiling, tmp_path):
    hero, villain = scene.load_face(SAMPLES / "hero.usda"), scene.load_face(villain_smiling)
    panels, title, columns = command._panels(hero, "knowing", villain, True)
    # neutral, smiling and motion for each face; the two motion panels on one ES scale
    assert columns == 3 and [p.heat for p in panels] == [False, False, True] * 2
    motion = panels[2], panels[5]
    assert motion[0].clim == motion[1].clim and motion[0].scalar_title == "displacement (ES)"
    # the same smile, transferred: similar displacement in ES on both faces
    assert motion[1].scalars.max() == pytest.approx(motion[0].scalars.max(), rel=0.5)
    out = tmp_path / "cmp.jpg"
    proc = run_cli("inspect", SAMPLES / "hero.usda", "--smile", "knowing", "--compare", villain_smiling,
                   "--size", "480x270", "-o", out)
    assert proc.returncode == 0, proc.stderr
    img = read(out)
    for row in (img[:135], img[135:]):  # one row per face: neutral | smiling | motion
        for col in range(3):
            assert_not_blank(row[:, col * 160:(col + 1) * 160])


@pytest.mark.gl
def test_turntable_writes_a_numbered_sequence_that_turns(gl, tmp_path):
    proc = run_cli("inspect", SAMPLES / "hero.usda", "--smile", "knowing", "--size", "240x135",
                   "--turntable", "3", "-o", tmp_path / "turn.png")
    assert proc.returncode == 0, proc.stderr
    frames = [tmp_path / f"turn.{i:04d}.png" for i in (1, 2, 3)]
    assert proc.stdout.split() == [str(f) for f in frames]
    a, b = read(frames[0]), read(frames[1])
    assert np.abs(a - b).mean() > 0.01


def test_unposed_smile_differs_from_posed():
    face = scene.load_face(SAMPLES / "hero.usda")
    posed = scene.smiling_panel(face, "knowing")
    flat = scene.smiling_panel(face, "knowing", pose=False)
    np.testing.assert_allclose(posed.scalars, flat.scalars)  # colours: the deformation only
    assert np.abs(posed.points - flat.points).max() > 0.05  # geometry: turned about O
    np.testing.assert_allclose(np.linalg.norm(posed.points, axis=1), np.linalg.norm(flat.points, axis=1),
                               atol=1e-9)  # a rigid turn about O


@pytest.mark.gl
def test_when_openimageio_has_no_font_then_vtk_draws_the_tile_labels(gl, tmp_path, monkeypatch):
    from usdsmile.preview import contact


    monkeypatch.setattr(contact, "font", lambda: None)
    out = tmp_path / "sheet.png"
    result = command.inspect(SAMPLES / "hero.usda", smile="all", out=out, size=(480, 270))
    assert any("no font" in w for w in result.warnings)
    img = read(out)
    assert img.shape == (270, 480, 3)
    assert_not_blank(img)
    # no label bands: the tiles start at the top, each with VTK's title in its corner
    assert (img[:30, :150].max(axis=-1) > 0.5).sum() > 20


def test_without_any_off_screen_gl_library_inspect_says_what_to_install(monkeypatch, tmp_path):
    import ctypes

    from usdsmile.core.errors import OutputError

    def no_library(name, *a, **k):
        raise OSError(f"{name}: cannot open shared object file")

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(ctypes, "CDLL", no_library)
    monkeypatch.setattr(sys, "platform", "linux")
    with pytest.raises(OutputError, match="libegl1 libgl1-mesa-dri"):
        command.inspect(SAMPLES / "hero.usda", out=tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()
