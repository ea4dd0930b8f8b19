"""Recognise a smile: rank the library's types by their distance to a measured set (pure, no pxr).

The distance between two sets is over what makes them comparable between faces, the unit-free
``fapu`` parameters (each key point's displacement as a fraction of that face's own facial
distance along each axis) and the head rotation. Each of the paper's four regions (brows,
eyelids, pupils, lips) counts alike, and within a region the difference is relative to how much
the two sets move there::

    d^2 = 1/R * sum over regions r of  mean((p_r - q_r)^2) / (mean(p_r^2) + mean(q_r^2) + eps)
          + theta^2

``p_r``, ``q_r``: the two sets' parameters of the region's key points (all three axes), ``eps`` =
1e-4 (motion below 1 % of a facial unit counts as none), ``theta`` the angle in radians of the
rotation between the two head rotations. A region term is 0 for equal motion and at most 2
(opposite motion), so the small, telling motions of brows and lids weigh as much as the lips',
and a face whose proportions scale every motion of a region a little (ICT adds the same
expression deltas in centimetres to every identity) stays near its type. Key points outside
the four regions form a fifth. A set stored in ``paper`` mode is re-measured in ``fapu`` on its
own face first. See docs/library.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdsmile.core import params
from usdsmile.core import rotation as euler
from usdsmile.core.errors import KeyPointError
from usdsmile.core.model import FaceRig, SmileSet


@dataclass(frozen=True)
class Match:
    type_id: str
    distance: float
    parameters_rms: float
    rotation_deg: float

    def to_json(self) -> dict:
        return {"type": self.type_id, "distance": round(self.distance, 6),
                "parameters_rms": round(self.parameters_rms, 6), "rotation_deg": round(self.rotation_deg, 4)}


def fapu(rig: FaceRig, smile: SmileSet) -> SmileSet:
    """``smile`` in ``fapu`` mode (re-measured on ``rig`` if it is stored in ``paper`` mode)."""
    if smile.mode == "fapu":
        return smile
    from usdsmile.mesh import shapes

    smiling = shapes.smiling_positions(rig, smile)
    labels = tuple(smile.labels)
    m = params.measure(labels, rig.neutral(labels), np.array([smiling[l] for l in labels]), mode="fapu")
    return smile.with_(parameters=m.parameters, mode="fapu", paper_fallbacks=())


def _angle(a: SmileSet, b: SmileSet) -> float:
    """The angle (radians) between two sets' head rotations."""
    return euler.rotation_angle(euler.matrix(a.rotation, a.rotation_order) @ euler.matrix(b.rotation, b.rotation_order).T)


EPS = 1e-4


def _regions(labels) -> dict[str, list[int]]:
    from usdsmile.core.model import region_of

    out: dict[str, list[int]] = {}
    for i, label in enumerate(labels):
        out.setdefault(region_of(label) or "other", []).append(i)
    return out


def distance(a: SmileSet, b: SmileSet) -> Match:
    """The distance of two ``fapu`` sets over the key points both have (see the module doc)."""
    common = [l for l in a.labels if l in b.labels]
    if not common:
        raise KeyPointError(f"smile sets {a.name} and {b.name} share no key points")
    pa = np.asarray(a.parameters, dtype=np.float64)[[a.labels.index(l) for l in common]]
    pb = np.asarray(b.parameters, dtype=np.float64)[[b.labels.index(l) for l in common]]
    terms = [np.mean((pa[i] - pb[i]) ** 2) / (np.mean(pa[i] ** 2) + np.mean(pb[i] ** 2) + EPS)
             for i in _regions(common).values()]
    theta = _angle(a, b)
    d2 = float(np.mean(terms)) + theta * theta
    return Match(b.name, float(np.sqrt(d2)), float(np.sqrt(np.mean((pa - pb) ** 2))), float(np.degrees(theta)))


def rank(rig: FaceRig, smile: SmileSet, library: FaceRig) -> list[Match]:
    """The library's sets, nearest to ``smile`` (measured on ``rig``) first."""
    mine = fapu(rig, smile)
    out = [distance(mine, s) for s in library.smiles.values()]
    return sorted(out, key=lambda m: (m.distance, m.type_id))
