"""The lid and lip margins as the target's own geometry shows them (pure numpy/scipy).

The template fit puts every key point near its place; the eyelid centres and the inner
lip centres are then re-found on a front depth map of the target drawn in the fitted
face frame (:mod:`usdsmile.mesh.depthmap`). An *opening* is what the front view sees
through the face: no surface (a hole) or a surface far behind the lids or lips (an eye
or mouth socket). The upper lid centre is the first surface above the opening in the
column midway between the eye corners, the lower lid centre the first below it: the
visible lid margin, not the outer lid surface. J and K are found the same way in the
midline column of the mouth; a closed mouth shows no opening, and J and K go either side
of the deepest point of the lip crease. When the template's guess is off the opening (its
plane tilted), the opening is told by its own column (a grey closing) instead. The eye
corners are the opening's ends, the lip corners the lip line's; the brows stay put.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from usdsmile.mesh.depthmap import DepthMap, render

#: an opening is this many eye widths behind the margin's plane (or no surface at all)
DEEP = 0.035
#: depth-map pixel, in eye widths
STEP = 1.0 / 400.0
#: a lip crease this deep (eye widths, against the lips either side) still counts as the lip line
GROOVE = 0.008
#: the eye opening: surface this far (eye widths) behind a vertical closing this tall
SOCKET_DEEP, SOCKET_SPAN = 0.08, 0.2
#: the inner canthus crease: followed while deeper than CREASE_END (eye widths); when it
#: gets deeper than CREASE_MIN somewhere, the corner is its groove-weighted middle (else
#: the opening's end)
CREASE_END, CREASE_MIN = 0.001, 0.004
#: the mouth's plane-free opening: a valley narrower than this (eye widths) between the lips
LIP_SPAN = 0.1
#: how far (eye widths) up and down the mouth's middle to look for its opening
MOUTH_SEEK = 0.2


@dataclass
class Found:
    position: np.ndarray  # mesh-local
    triangle: int  # index into target.triangles
    bary: np.ndarray
    quality: float  # 1: seen on the mesh; < 1: the template's guess
    how: str


def snap_points(target, pts):
    from usdsmile.mesh.surface import snap

    tri, bary, q, _ = snap(target.points, pts, target.triangles)
    return tri, bary, q


def _plane(pts: np.ndarray) -> np.ndarray:
    """z = a + b x + c y through face-frame points (least squares)."""
    a = np.c_[np.ones(len(pts)), pts[:, 0], pts[:, 1]]
    return np.linalg.lstsq(a, pts[:, 2], rcond=None)[0]


def _opening(dm: DepthMap, plane: np.ndarray, ew: float) -> np.ndarray:
    h, w = dm.depth.shape
    cols, rows = np.meshgrid(np.arange(w), np.arange(h))
    x, y = dm.xy(rows, cols)
    ref = plane[0] + plane[1] * x + plane[2] * y
    return ~dm.hit | (dm.depth < ref - DEEP * ew)


def _column_edges(open_mask: np.ndarray, comp: np.ndarray, col: int, row: int):
    """Rows just above and just below the opening run through (row, col) in ``col``."""
    column = comp[:, col]
    if not column[row]:
        return None
    top = row
    while top + 1 < len(column) and column[top + 1]:
        top += 1
    bottom = row
    while bottom - 1 >= 0 and column[bottom - 1]:
        bottom -= 1
    if top + 1 >= len(column) or bottom - 1 < 0:
        return None
    return top + 1, bottom - 1


def _pixel_point(dm: DepthMap, tris: np.ndarray, pts: np.ndarray, row: int, col: int):
    t = int(dm.triangle[row, col])
    if t < 0:
        return None
    b = dm.bary[row, col]
    return t, b, b @ pts[tris[t]]


def _margin_point(dm: DepthMap, tris, pts, face_pts, row: int, col: int, away: int, rows: int = 4):
    """The margin exactly, not to the pixel: the lowest (``away`` +1, an upper margin) or the
    highest (-1) point, in the pixel column's plane, of the triangles seen in the ``rows``
    pixels from ``row`` away from the opening (the margin's surface is steep there, so a
    pixel's depth alone could be anywhere on the lid's or lip's rounded edge)."""
    x = dm.xy(row, col)[0]
    seen = {int(dm.triangle[r, col]) for r in range(row, row + away * rows, away)
            if 0 <= r < dm.depth.shape[0] and dm.triangle[r, col] >= 0}
    best = None
    for t in sorted(seen):
        v = face_pts[tris[t]]
        for i, j in ((0, 1), (1, 2), (2, 0)):
            di, dj = v[i, 0] - x, v[j, 0] - x
            if di * dj > 0 or di == dj:
                continue  # the edge does not cross the column's plane
            f = di / (di - dj)
            y = v[i, 1] + f * (v[j, 1] - v[i, 1])
            key = (away * y, t, i)
            if best is None or key < best[0]:
                bary = np.zeros(3)
                bary[i], bary[j] = 1.0 - f, f
                best = (key, t, bary)
    if best is None or abs(best[0][0] * away - dm.xy(row, col)[1]) > 2 * dm.step:
        return _pixel_point(dm, tris, pts, row, col)
    _, t, bary = best
    return t, bary, bary @ pts[tris[t]]


def _seed(open_mask: np.ndarray, dm: DepthMap, x: float, y: float, reach: int):
    """The opening pixel nearest (x, y) in the column of x, within ``reach`` rows."""
    row, col = dm.cell(x, y)
    h, w = open_mask.shape
    if not (0 <= col < w):
        return None
    for dr in range(reach + 1):
        for r in (row - dr, row + dr):
            if 0 <= r < h and open_mask[r, col]:
                return r, col
    return None


def _crease(dm: DepthMap, plane, col: int, row: int, reach: int):
    """The deepest surface point of ``col`` near ``row`` (a closed lid or lip line)."""
    h = dm.depth.shape[0]
    lo, hi = max(row - reach, 1), min(row + reach, h - 2)
    x, _ = dm.xy(0, col)
    ys = dm.y0 + np.arange(lo, hi + 1) * dm.step
    rel = dm.depth[lo:hi + 1, col] - (plane[0] + plane[1] * x + plane[2] * ys)
    if not np.all(np.isfinite(rel)):
        return None
    k = int(np.argmin(rel))
    if k in (0, len(rel) - 1):
        return None  # no crease in reach: the surface only slopes
    return lo + k


def _local_opening(dm: DepthMap, ew: float, seek_ew: float) -> np.ndarray:
    """No surface, or a surface ``DEEP`` behind a vertical grey closing ``LIP_SPAN`` tall (the
    mouth: it fills the line between the lips, not the fall under the nose or over the chin)
    or the eye's socket mask: an opening told by its own column, plane-free."""
    if not seek_ew:
        return _socket(dm, ew)
    z = np.where(dm.hit, dm.depth, (dm.depth[dm.hit].min() if dm.hit.any() else 0.0) - ew)
    k = int(round(LIP_SPAN * ew / dm.step)) | 1
    return ~dm.hit | (ndimage.grey_closing(z, size=(k, 1)) - z > DEEP * ew)


def _edges(dm: DepthMap, mask: np.ndarray, xm: float, yc: float, reach: int, sides, first: bool):
    """(top, bottom, column) of the opening of ``mask`` in the column of ``xm``: the one nearest
    ``yc`` (``first``), else the widest that crosses that column; ``sides`` (the mouth: the
    window's first and last column between the corners) an opening must not reach."""
    row, col = dm.cell(xm, yc)
    h, w = mask.shape
    if not (0 <= col < w):
        return None
    lab, _ = ndimage.label(mask)
    if first:
        seed = _seed(mask, dm, xm, yc, max(reach, 3))
        if seed is None:
            return None
    else:  # the widest opening through the column within reach (a lip line spans the mouth)
        rows = [r for r in range(max(row - reach, 0), min(row + reach, h - 1) + 1) if mask[r, col]]
        if not rows:
            return None
        width = {k: np.ptp(np.nonzero((lab == k).any(axis=0))[0]) for k in {lab[r, col] for r in rows}}
        seed = (min(rows, key=lambda r: (-width[lab[r, col]], abs(r - row), r)), col)
    comp = lab == lab[seed]
    if sides and (comp[:, max(sides[0], 0)].any() or comp[:, min(sides[1], w - 1)].any()):
        return None  # reaches past the corners: not the mouth's opening
    edges = _column_edges(mask, comp, seed[1], seed[0])
    return None if edges is None else (*edges, seed[1])


def _pair(target, face_pts, guess_face, upper, lower, corners, ew, reach_ew, seek_ew=0.0, local=True):
    """Upper and lower margin points in the column midway between ``corners``.

    ``seek_ew`` > 0 (the mouth): look for the opening that far up and down the column (a
    jaw may hang open well below the template's lips), in a window as wide as the corners,
    keeping only an opening that ends before the window's sides (between the corners).
    """
    tris = target.triangles
    a, b = guess_face[corners[0]], guess_face[corners[1]]
    # a quarter pixel off the middle: a symmetric mesh has edges on the midline, and a
    # pixel on an edge could go to either triangle when the asset is turned
    xm = (a[0] + b[0]) / 2 + 0.25 * STEP * ew
    yc = (guess_face[upper][1] + guess_face[lower][1]) / 2
    half = max(reach_ew, seek_ew + 0.05) * ew
    side = (abs(a[0] - b[0]) / 2 + 0.1 * ew) if seek_ew else 0.02 * ew
    dm = render(face_pts, tris, xm - side, xm + side, yc - half, yc + half, STEP * ew,
                z_min=min(g[2] for g in guess_face.values()) - 0.5 * ew)
    col = dm.cell(xm, yc)[1]
    pts4 = np.array([guess_face[l] for l in (corners[0], upper, corners[1], lower)])
    plane = _plane(pts4)
    open_mask = _opening(dm, plane, ew)
    # (a closed mouth's inner-lip points may meet or cross: at least a few hundredths of an eye width)
    gap_rows = max(abs(guess_face[upper][1] - guess_face[lower][1]), 0.03 * ew) / dm.step
    reach = int(round(gap_rows)) + 3
    if seek_ew:
        reach = max(reach, int(round(seek_ew * ew / dm.step)))
    if seek_ew:  # between the corners only
        c0, c1 = dm.cell(min(a[0], b[0]) + 0.03 * ew, yc)[1], dm.cell(max(a[0], b[0]) - 0.03 * ew, yc)[1]
        open_mask[:, :max(c0, 0)] = False
        open_mask[:, c1 + 1:] = False
    # the opening against the plane of the template's points, else against the column's own
    # surroundings (a template guess off the lid or lip line tilts that plane)
    for mask in (open_mask, None) if local else (open_mask,):
        if mask is None:  # the template's own lips first (a closed mouth), then plane-free
            near = _pair(target, face_pts, guess_face, upper, lower, corners, ew, reach_ew, local=False) \
                if seek_ew else None
            if near is not None:
                return near
            mask = _local_opening(dm, ew, seek_ew)
        # the plane's opening must end between the corners (the cheeks beyond them fall away
        # behind the lips), the column's own may go on to the window's sides (0.1 beyond them)
        sides = seek_ew and ((c0, c1) if mask is open_mask else (0, mask.shape[1] - 1))
        found = _edges(dm, mask, xm, yc, reach, sides, first=mask is open_mask)
        if found is None:
            continue
        top, bottom, c = found
        if mask is not open_mask and seek_ew and dm.hit[bottom + 1:top, c].all():
            # no hole, only a groove: closed lips, either side of its deepest point
            row = bottom + 1 + int(np.argmin(dm.depth[bottom + 1:top, c]))
            up = _pixel_point(dm, tris, target.points, row + 1, c)
            lo = _pixel_point(dm, tris, target.points, row - 1, c)
            if up is not None and lo is not None and up[0] != lo[0]:
                return up, lo, "either side of the closed crease"
            continue
        if seek_ew:  # the lips: thick and rounded, the pixel's surface point
            up = _pixel_point(dm, tris, target.points, top, c)
            lo = _pixel_point(dm, tris, target.points, bottom, c)
        else:  # the lids: thin and steep at the margin, the margin exactly
            up = _margin_point(dm, tris, target.points, face_pts, top, c, +1)
            lo = _margin_point(dm, tris, target.points, face_pts, bottom, c, -1)
        if up is not None and lo is not None:
            return up, lo, "margin above/below the opening"
    if seek_ew:  # neither the opening nor the lips' crease (the template's or the mesh's own)
        return None
    row = _crease(dm, plane, col, dm.cell(xm, yc)[0], reach)
    if row is not None:
        up = _pixel_point(dm, tris, target.points, row + 1, col)
        lo = _pixel_point(dm, tris, target.points, row - 1, col)
        deep = abs(dm.depth[row + 1, col] - dm.depth[row - 1, col]) > DEEP * ew  # one side in a socket
        if up is not None and lo is not None and up[0] != lo[0] and not deep:
            return up, lo, "either side of the closed crease"
    return None


def _socket(dm: DepthMap, ew: float) -> np.ndarray:
    """What the front view sees through the lids: no surface, or a surface deep behind its
    column's surroundings (a vertical grey closing ``SOCKET_SPAN`` tall fills any valley
    narrower than that: the eye socket does, the broad fall of the temple or the nose's
    side does not, so the mask does not leak out of the eye's corners)."""
    z = np.where(dm.hit, dm.depth, (dm.depth[dm.hit].min() if dm.hit.any() else 0.0) - ew)
    k = int(round(SOCKET_SPAN * ew / dm.step)) | 1
    return ~dm.hit | (ndimage.grey_closing(z, size=(k, 1)) - z > SOCKET_DEEP * ew)


def _eye_corner(target, face_pts, guess_face, side, ew, inner: bool):
    """An end of the eye opening, if the opening shows: the outer end (the lateral canthus),
    or the inner end followed towards the nose along the lids' closed crease (a caruncle
    modelled as skin ends the opening short of the canthus): the corner is the crease's
    middle, weighted by its depth."""
    d, e, f, g = (guess_face[f"{side}{c}"] for c in "DEFG")
    sign = (1.0 if side == "L" else -1.0) * (-1.0 if inner else 1.0)  # + away from the nose
    corner = d if inner else f
    xm, yc = (d[0] + f[0]) / 2, (e[1] + g[1]) / 2
    lo_x, hi_x = sorted((xm, corner[0] + sign * 0.12 * ew))
    dm = render(face_pts, target.triangles, lo_x, hi_x, yc - 0.2 * ew, yc + 0.2 * ew, STEP * ew,
                z_min=min(d[2], f[2]) - 0.5 * ew)
    open_mask = _socket(dm, ew)
    seed = _seed(open_mask, dm, xm, yc, int(0.08 * ew / dm.step))
    if seed is None:
        return None
    lab, _ = ndimage.label(open_mask)
    rows, cols = np.nonzero(lab == lab[seed])
    ext = cols.max() if sign > 0 else cols.min()
    h, w = open_mask.shape
    if ext in (0, w - 1) or rows.min() == 0 or rows.max() == h - 1:
        return None  # runs out of the window: not a closed opening
    row = int(np.median(rows[cols == ext]))
    step = 1 if sign > 0 else -1
    col = int(ext + step)
    if inner:  # the crease beyond the opening's end
        gap = max(int(round(0.01 * ew / dm.step)), 2)
        depth = np.where(dm.hit, dm.depth, -np.inf)
        r, c, path = row, col, []
        while 0 <= c + step < w:
            lo, hi = max(r - 1, gap), min(r + 1, h - 1 - gap)
            rr = lo + int(np.argmin(depth[lo:hi + 1, c + step]))
            around = (depth[rr - gap, c + step] + depth[rr + gap, c + step]) / 2
            groove = around - depth[rr, c + step]
            if not (np.isfinite(groove) and groove > CREASE_END * ew) or abs(c - col) * dm.step > 0.08 * ew:
                break
            r, c = rr, c + step
            path.append((groove, r, c))
        deepest = max((p[0] for p in path), default=0.0)
        if deepest > CREASE_MIN * ew:  # the crease's groove-weighted middle
            wts = np.array([p[0] for p in path]) - CREASE_END * ew
            mid = float(wts @ np.array([p[2] for p in path]) / wts.sum())
            _, row, col = min(path, key=lambda p: (abs(p[2] - mid), p[2]))
    else:  # out of the fold: on while the surface still rises steeply (over 63 degrees)
        depth = np.where(dm.hit, dm.depth, -np.inf)
        for _ in range(int(0.02 * ew / dm.step)):
            if not (0 <= col + step < w and depth[row, col + step] - depth[row, col] > 2 * dm.step):
                break
            col += step
    hit = _pixel_point(dm, target.triangles, target.points, row, col)
    if hit is None:
        return None
    x, y = dm.xy(row, col)
    if np.hypot(x - corner[0], y - corner[1]) > 0.08 * ew:
        return None
    return hit


def _lip_corners(target, face_pts, guess_face, ew):
    """Both ends of the lip line: the mouth opening or the closed crease, followed sideways
    from the middle of the mouth until the groove fades (the commissures)."""
    j, k = guess_face["J"], guess_face["K"]
    li, ri = guess_face["LI"], guess_face["RI"]
    yc = (j[1] + k[1]) / 2
    half = 0.22 * ew
    step = STEP * ew * 1.5
    dm = render(face_pts, target.triangles, ri[0] - half, li[0] + half, yc - half, yc + half, step,
                z_min=min(li[2], ri[2]) - 0.5 * ew)
    h, w = dm.depth.shape
    gap = max(int(round(0.02 * ew / step)), 2)
    depth = np.where(dm.hit, dm.depth, -np.inf)
    row0, col0 = dm.cell(0.0, yc)
    if not (gap <= row0 < h - gap and 0 <= col0 < w):
        return {}
    found = {}
    for side, sign in (("LI", 1), ("RI", -1)):
        row, last = row0, None
        miss, seen_open, crease = 0, False, 0
        for col in range(col0, w if sign > 0 else -1, sign):
            lo, hi = max(row - 1, gap), min(row + 1, h - 1 - gap)
            window = depth[lo:hi + 1, col]
            rows = lo + np.nonzero(window == window.min())[0]
            r = int(rows[np.argmin(np.abs(rows - row))])  # ties (inside an opening): stay level
            if not np.isfinite(depth[r, col]):  # in the opening
                row, last, miss, seen_open, crease = r, (r, col), 0, True, 0
                continue
            around = (depth[r - gap, col] + depth[r + gap, col]) / 2
            groove = around - depth[r, col] if np.isfinite(around) else np.inf  # inf: the opening's edge
            if groove > GROOVE * ew:
                row, last, miss = r, (r, col), 0
                crease += int(np.isfinite(around))
            else:
                miss += 1
                if miss > gap:
                    break
        if last is None or (seen_open and crease * step < 0.03 * ew):
            continue  # the line ends at (or just past) a hole's rim: keep the template's corner
        x, y = dm.xy(*last)
        guess = guess_face[side]
        if np.hypot(x - guess[0], y - guess[1]) > 0.2 * ew:
            continue
        hit = _pixel_point(dm, target.triangles, target.points, *last)
        if hit is not None:
            found[side] = hit
    return found


def refine(target, guess: dict, axes: np.ndarray, eye_width: float) -> dict[str, Found]:
    """Key points on the target: the template's guess, the lids and inner lips re-found."""
    labels = list(guess)
    tri, bary, q = snap_points(target, np.array([guess[l] for l in labels]))
    out = {l: Found(q[i], int(tri[i]), bary[i], 0.8 if l[-1] in "EGJK" else 1.0, "template fit")
           for i, l in enumerate(labels)}
    origin = (out["LD"].position + out["RD"].position) / 2
    face_pts = (target.points - origin) @ axes.T
    guess_face = {l: (out[l].position - origin) @ axes.T for l in labels}
    for side in "LR":  # the corners first: the lid centres are midway between them
        for label, inner, how in ((f"{side}F", False, "outer end of the eye opening"),
                                  (f"{side}D", True, "inner end of the eye opening and its crease")):
            corner = _eye_corner(target, face_pts, guess_face, side, eye_width, inner)
            if corner is not None:
                t, b, p = corner
                out[label] = Found(p, t, b, 1.0, how)
    guess_face.update({l: (out[l].position - origin) @ axes.T for l in ("LD", "LF", "RD", "RF")})
    jobs = [("LE", "LG", ("LD", "LF"), 0.15, 0.0), ("RE", "RG", ("RD", "RF"), 0.15, 0.0),
            ("J", "K", ("LI", "RI"), 0.12, MOUTH_SEEK)]
    for upper, lower, corners, reach, seek in jobs:
        found = _pair(target, face_pts, guess_face, upper, lower, corners, eye_width, reach, seek)
        if found is None and not seek:  # the template's lids off the opening: look around the corners'
            shift = np.array([0.0, (guess_face[corners[0]][1] + guess_face[corners[1]][1]
                                    - guess_face[upper][1] - guess_face[lower][1]) / 2, 0.0])
            moved = {**guess_face, upper: guess_face[upper] + shift, lower: guess_face[lower] + shift}
            found = _pair(target, face_pts, moved, upper, lower, corners, eye_width, 2 * reach)
        if found is None:
            continue
        (tu, bu, pu), (tl, bl, pl), how = found
        out[upper] = Found(pu, tu, bu, 1.0, how)
        out[lower] = Found(pl, tl, bl, 1.0, how)
    if out["J"].how != "template fit":  # the lip line was seen: follow it to the corners
        guess_face.update({l: (out[l].position - origin) @ axes.T for l in ("J", "K")})
        for label, (t, b, p) in _lip_corners(target, face_pts, guess_face, eye_width).items():
            out[label] = Found(p, t, b, 1.0, "end of the lip line")
    return out
