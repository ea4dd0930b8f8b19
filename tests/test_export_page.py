"""``usdsmile inspect --html``'s page in a real browser: Debian's headless Chromium (through
chromedriver and selenium), driven by the page's own API (window.usdsmile), checked by the
pixels of its screenshots.

scripts/bootstrap.sh installs chromium and chromium-driver (apt) and three.js (npm ci in
web/); CI runs it, so there the test must run: it skips, naming why, only off CI.
"""

from __future__ import annotations

import io
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from usdsmile.export import page as pagemod

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
DRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=1120,720",
         "--force-device-scale-factor=1")


def _missing() -> str | None:
    if not (os.path.exists(CHROMIUM) and os.path.exists(DRIVER)):
        return "chromium and chromium-driver are not installed (scripts/bootstrap.sh installs them)"
    try:
        pagemod.three_root()
    except Exception as exc:  # noqa: BLE001 - the reason is the message
        return str(exc)
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    return None


def _need_browser():
    why = _missing()
    if why:
        if os.environ.get("CI"):
            pytest.fail(f"CI must run the browser test: {why}")
        pytest.skip(why)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    _need_browser()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in FLAGS + (f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}",):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    driver.set_script_timeout(60)
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def hero_page(tmp_path_factory):
    _need_browser()
    from usdsmile.export import write_html

    out = tmp_path_factory.mktemp("page") / "hero.html"
    result = write_html(ROOT / "samples" / "hero.usda", out, smile="knowing", bake="1:48")
    return out, result


def _open(driver, path):
    driver.get(path.resolve().as_uri())
    state = driver.execute_async_script(
        "const done = arguments[arguments.length - 1];"
        "window.usdsmile.ready.then(() => done('ready'), (e) => done('failed: ' + e));")
    assert state == "ready", state


def _shot(driver) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB"), dtype=np.float64)


def _box(img, xy, r=9) -> np.ndarray:
    x, y = int(round(xy[0])), int(round(xy[1]))
    return img[y - r:y + r + 1, x - r:x + r + 1]


def _view_left(driver, view) -> float:
    return driver.execute_script(f"return document.querySelector('#view-{view} canvas').getBoundingClientRect().left")


def test_page_is_self_contained(hero_page):
    out, result = hero_page
    text = out.read_text(encoding="utf-8")
    assert "three" in text and 'id="usdsmile-glb"' in text
    assert "http://" not in text.split("<script type=\"importmap\">")[0]  # no remote stylesheet or script
    assert 'src="http' not in text and "unpkg" not in text and "cdn" not in text.lower().split("importmap")[0]
    assert result.animations == ["knowing", "bake"]


def test_slider_moves_the_mouth_corners_and_neutral_differs_where_key_points_moved(browser, hero_page, tmp_path):
    out, _ = hero_page
    _open(browser, out)
    api = "window.usdsmile"
    assert browser.execute_script(f"return {api}.smiles") == ["knowing"]
    browser.execute_script(f"{api}.showKeyPoints(false); {api}.showLabels(false); {api}.setPose(false);")
    labels = ["LI", "RI", "LB", "LD", "RD", "LF"]
    before = {l: browser.execute_script(f"return {api}.project('{l}', 'smiling')", ) for l in labels}
    still = _shot(browser)
    browser.execute_script(f"{api}.setWeight('knowing', 1)")
    assert browser.execute_script(f"return {api}.weights()") == {"knowing": 1}
    after = {l: browser.execute_script(f"return {api}.project('{l}', 'smiling')") for l in labels}
    smiling = _shot(browser)
    from PIL import Image  # the screenshots, kept for a failing run

    Image.fromarray(still.astype(np.uint8)).save(tmp_path / "weight0.png")
    Image.fromarray(smiling.astype(np.uint8)).save(tmp_path / "weight1.png")

    # the API says the corners moved on screen (LI 8.4 mm, RI 3.8 mm); LB, LD, RD did not move
    moved = {l: float(np.hypot(*np.subtract(after[l], before[l]))) for l in labels}
    assert moved["LI"] > 2.0 and moved["RI"] > 1.0, moved
    assert max(moved["LB"], moved["LD"], moved["RD"]) < 0.3, moved
    # ... and the pixels agree: the face changed around the mouth corners, not around the
    # still key points, nor on the background
    change = {l: float(np.abs(_box(smiling, before[l]) - _box(still, before[l])).mean()) for l in labels}
    assert change["LI"] > 4.0 and change["RI"] > 1.5, change
    # LB (the left brow's middle) does not move; LD and RD (inner eye corners) neither, but the
    # eyelids beside them do, so their boxes are no control
    assert min(change["LI"], change["RI"]) > 8 * max(change["LB"], 0.05), change
    assert np.abs(smiling[5:30, -40:] - still[5:30, -40:]).max() == 0  # a corner of the page: unchanged

    # side by side: the neutral view (left) and the smiling one (right) are the same camera;
    # they differ where the key points moved
    shift = _view_left(browser, "smiling") - _view_left(browser, "neutral")
    side = {}
    for l in labels:
        xy_left = (before[l][0] - shift, before[l][1])
        side[l] = float(np.abs(_box(smiling, before[l]) - _box(smiling, xy_left)).mean())
    assert min(side["LI"], side["RI"]) > 1.5 and min(side["LI"], side["RI"]) > 8 * max(side["LB"], 0.05), side


def test_the_baked_clip_plays(browser, hero_page):
    out, _ = hero_page
    _open(browser, out)
    api = "window.usdsmile"
    assert "bake" in browser.execute_script(f"return {api}.clips")
    browser.execute_script(f"{api}.showKeyPoints(false); {api}.showLabels(false);")
    start = _shot(browser)
    at = browser.execute_script(f"{api}.seek(0); return {api}.morphWeights()")
    assert at["knowing"] == pytest.approx(0.0, abs=1e-6)
    from usdsmile.core import timing

    tl = timing.build("knowing", frames=(1, 48))
    apex_s = (tl.apex_frames()[0] - 1) / tl.fps
    apex = browser.execute_script(f"{api}.seek({apex_s}); return {api}.morphWeights()")
    assert apex["knowing"] == pytest.approx(1.0, abs=1e-3)
    mid = _shot(browser)
    li = browser.execute_script(f"return {api}.project('LI', 'smiling')")
    assert np.abs(_box(mid, li, 14) - _box(start, li, 14)).mean() > 2.0
    browser.execute_script(f"{api}.play()")
    weights = browser.execute_async_script(
        "const done = arguments[arguments.length - 1];"
        "setTimeout(() => { const w = window.usdsmile.morphWeights(); window.usdsmile.stop(); done(w); }, 400);")
    assert 0.0 < weights["knowing"] <= 1.0
