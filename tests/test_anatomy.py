"""Anatomy in the deformation (issue 10), on ICT-FaceKit faces built at test time and on the hero.

ICT faces: the kit's generic identity and two others at +-3 standard deviations of several
identity modes at once, each with its skin and its eyeball meshes under eye prims
(tests/ictskin.py).  The smile is ICT's own Duchenne (AU6 + AU12), measured on the generic
face and transferred to every face by ``usdsmile transfer``; the BlendShape it writes is read
back from disk.  The references are ICT's own shape on the same mesh (the kit's expression
deltas added to that identity).
"""

from __future__ import annotations

import numpy as np
import pytest

import ictskin as ictfaces
from usdsmile.mesh import shapes
from usdsmile.mesh import topology as meshops
from usdsmile.mesh.subdivision import loop_subdivide
from usdsmile.usd import rigwrite, usdio
from usdsmile.usd.basis import asset_basis
from usdsmile.core.frame import to_face
from usdsmile.mesh import jaw
from usdsmile.mesh.eyeball import Eyeball, keep_outside, lid_layer
from usdsmile.transfer import transfer

from conftest import SAMPLES, digest, run_cli

IDENTITIES = {
    "generic": (),
    "plus3": (3, -3, 3, 0, -3, 3),
    "minus3": (-3, 3, -3, 3, 0, -3, 3),
}
LID_BAND_CM = 0.3  # lid skin: outside the eyeball on the neutral, within 3 mm of it
# MediaPipe face-oval points below the lip corners (jaw line and chin, 152) and the lip corners
HERO_JAW = [361, 288, 397, 365, 379, 378, 400, 377, 152, 148, 176, 149, 150, 136, 172, 58, 132]
HERO_CORNERS = [291, 61]


def _blend_shape(path, mesh_path, name):
    from pxr import UsdSkel

    from usdsmile.usd.skel import shape_path

    stage = usdio.open_stage(path)
    n = len(usdio.read_mesh(stage, mesh_path, topology=False).points)
    shape = UsdSkel.BlendShape(stage.GetPrimAtPath(shape_path(mesh_path, name)))
    assert shape, f"no BlendShape {name} under {mesh_path}"
    offsets = np.asarray(shape.GetOffsetsAttr().Get(), dtype=np.float64)
    idx = np.asarray(shape.GetPointIndicesAttr().Get() or [], dtype=np.int64)
    out = np.zeros((n, 3))
    if len(idx):
        out[idx] = offsets
    else:
        out[:] = offsets
    return out


def _eyeballs(face: "ictfaces.ICTFace"):
    """The kit's eyeball meshes (mesh-local = face-independent cm space), as Eyeballs."""
    d = ictfaces.kit()
    fvc, fvi = d["face_vertex_counts"], d["face_vertex_indices"]
    starts = np.r_[0, np.cumsum(fvc)]
    out = []
    for side in "LR":
        lo, hi = ictfaces.EYES[side]
        faces = np.nonzero((fvi[starts[:-1]] >= lo) & (fvi[starts[:-1]] < hi))[0]
        idx = np.concatenate([fvi[starts[f]:starts[f + 1]] for f in faces]) - lo
        tris = meshops.triangulate(fvc[faces], idx)[0]
        out.append(Eyeball(face.eyes[side][1], face.points[lo:hi], tris))
    return out


def _lid_depth(face, neutral, offsets) -> float:
    """Deepest a lid skin point (outside the eyeball on the neutral, within LID_BAND_CM, front
    half, in the kit's Face part) goes into its eyeball, in cm (negative: all outside)."""
    face_part = np.zeros(len(neutral), bool)
    face_part[:9409] = True
    worst = -np.inf
    for ball in _eyeballs(face):
        v = neutral - ball.centre
        cand = np.nonzero(face_part & (np.linalg.norm(v, axis=1) < 3.0) & (v[:, 2] > 0))[0]
        gap = -ball.depth(neutral[cand])
        lid = cand[(gap >= 0) & (gap < LID_BAND_CM)]
        assert len(lid) > 100
        worst = max(worst, float(ball.depth(neutral[lid] + offsets[lid]).max()))
    return worst


