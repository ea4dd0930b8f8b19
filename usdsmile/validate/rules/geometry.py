"""Rules of category geometry: key points, the face frame, symmetry, bindings and the mesh.
"""

from __future__ import annotations

import math
from typing import Iterator

import numpy as np

from usdsmile.core.tolerances import LIPS_CROSS
from usdsmile.core.model import BINDINGS, MIRROR_PAIRS, ORIGIN, REGIONS
from usdsmile.usd.tokens import KeyPoint as K
from usdsmile.usd.tokens import Rig as R
from usdsmile.validate.asset import Asset, RigFacts, _f
from usdsmile.validate.findings import Finding
from usdsmile.validate.rules.base import RigRule

# ---- geometry


class KeypointsFinite(RigRule, name="keypoints-finite",
                      category="geometry",
                      description="every key point's neutral position is finite (no NaN or inf)"):
    def check_rig(self, asset: Asset, rig: RigFacts) -> Iterator[Finding]:
        unreadable = {p.prim.rsplit("/", 1)[-1]: p for p in rig.problems(K.NEUTRAL) if p not in rig.unauthored_problems}
        for label, kp in rig.keypoints.items():
            if label in unreadable:
                yield self.finding(asset, f"{label}'s neutral position is {unreadable[label].message}",
                                   prim=rig.kp_path(label), attribute=K.NEUTRAL)
            elif label not in rig.unauthored and label not in rig.good:
                yield self.finding(asset, f"{label}'s neutral position {tuple(kp.neutral.tolist())} is not finite",
                                   prim=rig.kp_path(label), attribute=K.NEUTRAL)


class OriginAtEyeCorners(RigRule, name="origin-at-eye-corners",
                         category="geometry",
                         description="O is at the face frame's origin and within tolerance of the midpoint of LD and RD"):
    def check_rig(self, asset: Asset, rig: RigFacts) -> Iterator[Finding]:
        o, ld, rd = rig.get(ORIGIN), rig.get("LD"), rig.get("RD")
        if o is None or ORIGIN in rig.unauthored:
            return
        size, tol = rig.size, rig.tol.origin
        d0 = float(np.linalg.norm(o)) / size
        if d0 > tol:
            yield self.finding(asset, f"O is {_f(d0)} ES from the face frame's origin (tolerance {tol:g} ES): "
                                      "positions are stored relative to O", prim=rig.kp_path(ORIGIN),
                               attribute=K.NEUTRAL, hint="re-fit the face frame (usdsmile author)")
        if ld is not None and rd is not None:
            d = float(np.linalg.norm(o - (ld + rd) / 2)) / size
            if d > tol:
                yield self.finding(asset, f"O is {_f(d)} ES from the midpoint of the inner eye corners LD and RD "
                                          f"(tolerance {tol:g} ES)", prim=rig.kp_path(ORIGIN),
                                   attribute=K.NEUTRAL,
                                   hint="bind O with weights 0.5/0.5 to LD's and RD's vertices")


_LEFT = tuple(l for l, _ in MIRROR_PAIRS)
_RIGHT = tuple(r for _, r in MIRROR_PAIRS)


def _eye_width(g, fallback: float) -> float:
    """Mean corner-to-corner width of the eyes (|LF-LD|, |RF-RD|), else ``fallback``."""
    widths = [float(np.linalg.norm(np.subtract(g(f"{s}F"), g(f"{s}D")))) for s in "LR"
              if g(f"{s}F") is not None and g(f"{s}D") is not None]
    return sum(widths) / len(widths) if widths else fallback


