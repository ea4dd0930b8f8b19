"""The label placer (usdsmile.preview.labels): pure 2-D geometry, no renderer."""

from __future__ import annotations

import numpy as np
import pytest

from usdsmile.preview import labels as L


def ellipse(cx, cy, rx, ry, n=200):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([cx + rx * np.cos(t), cy + ry * np.sin(t)], axis=1)


def fan(outline):
    """The outline's points plus its centre, and the fan of triangles that fills it."""
    pts = np.vstack([outline, outline.mean(axis=0)])
    n = len(outline)
    return pts, np.array([[n, i, (i + 1) % n] for i in range(n)])


def test_silhouette_covers_the_filled_triangles_and_not_the_outside():
    pts, tris = fan(ellipse(100, 100, 60, 40, n=12))  # coarse: 12 big triangles
    sil = L.Silhouette(pts, (0, 0, 200, 200), cell=4, close=0, triangles=tris)
    boxes = np.array([[95, 95, 105, 105],  # the middle
                      [150, 95, 158, 105],  # inside, near the right end (x to 160)
                      [5, 5, 30, 30],  # a corner, outside
                      [100, 150, 120, 170],  # below (y to 140)
                      [30, 90, 38, 110]])  # left of the left end (x from 40)
    assert sil.hits(boxes).tolist() == [True, True, False, False, False]
    # points alone leave the coarse mesh's inside hollow: the triangles fill it
    hollow = L.Silhouette(pts[:-1], (0, 0, 200, 200), cell=4, close=0)
    assert not hollow.hits([[80, 90, 90, 100]])[0]


def test_triangle_samples_are_no_farther_apart_than_asked():
    tri = np.array([[0, 0], [40, 0], [0, 40]], dtype=float)
    pts = L.triangle_samples(tri, [[0, 1, 2]], 4.0)
    grid = np.stack(np.meshgrid(np.arange(1, 39), np.arange(1, 39)), -1).reshape(-1, 2)
    inside = grid[grid.sum(axis=1) < 39]
    gaps = np.min(np.linalg.norm(inside[:, None] - pts[None], axis=-1), axis=1)
    assert gaps.max() <= 4.0


def test_segments_through_boxes_and_crossings():
    box = np.array([[0, 0, 10, 10]])
    segs = np.array([[[-5, 5], [15, 5]], [[-5, -5], [-1, 20]], [[5, 5], [5, 6]], [[10, -5], [10, 20]]])
    assert L.segments_hit_boxes(segs, box)[:, 0].tolist() == [True, False, True, False]
    a = np.array([[[0, 0], [10, 10]], [[0, 0], [1, 0]]])
    b = np.array([[[0, 10], [10, 0]]])
    assert L.segments_cross(a, b)[:, 0].tolist() == [True, False]


def face_like(n=21, seed=0):
    """Key points crowded in an ellipse's middle, like a front view's 21 points."""
    rng = np.random.default_rng(seed)
    outline = ellipse(266, 450, 160, 220)
    anchors = np.column_stack([rng.uniform(170, 360, n), rng.uniform(330, 560, n)])
    anchors[:4] = [[250, 400], [256, 402], [262, 398], [259, 405]]  # a tight cluster
    return [f"P{i}" for i in range(n)], anchors, outline


@pytest.mark.parametrize("seed", range(5))
def test_every_label_is_placed_inside_clear_of_the_face_and_apart(seed):
    names, anchors, outline = face_like(seed=seed)
    sizes = np.tile([28.0, 16.0], (len(names), 1))
    region = (0, 0, 533, 900)
    pts, tris = fan(outline)
    out = L.place(names, anchors, sizes, region, outline=pts, triangles=tris, gap=3)
    assert [p.label for p in out] == names  # none dropped, in order
    boxes = np.array([p.box for p in out])
    assert np.all(boxes[:, :2] >= 0) and np.all(boxes[:, 2] <= 533) and np.all(boxes[:, 3] <= 900)
    assert L.min_gap(out) >= 3 - 1e-9
    assert all(p.stage == 1 for p in out)  # room enough: all outside the face
    # off the face: no box corner inside the ellipse
    corners = boxes[:, [[0, 1], [2, 1], [0, 3], [2, 3]]].reshape(-1, 2)
    assert np.all(((corners[:, 0] - 266) / 160) ** 2 + ((corners[:, 1] - 450) / 220) ** 2 > 1)
    for p, a in zip(out, anchors):  # the leader joins the key point to its box
        assert p.leader[0] == pytest.approx(tuple(a))
        x, y = p.leader[1]
        assert p.box[0] - 1e-9 <= x <= p.box[2] + 1e-9 and p.box[1] - 1e-9 <= y <= p.box[3] + 1e-9
    # and no leader runs through another label's box
    lines = np.array([p.leader for p in out])
    hits = L.segments_hit_boxes(lines, boxes)
    np.fill_diagonal(hits, False)
    assert not hits.any()


def test_obstacles_and_segments_are_kept_clear():
    names, anchors, outline = face_like(seed=3)
    sizes = np.tile([28.0, 16.0], (len(names), 1))
    title = [0, 0, 533, 80]
    axis = [[[266, 450], [266, 100]]]  # a vertical line up through the top margin
    pts, tris = fan(outline)
    out = L.place(names, anchors, sizes, (0, 0, 533, 900), outline=pts, triangles=tris, obstacles=[title],
                  segments=axis)
    boxes = np.array([p.box for p in out])
    assert not L.boxes_overlap(boxes, [title]).any()
    assert not L.segments_hit_boxes(np.array(axis), boxes).any()


def test_when_the_outside_is_too_small_labels_go_over_the_face_not_away():
    names, anchors, outline = face_like(seed=1)
    sizes = np.tile([28.0, 16.0], (len(names), 1))
    region = (100, 225, 432, 675)  # the viewport is hardly larger than the face
    pts, tris = fan(outline)
    out = L.place(names, anchors, sizes, region, outline=pts, triangles=tris)
    assert len(out) == len(names)
    assert L.min_gap(out) >= 3 - 1e-9
    assert any(p.stage > 1 for p in out)
    assert all(p.free for p in out)


def test_place_with_fonts_shrinks_until_every_label_is_free():
    names, anchors, outline = face_like(seed=2)
    region = (0, 0, 200, 160)
    anchors = anchors * 0.25 + [20, 20]

    def measure(font):
        return np.tile([1.8 * font, font + 2.0], (len(names), 1))

    font, out = L.place_with_fonts(names, anchors, measure, [40, 30, 20, 12, 8], region)
    assert font < 40 and all(p.free for p in out) and L.min_gap(out) >= 3 - 1e-9
    # far too small a region for any size: still every label, flagged
    font, out = L.place_with_fonts(names, anchors, measure, [40], (0, 0, 60, 40))
    assert len(out) == len(names) and not all(p.free for p in out)


def test_min_gap_measures_the_distance_between_boxes():
    P = lambda b: L.Placement("x", (0, 0), b, ((0, 0), (0, 0)), 1)  # noqa: E731
    assert L.min_gap([P((0, 0, 10, 10)), P((13, 0, 20, 10))]) == pytest.approx(3)
    assert L.min_gap([P((0, 0, 10, 10)), P((13, 14, 20, 20))]) == pytest.approx(5)
    assert L.min_gap([P((0, 0, 10, 10)), P((5, 5, 20, 20))]) < 0