@pytest.fixture(scope="module")
def ict(tmp_path_factory):
    """{name: (face, transfer output path)} with ICT's Duchenne measured on the generic face."""
    root = tmp_path_factory.mktemp("ict")
    faces = {name: ictfaces.write_face(root / f"{name}.usda", ids) for name, ids in IDENTITIES.items()}
    source = root / "generic_measured.usda"
    smile = ictfaces.measured_duchenne(faces["generic"].path)
    from usdsmile.usd.edit import editing

    with editing(faces["generic"].path, source) as edit:
        rigwrite.write_smile_set(edit.stage.GetPrimAtPath(usdio.read_rig(edit.stage).path), smile)
    out = {}
    for name, face in faces.items():
        target = root / f"{name}_smiling.usda"
        transfer(source, face.path, "duchenne", out=target)
        out[name] = (face, target)
    return out


@pytest.mark.parametrize("name", list(IDENTITIES))
def test_closed_mouth_duchenne_leaves_jaw_line_and_chin(ict, name):
    face, target = ict[name]
    offsets = _blend_shape(target, face.skin, "duchenne")
    own = ictfaces.expression()[:ictfaces.SKIN_POINTS]
    corners = np.linalg.norm(offsets[ictfaces.lip_corners()], axis=1).mean()
    assert corners > 1.0  # the lip corners do move (ICT's own: 1.69 cm)
    jaw_line = np.linalg.norm(offsets[ictfaces.jaw_points()], axis=1)
    assert jaw_line.max() <= 0.35 * corners, (jaw_line.max() / corners)
    # ICT's own shape moves them too (22-32 %): the bound is not met by standing still only
    assert np.linalg.norm(own[ictfaces.jaw_points()], axis=1).max() > 0.2 * np.linalg.norm(
        own[ictfaces.lip_corners()], axis=1).mean()


@pytest.mark.parametrize("name", list(IDENTITIES))
def test_the_nose_stays_on_the_skull_as_icts_own_smile_keeps_it(ict, name):
    # Multi-PIE 30 is the nose tip, 31-35 the nostrils (the alae), 27 the bridge (ICT README)
    face, target = ict[name]
    lm = ictfaces.kit()["landmarks68"]
    at = lambda idx: [int(lm[i]) for i in idx]  # noqa: E731
    offsets = _blend_shape(target, face.skin, "duchenne")
    own = ictfaces.expression()[:ictfaces.SKIN_POINTS]
    for o, tip_max, alae_max in ((own, 0.10, 0.30), (offsets, 0.10, 0.45)):  # ICT's own: 5 %, 20 %
        corners = np.linalg.norm(o[ictfaces.lip_corners()], axis=1).mean()
        assert np.linalg.norm(o[at([30, 27])], axis=1).max() <= tip_max * corners
        assert np.linalg.norm(o[at(range(31, 36))], axis=1).mean() <= alae_max * corners
    # the alae are not pinned: they still move with the lip, as ICT's own do (20 %)
    corners = np.linalg.norm(offsets[ictfaces.lip_corners()], axis=1).mean()
    assert np.linalg.norm(offsets[at(range(31, 36))], axis=1).mean() >= 0.1 * corners


def test_the_transferred_duchenne_lies_near_icts_own_shape_over_the_face(ict):
    # the same key-point moves as ICT's scanned Duchenne; over the kit's Face part (9,409 points)
    # the deformation was 0.28 cm off on average without the nose held, 0.17 cm with it
    face, target = ict["generic"]
    offsets = _blend_shape(target, face.skin, "duchenne")[:9409]
    own = ictfaces.expression()[:9409]
    err = np.linalg.norm(offsets - own, axis=1)
    assert err.mean() <= 0.2 and err.mean() <= 0.6 * np.linalg.norm(own, axis=1).mean()