class FaceFrame(RigRule, name="face-frame",
                category="geometry",
                description=("the face frame is rigid and consistent: left key points on +X, brows above eyes above "
                             "lips, lips in front of the outer eye corners")):
    def check_rig(self, asset: Asset, rig: RigFacts) -> Iterator[Finding]:
        from usdsmile.core.frame import orthonormality_error

        for problem in rig.problems(R.FACE_FRAME):  # unreadable: the reader fell back to identity
            yield self.finding(asset, problem.message, prim=rig.path, attribute=R.FACE_FRAME)
            return
        f = rig.frame
        if not np.isfinite(f).all():
            yield self.finding(asset, "faceFrame is not finite", prim=rig.path, attribute=R.FACE_FRAME)
            return
        err = orthonormality_error(f)
        if err > rig.tol.orthonormal:
            yield self.finding(asset, f"faceFrame's rotation is not orthonormal (error {_f(err)})",
                               prim=rig.path, attribute=R.FACE_FRAME,
                               hint="the frame must be rigid: scale belongs to the mesh, not the frame")
        elif np.linalg.det(f[:3, :3]) < 0:
            yield self.finding(asset, "faceFrame is a reflection (left-handed)", prim=rig.path,
                               attribute=R.FACE_FRAME)
        if np.abs(f[:3, 3]).max() > rig.tol.orthonormal or abs(f[3, 3] - 1) > rig.tol.orthonormal:
            yield self.finding(asset, "faceFrame is not an affine transform (last column must be 0, 0, 0, 1)",
                               prim=rig.path, attribute=R.FACE_FRAME)
        if not rig.finite:
            return  # keypoints-finite / keypoints-complete report those
        g = rig.good_xyz.get  # plain floats: these checks compare single coordinates
        wrong_side = [l for l in _LEFT if g(l) is not None and g(l)[0] <= 0]
        wrong_side += [r for r in _RIGHT if g(r) is not None and g(r)[0] >= 0]
        if wrong_side:
            yield self.finding(asset, f"key points on the wrong side of the face: {', '.join(wrong_side)} "
                                      "(left points must have x > 0, right points x < 0)", prim=rig.path,
                               attribute=R.FACE_FRAME, hint="+X is the subject's left: check the frame's X axis")
        order: list[str] = []
        mean_y = {}
        for region in ("brows", "eyelids", "lips"):
            ys = [g(l)[1] for l in REGIONS[region] if g(l) is not None]
            if ys:
                mean_y[region] = sum(ys) / len(ys)
        for hi, lo in (("brows", "eyelids"), ("eyelids", "lips")):
            if hi in mean_y and lo in mean_y and not mean_y[hi] > mean_y[lo]:
                order.append(f"the {hi} are not above the {lo}")
        for side in "LR":
            e, lo = g(f"{side}E"), g(f"{side}G")
            if e is not None and lo is not None and not e[1] > lo[1]:
                order.append(f"{side}E (upper eyelid) is not above {side}G")
        j, k = g("J"), g("K")
        if j is not None and k is not None and j[1] < k[1] - LIPS_CROSS * _eye_width(g, rig.size):
            order.append("J (upper lip) is below K")
        fz = [g(l) for l in ("J", "K", "LF", "RF")]
        if all(p is not None for p in fz) and not (fz[0][2] + fz[1][2]) / 2 > (fz[2][2] + fz[3][2]) / 2:
            order.append("the lips are not in front of the outer eye corners (+Z must point out of the face)")
        if order:
            yield self.finding(asset, "the face frame does not fit the face: " + "; ".join(order),
                               prim=rig.path, attribute=R.FACE_FRAME,
                               hint="+Y is up and +Z out of the face: upside down? a Z-up asset read as Y-up? "
                                    "re-fit the frame (usdsmile author)")
        found_order = bool(order)
        if not wrong_side and not found_order and rig.units is None and rig.units_error:
            yield self.finding(asset, rig.units_error, prim=rig.path)


_REFLECT_X = np.array((-1.0, 1.0, 1.0))
_MIRROR_ROWS: dict[tuple, tuple] = {}


def _mirror_rows(labels: tuple, index: dict) -> tuple[list, list, list]:
    """The mirror pairs a rig's labels have, and their rows (cached per profile)."""
    found = _MIRROR_ROWS.get(labels)
    if found is None:
        pairs = [(l, r) for l, r in MIRROR_PAIRS if l in index and r in index]
        found = (pairs, [index[l] for l, _ in pairs], [index[r] for _, r in pairs])
        if len(_MIRROR_ROWS) < 64:
            _MIRROR_ROWS[labels] = found
    return found


class MirrorSymmetry(RigRule, name="mirror-symmetry",
                     category="geometry",
                     severity="warning",
                     description="left/right key-point pairs mirror each other about the face's YZ plane within tolerance"):
    def check_rig(self, asset: Asset, rig: RigFacts) -> Iterator[Finding]:
        if not rig.finite:
            return
        size, tol = rig.size, rig.tol.mirror
        pairs, il, ir = _mirror_rows(rig.labels, rig.index)
        if not pairs:
            return
        d = np.linalg.norm(rig.neutral[il] - rig.neutral[ir] * _REFLECT_X, axis=1) / size
        for k in np.nonzero(d > tol)[0]:
            l, r = pairs[k]
            yield self.finding(asset, f"{l} and {r} do not mirror each other: {_f(d[k])} ES apart after "
                                      f"reflection (tolerance {tol:g} ES)", prim=rig.kp_path(l),
                               attribute=K.NEUTRAL)


