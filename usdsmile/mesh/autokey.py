"""Automatic key points on any face mesh (pure numpy/scipy; ``author --auto``).

:func:`place` takes the mesh-local points and triangles of a face mesh and the stage's
up direction in mesh-local space, and returns the paper's key points as surface
positions with triangle bindings (pupils on an eyeball piece when there is one), a
confidence per point and the fit's figures. No texture, any topology, unit, up axis
and placement; the eyes and the mouth may be open (holes or sockets) or closed.

How (each step deterministic, so a rerun gives identical bindings):

1. the skin: the largest connected piece; refuse empty, non-manifold, several heads;
2. a first pose: the mirror plane nearest the stage's up, both fronts and both ups,
   three scales from the head's width, each refined by similarity ICP of the canonical
   template (``facefit``), the best score wins; refuse upside-down, rolled, not a face;
3. a non-rigid fit of the template, whose key-point vertices are carried over;
4. the eyes and the mouth re-found on the target itself (``margins``): a front depth
   map in the fitted face frame shows the lid and lip openings (holes, sockets) or the
   closed crease; lid points go on the visible lid margin, corners at the ends;
5. refuse key points out of anatomical order and fits with a high residual.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usdsmile.core.tolerances import LIPS_CROSS  # J may sit this far below K (pressed lips)
from usdsmile.core.errors import AssetError, KeyPointError
from usdsmile.mesh import facefit, facepose, margins

LABELS = ("LA", "LB", "LC", "RA", "RB", "RC", "LD", "LE", "LF", "LG", "RD", "RE", "RF", "RG",
          "LI", "RI", "J", "K")

#: refusal thresholds (documented in docs/author.md)
MAX_POSE_SCORE = 0.45  # similarity fit: mean truncated squared distance (see facefit.pose_score)
MAX_RESIDUAL = 0.03  # non-rigid fit: median template-to-surface distance, in eye widths
MAX_TILT_DEG = 45.0  # the face's up against the stage's up


@dataclass
class Placed:
    label: str
    position: np.ndarray  # mesh-local
    triangle: int = -1  # index into the triangles given to place()
    bary: np.ndarray | None = None
    vertex: int | None = None  # pupils: an eyeball vertex
    confidence: float = 0.0
    how: str = ""


@dataclass
class AutoResult:
    points: dict[str, Placed]
    axes: np.ndarray  # (3, 3) rows x, y, z of the fitted face frame, mesh-local
    scale: float  # template-to-target scale
    eye_width: float  # |LF - RF| in mesh units
    pose_score: float
    residual: float  # median fit distance in eye widths
    tilt_deg: float
    figures: dict = field(default_factory=dict)


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def place(points, triangles, up, *, eyes: bool = True) -> AutoResult:
    """Key points on the face mesh ``(points, triangles)``; ``up`` is the stage's up in mesh space."""
    pts = np.asarray(points, dtype=np.float64)
    tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    up = _unit(up)
    parts = facepose.pieces(pts, tris)
    facepose.check_heads(pts, parts)
    skin_tri = np.nonzero(parts.labels[tris[:, 0]] == parts.skin)[0]
    skin_tris = tris[skin_tri]
    facepose.check_manifold(skin_tris)
    target = facefit.Target.of(pts, skin_tris)
    skin_pts = pts[np.unique(skin_tris)]
    size = float(np.linalg.norm(skin_pts.max(axis=0) - skin_pts.min(axis=0)))
    if size <= 0:
        raise AssetError("the face's surface has no extent")
    areas = facepose.triangle_areas(pts, skin_tris)
    w = np.zeros(len(pts))
    for c in range(3):
        np.add.at(w, skin_tris[:, c], areas / 3)
    used = np.unique(skin_tris)
    best = _search(target, pts[used], w[used], up, size)
    if best[4] > MAX_POSE_SCORE or not np.isfinite(best[4]):
        # a face lying on its side or its back? name it rather than "no face"
        others = [a for a in np.eye(3) if abs(a @ up) < 0.9]
        alt = min((_search(target, pts[used], w[used], _unit(a - (a @ up) * up), size) for a in others[:2]),
                  key=lambda b: b[4], default=None)
        if alt is not None and alt[4] <= MAX_POSE_SCORE:
            best = alt
    _, r, s, t, score, mirror_err = best
    if not np.isfinite(score) or score > MAX_POSE_SCORE or not s > 0:
        raise AssetError(f"no face found on the mesh (the template fits it badly: score {score:.2f}, "
                         f"a face scores below {MAX_POSE_SCORE})")
    tpl = facefit.template()
    fitted_up = r[:, 1]
    tilt = float(np.degrees(np.arccos(np.clip(fitted_up @ up, -1, 1))))
    if tilt > 135.0:
        raise AssetError(f"the face is upside down against the stage's up axis ({tilt:.0f} degrees)")
    if tilt > MAX_TILT_DEG:
        raise AssetError(f"the face is rolled or pitched {tilt:.0f} degrees from the stage's up axis "
                          f"(at most {MAX_TILT_DEG:.0f} can be recovered)")
    eye_width = s * tpl.eye_width
    x0 = facefit.transform(tpl.points, r, s, t)
    x = facefit.nonrigid_fit(target, x0, eye_width)
    resid = facefit.fit_residual(target, x, eye_width)
    core = np.asarray([tpl.keyvertices[l] for l in LABELS])
    residual = float(np.median(resid))
    if residual > MAX_RESIDUAL:
        raise AssetError(f"the face template does not fit the mesh closely (median distance "
                          f"{residual:.3f} eye widths, at most {MAX_RESIDUAL})")
    guess = {l: x[tpl.keyvertices[l]] for l in LABELS}
    placed = margins.refine(target, guess, r.T, eye_width)
    # confidence: the fit's local residual and whether the feature was seen on the mesh
    out: dict[str, Placed] = {}
    for label, v in zip(LABELS, core):
        p = placed[label]
        local = resid[_near(x, v, 0.08 * eye_width)]
        c = float(np.clip(1.0 - np.mean(local) / 0.05, 0.0, 1.0))
        out[label] = Placed(label, p.position, int(skin_tri[p.triangle]), p.bary, None,
                            round(c * p.quality, 3), p.how)
    axes = _frame_axes(out)
    if eyes:
        for label, side in (("LH", "L"), ("RH", "R")):
            pupil = _pupil(pts, tris, parts, out, side, axes, eye_width)
            if pupil is not None:
                out[label] = pupil
    _check_order(out, axes, eye_width)
    return AutoResult(out, axes, s, float(np.linalg.norm(out["LF"].position - out["RF"].position)),
                      score, residual, tilt, {"mirror_error": mirror_err, "skin_points": int(len(used))})