@pytest.mark.parametrize("name", list(IDENTITIES))
def test_lids_stay_outside_the_eyeballs(ict, name):
    face, target = ict[name]
    neutral = face.points[:ictfaces.SKIN_POINTS]
    offsets = _blend_shape(target, face.skin, "duchenne")
    assert _lid_depth(face, neutral, offsets) <= 0.1  # 1 mm


@pytest.mark.parametrize("name", list(IDENTITIES))
def test_no_more_folded_triangles_than_icts_own_shape(ict, name):
    face, target = ict[name]
    neutral = face.points[:ictfaces.SKIN_POINTS]
    tris = ictfaces.skin_triangles()
    offsets = _blend_shape(target, face.skin, "duchenne")
    own = ictfaces.expression()[:ictfaces.SKIN_POINTS]
    ours = len(meshops.flipped_triangles(neutral, neutral + offsets, tris))
    theirs = len(meshops.flipped_triangles(neutral, neutral + own, tris))
    assert ours <= theirs, (ours, theirs)
    if name == "generic":
        assert theirs >= 20  # the commissure folds in ICT's own smile: the bound is not vacuous


@pytest.mark.parametrize("name", list(IDENTITIES))
def test_key_points_land_exactly_on_the_deformed_skin(ict, name):
    face, target = ict[name]
    stage = usdio.open_stage(target)
    rig = usdio.read_rig(stage)
    mesh = usdio.read_mesh(stage, rig.mesh)
    smiled = mesh.points + _blend_shape(target, face.skin, "duchenne")
    s = rig.smiles["duchenne"]
    size = shapes.face_size(rig)
    for i, label in enumerate(s.labels):
        b = rig.keypoints[label].binding
        if b.on_mesh:
            got = to_face(b.position(smiled)[None], rig.frame)[0]
            assert np.linalg.norm(got - s.smiling[i]) <= 1e-6 * size, label


def test_the_heros_knowing_leaves_the_jaw_line_and_the_paper_smile_drops_the_chin(tmp_path):
    stage = usdio.open_stage(SAMPLES / "hero.usda")
    rig = usdio.read_rig(stage)
    face_basis, mesh = asset_basis(stage, rig)
    knowing = shapes.mesh_offsets(rig, rig.smiles["knowing"], face_basis)
    corners = np.linalg.norm(knowing[HERO_CORNERS], axis=1).mean()
    assert corners > 0.3
    assert np.linalg.norm(knowing[HERO_JAW], axis=1).max() <= 0.35 * corners
    # Table 4 opens the mouth (K 4.9 cm down on the hero): the jaw turns, the chin goes down with it
    paper = to_face(mesh.points + shapes.mesh_offsets(rig, rig.smiles["paper_table4"], face_basis),
                    rig.frame) - to_face(mesh.points, rig.frame)
    labels = shapes.handle_labels(rig)
    k_drop = -shapes.handle_displacements(rig, rig.smiles["paper_table4"])[labels.index("K"), 1]
    assert k_drop > 4.0
    assert -paper[152, 1] > 0.3 * k_drop  # the chin (MediaPipe 152)
    assert np.all(paper[HERO_JAW[6:11], 1] < -0.25 * k_drop)  # the jaw line either side of it
    kp = {l: rig.keypoints[l].neutral for l in rig.labels}
    angle, _ = jaw.opening(kp, dict(zip(labels, shapes.handle_displacements(rig, rig.smiles["paper_table4"]))),
                           face_basis.anatomy.pivot)
    assert angle > np.radians(10)
    angle_k, _ = jaw.opening(kp, dict(zip(labels, shapes.handle_displacements(rig, rig.smiles["knowing"]))),
                             face_basis.anatomy.pivot)
    assert angle_k == 0.0


