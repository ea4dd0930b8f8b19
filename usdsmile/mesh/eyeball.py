"""Eyeballs as star-shaped surfaces about their centres, and lids kept outside them.

An eyeball is given as a centre and a closed mesh (the sclera with its corneal bulge, the
iris inside it) or as a sphere.  Seen from its centre it is star-shaped, so it is a radius
function ``R(u)`` of the direction ``u``: the distance from the centre to the outermost
surface along the ray (Moller-Trumbore against the triangles whose directions are nearest,
so no point is missed where the mesh bulges).  A point ``q`` is ``R(u) - |q - c|`` inside it
(negative: outside); that gap is the *tissue thickness* of a lid point.

Lids slide over the eyeball: :func:`lid_layer` picks the skin points that lie on it on the
neutral face (outside it, within ``band`` of it, facing forward), with their thickness;
:func:`keep_outside` moves each such point of a deformed face back out along the eyeball's
radial direction until it is as thick as it was on the neutral, the push fading smoothly
to zero over the outer half of the band (a point resting on the eye slides, a point far
from it is untouched).  Films on the eyeball (an eye occlusion, a lacrimal fluid: surface-
attached meshes the lids carry) get the same rule from :func:`keep_no_deeper`: each point
near an eyeball on the neutral ends no deeper in it than it was there (films may touch it or
sit marginally inside it on the neutral).  Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: candidate triangles per ray (nearest by direction from the centre)
RAY_CANDIDATES = 24


@dataclass(frozen=True)
class Eyeball:
    """centre (3,); points (m, 3) and triangles (t, 3) of its surface, or a sphere (radius > 0,
    no triangles).  All in one space (the face frame)."""

    centre: np.ndarray
    points: np.ndarray | None = None
    triangles: np.ndarray | None = None
    radius: float = 0.0

    @classmethod
    def sphere(cls, centre, radius: float) -> "Eyeball":
        return cls(np.asarray(centre, dtype=np.float64).reshape(3), None, None, float(radius))

    def scaled(self, scale) -> "Eyeball":
        """This eyeball with every coordinate multiplied by ``scale`` (3,) (a sphere scaled
        unevenly becomes a tessellated ellipsoid)."""
        s = np.asarray(scale, dtype=np.float64).reshape(3)
        if self.triangles is None:
            if np.allclose(s, s[0], rtol=1e-12, atol=0):
                return Eyeball.sphere(self.centre * s, self.radius * float(s[0]))
            pts, tris = _unit_sphere()
            return Eyeball(self.centre * s, (self.centre + self.radius * pts) * s, tris)
        return Eyeball(self.centre * s, self.points * s, self.triangles)

    def mean_radius(self) -> float:
        if self.triangles is None:
            return self.radius
        return float(np.linalg.norm(self.points - self.centre, axis=1).mean())

    def surface_radius(self, directions: np.ndarray) -> np.ndarray:
        """R(u) (m,) for unit directions (m, 3): distance from the centre to the outermost
        surface crossing along each ray (the mean radius where a ray misses every triangle)."""
        u = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        if self.triangles is None or len(u) == 0:
            return np.full(len(u), self.radius)
        p = self.points - self.centre
        tris = np.asarray(self.triangles, dtype=np.int64)
        a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
        mid = (a + b + c) / 3.0
        mid /= np.maximum(np.linalg.norm(mid, axis=1, keepdims=True), 1e-300)
        k = min(RAY_CANDIDATES, len(tris))
        cand = np.empty((len(u), k), dtype=np.int64)  # nearest directions (numpy: no scipy on apply)
        for lo in range(0, len(u), 512):
            cos = u[lo:lo + 512] @ mid.T
            cand[lo:lo + 512] = np.argpartition(-cos, k - 1, axis=1)[:, :k]
        e1, e2 = (b - a)[cand], (c - a)[cand]
        d = u[:, None, :]
        h = np.cross(d, e2)
        det = np.einsum("mkj,mkj->mk", e1, h)
        ok = np.abs(det) > 1e-14
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = -a[cand]  # ray origin (the centre) minus a
        bu = np.einsum("mkj,mkj->mk", s, h) * inv
        q = np.cross(s, e1)
        bv = np.einsum("mkj,mkj->mk", d, q) * inv
        t = np.einsum("mkj,mkj->mk", e2, q) * inv
        tol = 1e-9
        hit = ok & (bu >= -tol) & (bv >= -tol) & (bu + bv <= 1 + tol) & (t > 0)
        r = np.where(hit, t, -np.inf).max(axis=1)
        return np.where(np.isfinite(r), r, self.mean_radius())

    def depth(self, points: np.ndarray) -> np.ndarray:
        """How far each point (m, 3) is inside the eyeball (negative: outside), along its ray."""
        v = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.centre
        dist = np.linalg.norm(v, axis=1)
        u = v / np.maximum(dist, 1e-300)[:, None]
        return self.surface_radius(u) - dist


@dataclass(frozen=True)
class LidLayer:
    """The points resting on one eyeball: indices (m,), neutral thickness (m,) (>= 0 for lid
    skin; a film's may be negative: inside the eyeball on the neutral), and the fade weight
    (m,) in [0, 1] of the push."""

    eyeball: Eyeball
    indices: np.ndarray
    thickness: np.ndarray
    fade: np.ndarray


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def lid_layer(points: np.ndarray, eyeball: Eyeball, band: float, forward=(0.0, 0.0, 1.0)) -> LidLayer:
    """The skin points of ``points`` (n, 3), neutral face, that lie on ``eyeball``: outside it
    by less than ``band``, on its front half (``forward``: the face frame's +Z).  Points
    inside the eyeball on the neutral (an eye socket wrapping behind it) are not lids."""
    v = np.asarray(points, dtype=np.float64) - eyeball.centre
    dist = np.linalg.norm(v, axis=1)
    reach = eyeball.mean_radius() * 1.6 + band
    cand = np.nonzero((dist < reach) & (v @ np.asarray(forward, dtype=np.float64) > 0))[0]
    gap = -eyeball.depth(points[cand])
    keep = (gap >= 0) & (gap < band)
    idx, thick = cand[keep], gap[keep]
    fade = 1.0 - _smoothstep((thick - 0.5 * band) / (0.5 * band))
    return LidLayer(eyeball, idx, thick, fade)


def keep_outside(layer: LidLayer, deformed: np.ndarray) -> np.ndarray:
    """(n, 3) displacement to add to ``deformed`` (n, 3) so the layer's points are at least
    their neutral thickness outside the eyeball (radially, faded); zero elsewhere."""
    out = np.zeros_like(np.asarray(deformed, dtype=np.float64))
    if len(layer.indices) == 0:
        return out
    out[layer.indices] = push_out(layer, deformed[layer.indices])
    return out


def push_out(layer: LidLayer, at: np.ndarray) -> np.ndarray:
    """:func:`keep_outside` at the layer's own points only: ``at`` (m, 3) their deformed
    positions (in ``layer.indices`` order), (m, 3) what to add."""
    v = np.asarray(at, dtype=np.float64) - layer.eyeball.centre
    dist = np.linalg.norm(v, axis=1)
    u = v / np.maximum(dist, 1e-300)[:, None]
    need = layer.eyeball.surface_radius(u) + layer.thickness - dist
    push = np.maximum(need, 0.0) * layer.fade
    return u * push[:, None]


#: films within this fraction of the eyeball's mean radius of it on the neutral are kept off it
FILM_BAND = 0.2


def keep_no_deeper(eyeballs, rest: np.ndarray, moved: np.ndarray, band: float = FILM_BAND,
                   free=None) -> np.ndarray:
    """(m, 3) displacement to add to ``moved`` (m, 3) so that each point of ``rest`` (m, 3,
    the neutral; all in the eyeballs' space) less than ``band`` x the mean radius outside an
    eyeball (or inside it) ends no deeper in it than on ``rest``: pushed out along the
    eyeball's ray, faded to zero over the outer half of the band, as :func:`keep_outside`
    keeps the lids; zero for every other point and where ``free`` (m,) bool is set."""
    rest = np.asarray(rest, dtype=np.float64).reshape(-1, 3)
    moved = np.asarray(moved, dtype=np.float64).reshape(-1, 3)
    out = np.zeros_like(moved)
    held = np.ones(len(rest), dtype=bool) if free is None else ~np.asarray(free, dtype=bool)
    for ball in eyeballs:
        r = ball.mean_radius()
        b = band * r
        dist = np.linalg.norm(rest - ball.centre, axis=1)
        cand = np.nonzero(held & (dist < 1.6 * r + b) & (dist > 0.25 * r))[0]
        if len(cand) == 0:
            continue
        gap = -ball.depth(rest[cand])
        near = gap < b
        idx, gap = cand[near], gap[near]
        fade = 1.0 - _smoothstep((gap - 0.5 * b) / (0.5 * b))
        out += keep_outside(LidLayer(ball, idx, gap, fade), moved + out)
    return out


def _unit_sphere(levels: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """An icosphere (points on the unit sphere, outward triangles): 642 points at 3 levels."""
    t = (1 + 5 ** 0.5) / 2
    p = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
                  [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=np.float64)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                  [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    for _ in range(levels):
        edges = {}
        pts = list(p)
        out = []

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in edges:
                m = pts[a] + pts[b]
                pts.append(m / np.linalg.norm(m))
                edges[key] = len(pts) - 1
            return edges[key]

        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            out += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        p, f = np.array(pts), np.array(out)
    return p, f