def _search(target, pts, w, up, size):
    """The best template pose with up along +-``up``: (key, r, s, t, score, mirror error)."""
    tpl = facefit.template()
    normal, offset, mirror_err = facepose.mirror_plane(pts, w, up, size)
    best = None
    tw = float(tpl.points[:, 0].max() - tpl.points[:, 0].min())
    for up_sign in (1.0, -1.0):
        for front_sign in (1.0, -1.0):
            axes = facepose.face_axes(up, normal, front_sign, up_sign)
            tip = facepose.nose_tip(pts, axes, normal, offset, size)
            xs = pts @ axes[0]
            width = float(np.quantile(xs, 0.99) - np.quantile(xs, 0.01))
            for shrink in (1.0, 0.8, 0.64):
                s = shrink * width / tw
                r = axes.T
                t = tip - s * (r @ tpl.points[facefit.NOSE_TIP])
                r2, s2, t2, score = facefit.similarity_icp(target, r, s, t, iterations=12)
                score = score if np.isfinite(score) else np.inf
                key = (round(score, 12), up_sign < 0, front_sign < 0, -shrink)
                if best is None or key < best[0]:
                    best = (key, r2, s2, t2)
    key, r, s, t = best
    r, s, t, score = facefit.similarity_icp(target, r, s, t, iterations=40)
    return key, r, s, t, (score if np.isfinite(score) else np.inf), mirror_err