def test_the_fitted_pivot_sits_behind_the_lips_below_the_eyes_and_author_stores_it(bare_face):
    from usdsmile.cli import main

    assert main(["author", str(bare_face), "--mesh", "/Face/Face", "--profile", "mediapipe468"]) == 0
    rig = usdio.read_rig(usdio.open_stage(bare_face))
    assert rig.jaw_pivot is not None
    kp = {l: rig.keypoints[l].neutral for l in rig.labels}
    assert jaw.pivot_problem(rig.jaw_pivot, kp) is None
    assert rig.jaw_pivot[2] < min(kp[l][2] for l in jaw.LIPS) - 1.4 * (kp["LI"][0] - kp["RI"][0])
    assert kp["LI"][1] < rig.jaw_pivot[1] < kp["LF"][1]


@pytest.mark.parametrize("pivot,why", [((0.0, -3.0, 20.0), "not behind the lips"),
                                       ((0.0, 9.0, -8.0), "not below the eyes")])
def test_a_jaw_pivot_inside_out_is_refused_and_nothing_is_written(hero, villain, tmp_path, pivot, why):
    from pxr import Gf, Sdf

    stage = usdio.open_stage(villain)
    rig = usdio.read_rig(stage)
    prim = stage.GetPrimAtPath(rig.path)
    prim.CreateAttribute("jawPivot", Sdf.ValueTypeNames.Point3d, custom=False,
                         variability=Sdf.VariabilityUniform).Set(Gf.Vec3d(*pivot))
    stage.GetRootLayer().Save()
    before = digest(villain)
    out = tmp_path / "out.usda"
    proc = run_cli("transfer", hero, villain, "--smile", "knowing", "-o", out)
    assert proc.returncode == 1, proc.stderr
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1, proc.stderr
    assert str(villain) in lines[0] and f"<{rig.path}>.jawPivot" in lines[0] and why in lines[0]
    assert not out.exists() and digest(villain) == before


def test_eyeball_depth_and_keep_outside_on_a_sphere_mesh():
    face = loop_subdivide(*_icosahedron(), 3)
    pts, tris = face
    pts = pts / np.linalg.norm(pts, axis=1, keepdims=True) * 1.2 + [1.0, 2.0, 3.0]
    ball = Eyeball(np.array([1.0, 2.0, 3.0]), pts, tris)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(200, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = rng.uniform(0.5, 1.8, 200)
    q = ball.centre + u * r[:, None]
    # the mesh is inscribed in the sphere: its depth lies between the sphere's and 1 % less
    assert np.all(ball.depth(q) <= 1.2 - r + 1e-9) and np.all(ball.depth(q) >= 1.2 * 0.99 - r)
    skin = ball.centre + u * 1.3  # 1 mm outside on the neutral
    layer = lid_layer(skin, ball, 0.3, forward=(0, 0, 1))
    assert len(layer.indices) and np.all(u[layer.indices, 2] > 0)
    pressed = skin - u * 0.25  # pushed 1.5 mm into the eyeball
    fixed = pressed + keep_outside(layer, pressed)
    thick = -ball.depth(fixed[layer.indices])
    assert np.all(thick >= layer.thickness * layer.fade - 1e-9)
    far = np.setdiff1d(np.arange(200), layer.indices)
    assert np.array_equal(fixed[far], pressed[far])


def _icosahedron():
    t = (1 + 5 ** 0.5) / 2
    p = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
                  [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=float)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                  [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    return p / np.linalg.norm(p, axis=1, keepdims=True), f


def test_the_warm_path_gives_exactly_the_cold_anatomy(hero, tmp_path, monkeypatch):
    from usdsmile.usd import usdio as io

    stage = usdio.open_stage(hero)
    rig = usdio.read_rig(stage)
    cold, _ = asset_basis(stage, rig, cache_dir=tmp_path)
    reads = []
    real = io.read_mesh
    monkeypatch.setattr(io, "read_mesh", lambda *a, **k: reads.append(k.get("topology", True)) or real(*a, **k))
    warm, _ = asset_basis(usdio.open_stage(hero), rig, cache_dir=tmp_path)
    assert reads == [False]  # points only: the anatomy came from the cache
    for name in ("knowing", "paper_table4"):
        a = shapes.mesh_offsets(rig, rig.smiles[name], cold)
        b = shapes.mesh_offsets(rig, rig.smiles[name], warm)
        assert np.array_equal(a, b)
