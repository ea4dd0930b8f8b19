"""What ``usdsmile inspect`` draws, checked from the renderer's own data and pixels:
every key-point label placed (none dropped) inside the image and apart from the others,
on our hero, the transferred villain and the ICT-FaceKit sample (a face we did not make);
the smiling face shaded like the neutral one; the motion panel hot where points moved."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from conftest import SAMPLES
from test_inspect import gl  # noqa: F401  (the off-screen GL fixture)

from usdsmile.core.model import ORIGIN
from usdsmile.preview import annotate, command, drawing, labels, scene

SIZE = (1600, 900)


@pytest.fixture(scope="module")
def faces(tmp_path_factory):
    from usdsmile.transfer import transfer

    villain = tmp_path_factory.mktemp("villain") / "villain.usda"
    shutil.copy(SAMPLES / "villain.usda", villain)
    transfer(SAMPLES / "hero.usda", villain, "knowing")
    return {"hero": (SAMPLES / "hero.usda", "knowing"), "villain": (villain, "knowing"),
            "ict": (SAMPLES / "ict_face.usda", "duchenne")}


def inside(box, region, tol=0.0):
    return box[0] >= region[0] - tol and box[1] >= region[1] - tol and box[2] <= region[2] + tol \
        and box[3] <= region[3] + tol


@pytest.mark.gl
@pytest.mark.parametrize("which", ["hero", "villain", "ict"])
def test_every_label_is_drawn_inside_the_image_and_apart_in_front_views(gl, faces, which):  # noqa: F811
    path, smile = faces[which]
    face = scene.load_face(path)
    panels, title, columns = command._panels(face, smile, None, True)
    built = drawing.build_scene(panels, size=SIZE, view="front", title=title, columns=columns)
    try:
        img = drawing.screenshot(built)
        want = set(face.rig.labels) | {ORIGIN}
        assert len(want) == 21
        assert sorted(built.placements) == [0, 1]  # neutral and smiling are labelled, motion is not
        every = []
        for viewport, placed in built.placements.items():
            renderer = built.plotter.renderers[viewport]
            region = annotate.viewport_pixels(renderer, SIZE)
            assert {p.label for p in placed} == want, f"viewport {viewport} lacks labels"
            # the placer projected with the renderer's camera: where vtkCoordinate puts the markers
            seen = drawing.keypoint_pixels(built, viewport)
            for p in placed:
                assert np.hypot(*(np.subtract(p.anchor, seen[p.label]))) < 0.75, p
                assert p.free, f"{p.label} found no free place"
                assert inside(p.box, region), (p.label, p.box, region)
                assert inside(p.box, (0, 0, SIZE[0], SIZE[1]))
                # drawn where placed: a dark box with light text in it
                x0, y0, x1, y1 = (int(round(v)) for v in p.box)
                patch = img[y0 + 1:y1 - 1, x0 + 1:x1 - 1].max(axis=-1).astype(int)
                assert patch.max() > 180 and np.median(patch) < 90, (p.label, np.median(patch), patch.max())
            assert labels.min_gap(placed) >= annotate.GAP - 1e-6
            boxes = np.array([p.box for p in placed])
            anchors = np.array([p.anchor for p in placed])
            covered = ((anchors[:, None, 0] > boxes[None, :, 0]) & (anchors[:, None, 0] < boxes[None, :, 2])
                       & (anchors[:, None, 1] > boxes[None, :, 1]) & (anchors[:, None, 1] < boxes[None, :, 3]))
            assert not covered.any(), "a label hides a key point"
            every += placed
        assert labels.min_gap(every) >= annotate.GAP - 1e-6  # and none reaches into the next viewport
    finally:
        built.close()


def _nearest_vertex(built, viewport, points, shape):
    """(h, w) index of the nearest vertex that projects into each pixel (-1: none)."""
    px = annotate.project(built.plotter.renderers[viewport], built.size, points)
    x, y = np.round(px[:, 0]).astype(int), np.round(px[:, 1]).astype(int)
    ok = (x >= 0) & (y >= 0) & (x < shape[1]) & (y < shape[0])
    order = np.argsort(-px[:, 2])  # far first, so the nearest is written last
    order = order[ok[order]]
    out = np.full(shape, -1)
    for dy in (-1, 0, 1):  # each vertex covers its 3x3 pixels: the mesh is coarser than the image
        for dx in (-1, 0, 1):
            yy, xx = np.clip(y[order] + dy, 0, shape[0] - 1), np.clip(x[order] + dx, 0, shape[1] - 1)
            out[yy, xx] = order
    return out


def _dilate(mask, r):
    out = mask.copy()
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out |= np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    return out


@pytest.mark.gl
@pytest.mark.parametrize("which", ["hero", "ict"])
def test_smiling_face_is_shaded_like_the_neutral_and_motion_shows_where_it_moved(gl, faces, which):  # noqa: F811
    path, smile = faces[which]
    face = scene.load_face(path)
    panels = [scene.neutral_panel(face), scene.smiling_panel(face, smile, pose=False),
              scene.motion_panel(face, smile)]
    size = (1200, 600)
    built = drawing.build_scene(panels, size=size, view="front", labels=False, columns=3)
    try:
        img = drawing.screenshot(built).astype(np.float64)
        w = size[0] // 3
        magnitude = panels[2].scalars
        top = magnitude.max()
        near = _nearest_vertex(built, 0, panels[0].points, img.shape[:2])
        skin = near >= 0
        still = skin & (magnitude[np.maximum(near, 0)] < 0.03 * top)
        moving = skin & (magnitude[np.maximum(near, 0)] > 0.3 * top)
        # away from markers, the axes, arrows and anything that moved
        kp = np.array(list(drawing.keypoint_pixels(built, 0).values()))
        marks = np.zeros(img.shape[:2], bool)
        for x, y in kp:
            marks[max(0, int(y) - 12):int(y) + 13, max(0, int(x) - 12):int(x) + 13] = True
        keep = still & ~_dilate(~still & skin, 3) & ~marks
        keep[:, w:] = False
        assert keep.sum() > 2000, f"only {keep.sum()} still skin pixels to compare"
        ys, xs = np.nonzero(keep)
        neutral, smiling, heat = img[ys, xs], img[ys, xs + w], img[ys, xs + 2 * w]
        diff = np.abs(neutral - smiling).max(axis=1)
        sat = lambda c: c.max(axis=1) - c.min(axis=1)  # noqa: E731
        ym, xm = np.nonzero(moving & ~marks)
        hot = img[ym, xm + 2 * w]
        print(f"{which}: {len(diff)} still pixels, |neutral - smiling| median {np.median(diff):g}, "
              f"95th {np.percentile(diff, 95):g}; saturation moving {sat(hot).mean():.1f} vs still {sat(heat).mean():.1f}")
        assert np.median(diff) <= 2 and np.percentile(diff, 95) <= 8, (np.median(diff), np.percentile(diff, 95))
        # and the smiling skin is not coloured: as grey as the neutral
        assert abs(sat(smiling).mean() - sat(neutral).mean()) < 3
        # the motion panel: warm and varied where the face moved, pale where it did not
        assert len(hot) > 500
        assert (sat(hot).mean() - sat(heat).mean()) > 60, (sat(hot).mean(), sat(heat).mean())
        assert hot.std(axis=0).max() > 10  # not one flat colour
    finally:
        built.close()


def test_titles_and_sheet_labels_are_fitted_not_clipped():
    import OpenImageIO as oiio

    from usdsmile.preview import contact

    caption = "smiling (head turn -20.42, -10.82, 15.21 deg XYZ)"
    for width in (400, 200, 120, 60):
        text, size = annotate.fit_text(caption, 18, width)
        assert all(annotate.text_size(line, size)[0] <= width for line in text.split("\n")), (width, text)
        assert text.replace("\n", " ") == caption  # wrapped, nothing lost
    if contact.font() is None:
        pytest.skip("OpenImageIO has no font here")
    label = "hero.usda: paper_table4 (custom set), fapu mode"
    for width in (600, 240, 120):
        text, size = contact.fit_label(label, 20, width)
        face = "" if contact.font() == "(default)" else contact.font()
        assert oiio.ImageBufAlgo.text_size(text, size, face).width <= width
        assert text == label or text.endswith("...")


def test_arrow_scale_is_a_round_factor_that_brings_the_longest_arrow_to_reach():
    assert scene.arrow_scale([0.134, 0.01]) == 2  # the hero's knowing smile: 0.27 ES
    assert scene.arrow_scale([0.02]) == 20
    assert scene.arrow_scale([0.78]) == 1  # already long: true length
    assert scene.arrow_scale([]) == 1
    for top in np.geomspace(1e-3, 0.39, 40):
        k = scene.arrow_scale([top])
        assert k * top <= scene.ARROW_REACH * 1.000001 and k * top > scene.ARROW_REACH / 2.01


def test_colour_bar_ticks_are_decades_and_ends_in_order():
    from usdsmile.preview.colourbar import ticks

    t = ticks(0.086, 8.6)
    assert [round(v, 3) for v, _ in t] == [0.1, 1.0, 8.6]  # 0.086 is too close to 0.1 to be labelled
    assert [round(v, 3) for v, _ in ticks(0.19, 19)] == [0.19, 1.0, 10.0, 19.0]
    positions = [p for _, p in t]
    assert positions == sorted(positions) and positions[0] >= 0 and positions[-1] == pytest.approx(1.0)