def _near(x, v, radius):
    d = np.linalg.norm(x - x[v], axis=1)
    return d <= radius


def _frame_axes(p: dict[str, Placed]) -> np.ndarray:
    """The face frame's axes from the placed points, as usdsmile.frame.fit does."""
    from usdsmile.core.frame import fit

    f = fit({l: q.position for l, q in p.items()})
    return f[:3, :3]


def _pupil(pts, tris, parts, placed, side, axes, eye_width):
    """The front pole of an eyeball piece behind the eye opening, if there is one."""
    lids = np.array([placed[f"{side}{c}"].position for c in "DEFG"])
    centre = lids.mean(axis=0)
    best = None
    for k in range(parts.count):
        if k == parts.skin:
            continue
        idx = np.nonzero(parts.labels == k)[0]
        q = pts[idx]
        lo, hi = q.min(axis=0), q.max(axis=0)
        extent = np.linalg.norm(hi - lo)
        mid = (lo + hi) / 2
        if not (0.25 * eye_width < extent < 1.2 * eye_width):
            continue
        if (hi - lo).min() < 0.6 * (hi - lo).max():
            continue  # not round: lashes, lid occlusion or tear-line strips
        if np.linalg.norm((mid - centre) @ axes[:2].T) > 0.25 * eye_width:
            continue  # not behind this eye (x, y in the face frame)
        depth = (q - centre) @ axes[2]
        if depth.max() > 0.25 * eye_width or depth.max() < -0.4 * eye_width:
            continue
        # round? the front pole lies near the middle in x and y
        v = int(idx[np.argmax(q @ axes[2])])
        key = (np.linalg.norm((pts[v] - centre) @ axes[:2].T), v)
        if best is None or key < best[0]:
            best = (key, v)
    if best is None:
        return None
    v = best[1]
    return Placed(f"{side}H", pts[v].copy(), -1, None, v, 0.9, "front pole of the eyeball piece")


def _check_order(p: dict[str, Placed], axes: np.ndarray, eye_width: float) -> None:
    y = {l: float(q.position @ axes[1]) for l, q in p.items()}
    x = {l: float(q.position @ axes[0]) for l, q in p.items()}
    problems = []
    for s in "LR":
        if min(y[f"{s}A"], y[f"{s}B"], y[f"{s}C"]) <= max(y[f"{s}D"], y[f"{s}F"], y[f"{s}G"]):
            problems.append(f"{s} brow not above its eye")
        if y[f"{s}E"] <= y[f"{s}G"]:
            problems.append(f"{s}E upper lid not above {s}G")
        sign = 1.0 if s == "L" else -1.0
        if not sign * x[f"{s}A"] < sign * x[f"{s}B"] < sign * x[f"{s}C"]:
            problems.append(f"{s} brow points not inner to outer")
        if not sign * x[f"{s}D"] < sign * x[f"{s}F"]:
            problems.append(f"{s}D inner corner not inside {s}F")
    if min(y["LG"], y["RG"], y["LD"], y["RD"]) <= max(y["LI"], y["RI"], y["J"], y["K"]):
        problems.append("eyes not above the lips")
    if y["J"] < y["K"] - LIPS_CROSS * eye_width:  # pressed lips may cross a little
        problems.append("J upper lip below K")
    if not x["LI"] > x["RI"]:
        problems.append("lip corners swapped")
    if problems:
        raise KeyPointError(f"key points out of anatomical order in the fitted face frame: {'; '.join(problems)}")