class BindingIndices(RigRule, name="binding-indices",
                     category="geometry",
                     description="every binding is well formed and its vertex indices exist on the rig's mesh"):
    def check_rig(self, asset: Asset, rig: RigFacts) -> Iterator[Finding]:
        on_mesh = rig.on_mesh
        for problem in rig.problems(K.VERTEX_INDICES):
            yield self.finding(asset, f"{problem.prim.rsplit('/', 1)[-1]}: vertexIndices or weights are "
                                      f"{problem.message}", prim=problem.prim, attribute=K.VERTEX_INDICES)
        for label, kp in rig.keypoints.items():
            b = kp.binding
            if b.kind not in BINDINGS:
                yield self.finding(asset, f"{label}: unknown binding {b.kind!r} (one of {', '.join(BINDINGS)})",
                                   prim=rig.kp_path(label), attribute=K.BINDING)
            elif b.kind == "eye":
                if not b.eye or not asset.stage.GetPrimAtPath(b.eye):
                    yield self.finding(asset, f"{label}: binding 'eye' but the eye relationship targets "
                                              f"{'nothing' if not b.eye else 'a missing prim ' + b.eye}",
                                       prim=rig.kp_path(label), attribute=K.EYE)
        if not on_mesh:
            return
        mesh = rig.mesh
        if mesh is None:  # mesh-finite reports why there is none
            return
        n = len(mesh.points)
        nfaces = len(mesh.face_vertex_counts)
        for label in on_mesh:
            b = rig.keypoints[label].binding
            p, a = rig.kp_path(label), K.VERTEX_INDICES
            idx = b.vertex_indices
            if not idx:
                yield self.finding(asset, f"{label}: binding '{b.kind}' with no vertexIndices", prim=p, attribute=a)
                continue
            bad = [i for i in idx if not 0 <= i < n]
            if bad:
                yield self.finding(asset, f"{label}: vertex {bad[0]} is past the mesh's {n} points", prim=p,
                                   attribute=a, hint="the mesh was re-topologised: re-author the rig")
                continue
            want = {"vertex": 1, "barycentric": 3}.get(b.kind)
            if want is not None and len(idx) != want:
                yield self.finding(asset, f"{label}: binding '{b.kind}' needs {want} vertexIndices, has {len(idx)}",
                                   prim=p, attribute=a)
            if len(b.weights) != len(idx):
                yield self.finding(asset, f"{label}: {len(b.weights)} weights for {len(idx)} vertexIndices",
                                   prim=p, attribute=K.WEIGHTS)
            elif not all(map(math.isfinite, b.weights)) or abs(sum(b.weights) - 1.0) > 1e-6:
                yield self.finding(asset, f"{label}: weights sum to {_f(sum(b.weights))}, not 1", prim=p,
                                   attribute=K.WEIGHTS)
            if b.kind == "barycentric" and not 0 <= b.face_index < max(nfaces, 0):
                yield self.finding(asset, f"{label}: faceIndex {b.face_index} is not a face of the mesh "
                                          f"({nfaces} faces)", prim=p, attribute=K.FACE_INDEX)


class BindingDrift(RigRule, name="binding-drift",
                   category="geometry",
                   description=("every bound key point still sits on its mesh position (a re-sculpted mesh must not leave "
                                "its key points behind)")):
    def check_rig(self, asset: Asset, rig: RigFacts) -> Iterator[Finding]:
        if not rig.on_mesh:
            return
        bound = rig.bound_positions()
        if not bound:
            return
        size, tol = rig.size, rig.tol.binding
        labels = [l for l in bound if l not in rig.unauthored and l in rig.good]
        if not labels:
            return
        got = np.array([bound[l] for l in labels])
        want = np.array([rig.keypoints[l].neutral for l in labels])
        dist = np.linalg.norm(got - want, axis=1)
        for i in np.nonzero(dist > tol * size)[0]:
            label = labels[i]
            b = rig.keypoints[label].binding
            on = f"vertex {b.vertex_indices[0]}" if len(b.vertex_indices) == 1 else \
                f"vertices {', '.join(map(str, b.vertex_indices))}"
            yield self.finding(asset, f"{label} has drifted off its bound {on}: the mesh position is "
                                      f"{_f(dist[i] / size)} ES ({_f(dist[i])} mesh units) from its neutral "
                                      f"position (tolerance {tol:g} ES); the mesh was re-sculpted under the rig",
                               prim=rig.kp_path(label), attribute=K.NEUTRAL,
                               hint="re-author the rig on the new mesh (usdsmile author), or restore the mesh")


class MeshFinite(RigRule, name="mesh-finite",
                 category="geometry",
                 description=("the rig names a Mesh that reads as every command reads it: points, all finite, and faces "
                              "of 3 or more vertices that index them")):
    def check_rig(self, asset: Asset, rig: RigFacts) -> Iterator[Finding]:
        rig.mesh  # read (tolerantly) by usdio, as the commands read it: its problems are theirs
        for problem in rig.mesh_problems:
            yield self.finding(asset, problem.message, prim=problem.prim or rig.path,
                               attribute=problem.attribute, hint=problem.hint)
