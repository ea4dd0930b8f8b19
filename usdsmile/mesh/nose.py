"""The nose: the ridge from the bridge to the tip rides on the skull, not on the lips.

The biharmonic deformation moves every free point by a smooth blend of the key points'
moves, so with nothing holding it the nose follows the upper lip: on ICT-FaceKit's head,
ICT's own Duchenne smile (AU6 + AU12, from scans) moves the nose tip by 5 % of what it
moves the lip corners and the nostrils by 20 %; the plain deformation of the same key
points moved them by 46-54 % and 63-69 %. The nasal bones and the septal cartilage barely
move in a smile, so the ridge is held still (part of the residual basis's static mask);
the alae beside it stay free, between the still ridge and the moving cheeks and lip.

Found on any mesh from the key points alone (face frame: +y up, +z out of the face; O the
midpoint of the inner eye corners LD, RD, as the paper defines it): the tip is the most forward point in a narrow column over the mid-line between
the upper lip J and O; the ridge is every point within :data:`RIDGE_RADIUS` (x |LF-RF|) of
the segment from the tip to the most forward point of the column at :data:`BRIDGE_LEVEL`,
and in front of it. A face with no nose standing out (the tip less than
:data:`MIN_PROTRUSION` x |LF-RF| in front of the lips) gets none. Pure numpy.
"""

from __future__ import annotations

import numpy as np

#: the column searched for the ridge: |x| under this x |LF-RF|
COLUMN_HALF_WIDTH = 0.1
#: a nose stands out at least this far (x |LF-RF|, along +z) in front of the lips J, LI, RI
MIN_PROTRUSION = 0.15
#: where the ridge's upper end is looked for: this fraction of the way from the tip up to O
BRIDGE_LEVEL = 0.8
#: points this close to the ridge segment (x |LF-RF|), and not behind it, are held
RIDGE_RADIUS = 0.08

NEEDS = ("J", "LI", "RI", "LF", "RF", "LD", "RD")


def ridge(points: np.ndarray, keypoints: dict) -> tuple[np.ndarray, np.ndarray] | None:
    """(tip, bridge) points of the nose's ridge (face frame), or None when the face shows none."""
    if any(l not in keypoints for l in NEEDS):
        return None
    kp = {l: np.asarray(keypoints[l], dtype=np.float64) for l in NEEDS}
    kp["O"] = (kp["LD"] + kp["RD"]) / 2.0
    width = float(np.linalg.norm(kp["LF"] - kp["RF"]))
    top, bottom = float(kp["O"][1]), float(kp["J"][1])
    if not (width > 0 and top > bottom):
        return None
    pts = np.asarray(points, dtype=np.float64)
    finite = np.isfinite(pts).all(axis=1)
    column = finite & (np.abs(pts[:, 0] - kp["O"][0]) < COLUMN_HALF_WIDTH * width)
    window = column & (pts[:, 1] > bottom) & (pts[:, 1] < top)
    if not window.any():
        return None
    idx = np.flatnonzero(window)
    tip = pts[idx[np.argmax(pts[idx, 2])]]
    lips = max(kp["J"][2], kp["LI"][2], kp["RI"][2])
    if tip[2] - lips < MIN_PROTRUSION * width:
        return None
    level = tip[1] + BRIDGE_LEVEL * (top - tip[1])
    band = column & (np.abs(pts[:, 1] - level) < 0.5 * RIDGE_RADIUS * width)
    if not band.any():
        return None
    near = np.flatnonzero(band)
    return tip, pts[near[np.argmax(pts[near, 2])]]


def nose_static(points: np.ndarray, keypoints: dict) -> np.ndarray:
    """(n,) bool: the points of the nose's ridge (all False when the face shows no nose)."""
    pts = np.asarray(points, dtype=np.float64)
    out = np.zeros(len(pts), bool)
    found = ridge(pts, keypoints)
    if found is None:
        return out
    tip, bridge = found
    width = float(np.linalg.norm(np.asarray(keypoints["LF"], float) - np.asarray(keypoints["RF"], float)))
    axis = bridge - tip
    length2 = float(axis @ axis)
    rel = pts - tip
    t = np.clip(rel @ axis / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(pts))
    nearest = tip + t[:, None] * axis
    dist = np.linalg.norm(pts - nearest, axis=1)
    in_front = pts[:, 2] >= nearest[:, 2] - RIDGE_RADIUS * width
    out[:] = np.isfinite(dist) & (dist < RIDGE_RADIUS * width) & in_front
    return out
