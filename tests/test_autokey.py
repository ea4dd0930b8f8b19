"""author --auto: key points found on face meshes we did not make, in any placement, and refusals.

Ground truth: the MediaPipe profile's vertices on the hero and the villain (and on copies of
them re-ordered or decimated by vertex clustering), the ICT-FaceKit's Multi-PIE landmarks
(samples/source/ict/README.md) on its neutral head and on identities built from its PCA
modes. Distances are in |LF - RF| (the outer-eye-corner distance) of the ground truth.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import sparse
from scipy.sparse.csgraph import dijkstra

import ictfaces
import samplefaces
from usdsmile.cli import main
from usdsmile.core import frame, params
from usdsmile.core.errors import AssetError, KeyPointError
from usdsmile.mesh import autokey, topology
from usdsmile.mesh.surface import snap
from usdsmile.usd import usdio

from conftest import SAMPLES, digest, run_cli

ICT = Path(__file__).resolve().parents[1] / "samples/source/ict/ict_facekit.npz"
MP = json.loads((SAMPLES / "source" / "keypoints_mediapipe468.json").read_text())["keypoints"]
CORE = autokey.LABELS  # the 18 surface key points (pupils are checked apart)
Y_UP = np.array([0.0, 1.0, 0.0])


# ----------------------------------------------------------------------------- faces


def mp_truth(points):
    return {l: points[e["vertex"]] for l, e in MP.items() if e["vertex"] is not None}


def cluster_decimate(points, triangles, cell):
    """Vertex-clustering decimation: other topology, other vertex order, points on the surface."""
    key = np.floor((points - points.min(axis=0)) / cell + [0.31, 0.17, 0.23]).astype(np.int64)
    _, lab = np.unique(key, axis=0, return_inverse=True)
    lab = lab.ravel()
    k = lab.max() + 1
    q = np.zeros((k, 3))
    np.add.at(q, lab, points)
    q /= np.bincount(lab, minlength=k)[:, None]
    t = lab[triangles]
    t = t[(t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])]
    _, first = np.unique(np.sort(t, axis=1), axis=0, return_index=True)
    t = t[np.sort(first)]
    used = np.unique(t)
    remap = np.full(k, -1)
    remap[used] = np.arange(len(used))
    q, t = q[used], remap[t]
    order = np.random.default_rng(7).permutation(len(q))  # and renumbered
    return snap(points, q, triangles)[2][order], np.argsort(order)[t]


def ict_face(identity=(), expression=None):
    """The whole ICT head (all 17 parts, one mesh) of ``identity`` (a name of
    ictfaces.IDENTITIES or (mode, standard deviations) pairs) with ``expression`` weights
    ({name: w}) and its landmark key points (moved with the expression)."""
    d = np.load(ICT)
    if isinstance(identity, str):
        identity = [(int(name[-3:]), w) for name, w in ictfaces.IDENTITIES[identity].items()]
    p = d["neutral"].astype(np.float64)
    for i, w in identity:
        p = p + w * d["identities"][i]
    names = list(d["expression_names"])
    for name, w in (expression or {}).items():
        p = p + w * d["expressions"][names.index(name)]
    tris, _ = topology.triangulate(d["face_vertex_counts"], d["face_vertex_indices"])
    lm = d["landmarks68"]
    g = {"LA": 22, "LB": 24, "LC": 26, "RA": 21, "RB": 19, "RC": 17, "LD": 42, "LF": 45, "RD": 39, "RF": 36,
         "LI": 54, "RI": 48, "J": 62, "K": 66}
    truth = {l: p[lm[k]] for l, k in g.items()}
    # lid centres: on the skin's edge path through the lid landmarks, midway between the corners
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    e = e[(e < 14062).all(axis=1)]
    graph = sparse.coo_matrix((np.linalg.norm(p[e[:, 0]] - p[e[:, 1]], axis=1), (e[:, 0], e[:, 1])),
                              shape=(len(p), len(p))).tocsr()

    def path(a, b):
        _, pred = dijkstra(graph, directed=False, indices=a, return_predecessors=True)
        out = [b]
        while out[-1] != a:
            out.append(pred[out[-1]])
        return out[::-1]

    def lid(*marks):
        idx = sum((path(lm[a], lm[b])[:-1] for a, b in zip(marks, marks[1:])), []) + [lm[marks[-1]]]
        poly = p[idx]
        xm = (poly[0, 0] + poly[-1, 0]) / 2
        o = np.argsort(poly[:, 0])
        return np.array([np.interp(xm, poly[o, 0], poly[o, c]) for c in range(3)])

    truth.update(LE=lid(42, 43, 44, 45), LG=lid(42, 47, 46, 45), RE=lid(39, 38, 37, 36), RG=lid(39, 40, 41, 36))
    truth.update(LH=p[21451], RH=p[23021])  # front poles of the eyeballs (the cornea apex)
    return p, tris, truth


def errors(result, truth):
    ew = np.linalg.norm(truth["LF"] - truth["RF"])
    return {l: float(np.linalg.norm(result.points[l].position - truth[l]) / ew) for l in result.points if l in truth}


def units(points: dict):
    f = frame.fit(points)
    return params.face_units(CORE, frame.to_face(np.array([points[l] for l in CORE]), f))


def check_accuracy(result, truth, *, each=0.05, mean=0.02, each_brows=None, unit_tol=0.10, skip_units=()):
    err = errors(result, truth)
    core = {l: err[l] for l in CORE}
    for label, e in core.items():
        limit = each_brows if (each_brows and label[-1] in "ABC" and len(label) == 2) else each
        assert e <= limit, f"{label}: {e:.3f} |LF-RF| off (at most {limit})\n{core}"
    assert np.mean(list(core.values())) <= mean, core
    mine, ref = units({l: result.points[l].position for l in CORE}), units(truth)
    for u in ("ES", "MW", "IRISD", "EMS", "FD"):
        if u not in skip_units:
            assert abs(mine[u] / ref[u] - 1) <= unit_tol, f"{u}: {mine[u]:.4f} vs {ref[u]:.4f}"
    return err


# ------------------------------------------------------------------- cached placements


@pytest.fixture(scope="module")
def hero_face():
    return samplefaces.canonical_face(2)


@pytest.fixture(scope="module")
def villain_mesh():
    stage = usdio.open_stage(SAMPLES / "villain.usda")
    mesh = usdio.read_mesh(stage, "/Villain/Face")
    rig = usdio.read_rig(stage)
    truth = {l: k.binding.position(mesh.points) for l, k in rig.keypoints.items() if k.binding.on_mesh}
    return mesh, truth


#: the ICT heads built here: the neutral and identities of ICT's PCA modes, several at once
#: (the named ones are tests/ictfaces.py's, every mode at +-3 standard deviations)
ICT_FACES = {"neutral": (), "wide": "wide", "narrow": "narrow", "mixed": "mixed", "id0+2.5": ((0, 2.5),),
             "id1-2.5,id2+2": ((1, -2.5), (2, 2.0)), "id3+3,id4-3": ((3, 3.0), (4, -3.0))}
#: measured, not the goal (0.05 each, mean 0.02): the outer brows are 0.060-0.074 off on every ICT
#: head and the narrow head's mean is 0.0212 (docs/author.md, "Where the goals are not met")
BROWS_MEASURED = 0.08
MEAN_MEASURED = {"narrow": 0.022}


@pytest.fixture(scope="module")
def ict_placed():
    """name -> (placement, truth) of an ICT head of ICT_FACES, placed once per module."""
    cache = {}

    def get(name):
        if name not in cache:
            p, t, truth = ict_face(ICT_FACES[name])
            cache[name] = autokey.place(p, t, Y_UP), truth
        return cache[name]

    return get


# ----------------------------------------------------------------------------- accuracy



def test_hero_through_the_cli_every_point_close_with_json_confidence(hero, tmp_path, capsys):
    out = tmp_path / "auto.usda"
    before = digest(hero)
    assert main(["author", str(hero), "--mesh", "/Hero/Face", "--auto", "-o", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert digest(hero) == before
    assert set(doc["auto"]["points"]) == set(CORE)  # no eyeball piece in the hero's mesh
    assert all(0.0 <= p["confidence"] <= 1.0 for p in doc["auto"]["points"].values())
    assert doc["auto"]["points"]["LE"]["how"].startswith("margin")
    assert doc["unbound"] == ["LH", "RH"]
    mesh = usdio.read_mesh(usdio.open_stage(out), "/Hero/Face")
    rig = usdio.read_rig(usdio.open_stage(out))
    truth = mp_truth(mesh.points)
    ew = np.linalg.norm(truth["LF"] - truth["RF"])
    err = {l: np.linalg.norm(rig.keypoints[l].binding.position(mesh.points) - truth[l]) / ew for l in CORE}
    assert max(err.values()) <= 0.05 and np.mean(list(err.values())) <= 0.02, err
    assert rig.keypoints["LB"].binding.kind == "barycentric"
    assert set(rig.smiles) == {"knowing", "paper_table4"}  # refitted to the new key points


def test_villain_z_up_metres_turned(villain_mesh):
    mesh, truth = villain_mesh
    stage = usdio.open_stage(SAMPLES / "villain.usda")
    from usdsmile import autoauthor

    bound, result, _ = autoauthor.find(stage, mesh)
    check_accuracy(result, truth)


def test_decimated_renumbered_villain(villain_mesh):
    # IRISD is left out: 2 mm cells reshape the villain's 5 mm-tall eye openings themselves
    # (+15 % against the undecimated lids the truth is taken from)
    mesh, truth = villain_mesh
    p, t = cluster_decimate(mesh.points, mesh.triangles, 0.002)
    assert len(p) < 0.8 * len(mesh.points)
    stage = usdio.open_stage(SAMPLES / "villain.usda")
    from usdsmile import autoauthor

    check_accuracy(autokey.place(p, t, autoauthor.stage_up_in_mesh(stage, mesh.path)), truth,
                   skip_units=("IRISD",))


def test_decimated_renumbered_hero(hero_face):
    # a 2 mm cell: coarser loses the eye openings' shape (IRISD +14 % at 2.5 mm, on the mesh itself)
    p, t = cluster_decimate(hero_face.points, hero_face.triangles, 0.2)
    assert len(p) < 0.7 * len(hero_face.points)
    check_accuracy(autokey.place(p, t, Y_UP), mp_truth(hero_face.points))


@pytest.mark.parametrize("name", list(ICT_FACES))
def test_ict_heads_all_parts_in_one_mesh(ict_placed, name):
    # every point but the brows within 0.05 |LF-RF|, the mean within 0.02 and all five facial
    # units (FD included) within 10 % of the landmarks' rig, on heads built here
    result, truth = ict_placed(name)
    err = check_accuracy(result, truth, mean=MEAN_MEASURED.get(name, 0.02), each_brows=BROWS_MEASURED)
    assert all(err[l] <= 0.02 for l in ("LD", "LF", "RD", "RF")), err  # the eye corners on the mesh
    assert result.points["LE"].how.startswith("margin") and err["LE"] < 0.02
    assert result.points["LD"].how.startswith("inner end") and result.points["LF"].how.startswith("outer end")
    assert result.points["LH"].vertex is not None and err["LH"] < 0.05  # on the eyeball piece


#: ICT identities tuned on by no rule and no other test (bench/autokey_accuracy.py's unseen set):
#: before the plane-free openings, the first's K was 0.050 off, the second's upper lids 0.373 (the
#: template's lids off the eye opening), the third's mouth 0.17 (the template's lips 0.15 too high)
UNSEEN_ICT = {"id6-3,id8+3": ((6, -3.0), (8, 3.0)), "id3-2.7,id4+2.9,id6+2.9": ((3, -2.7), (4, 2.9), (6, 2.9)),
              "id6+2.4,id7+2.4": ((6, 2.4), (7, 2.4))}


@pytest.mark.parametrize("name", list(UNSEEN_ICT))
def test_unseen_ict_identities_every_point_but_the_brows(name):
    p, t, truth = ict_face(UNSEEN_ICT[name])
    err = errors(autokey.place(p, t, Y_UP), truth)
    rest = {l: err[l] for l in CORE if l[-1] not in "ABC"}
    assert max(rest.values()) <= 0.05 and np.mean(list(rest.values())) <= 0.02, rest


@pytest.mark.xfail(strict=True, reason="goal not met (docs/author.md): ICT's Multi-PIE brows sit 0.035-0.05 "
                   "eye widths above the brow ridge the template's brows land on; the outer brows are "
                   "0.060-0.074 off")
def test_ict_brows_within_the_goal(ict_placed):
    worst = {name: max(errors(*ict_placed(name))[l] for l in ("LA", "LB", "LC", "RA", "RB", "RC"))
             for name in ICT_FACES}
    assert max(worst.values()) <= 0.05, worst


# ------------------------------------------------------------------ invariance, rerun


@pytest.fixture(scope="module")
def auto_a(tmp_path_factory, canonical_face):
    """The bare canonical face, Y-up cm, rigged once by author --auto."""
    a = tmp_path_factory.mktemp("auto") / "a.usda"
    samplefaces.write_face_asset(a, canonical_face, name="A", rig=False)
    out = a.with_name("a_rig.usda")
    assert main(["author", str(a), "--mesh", "/A/Face", "--auto", "-o", str(out)]) == 0
    return a, usdio.read_rig(usdio.open_stage(out))


def bindings(rig):
    return {l: (k.binding.kind, k.binding.vertex_indices, k.binding.weights, k.binding.face_index)
            for l, k in rig.keypoints.items()}


def test_turned_and_re_unitted_asset_gives_the_same_face_frame_numbers(tmp_path, canonical_face, auto_a):
    _, ra = auto_a
    b = tmp_path / "b.usda"
    # the points themselves turned 35 degrees about the up axis, moved, in Z-up metres
    turn = np.radians(35.0)
    c, s = np.cos(turn), np.sin(turn)
    pts = canonical_face.points @ np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]]).T
    face_b = samplefaces.FaceMesh(pts + [40.0, -5.0, 12.0], canonical_face.triangles, None)
    samplefaces.write_face_asset(b, face_b, name="B", rig=False,
                                 placement=samplefaces.Placement("Z", 1.0, (3.0, -2.0, 1.0), 20.0))
    assert main(["author", str(b), "--mesh", "/B/Face", "--auto"]) == 0
    rb = usdio.read_rig(usdio.open_stage(b))
    assert np.abs(rb.neutral() * 100.0 - ra.neutral()).max() < 1e-4
    assert {l: v[1] for l, v in bindings(ra).items()} == {l: v[1] for l, v in bindings(rb).items()}


def test_a_rerun_gives_identical_bindings(auto_a):
    a, first = auto_a
    out = a.with_name("a_rig2.usda")
    assert main(["author", str(a), "--mesh", "/A/Face", "--auto", "-o", str(out)]) == 0
    assert bindings(usdio.read_rig(usdio.open_stage(out))) == bindings(first)


# ----------------------------------------------------------------------------- refusals


def sphere(n=30, r=8.0):
    u, v = np.meshgrid(np.linspace(0, np.pi, n), np.linspace(0, 2 * np.pi, 2 * n, endpoint=False), indexing="ij")
    p = r * np.stack([np.sin(u) * np.cos(v), np.cos(u), np.sin(u) * np.sin(v)], -1).reshape(-1, 3)
    m, t = 2 * n, []
    for i in range(n - 1):
        for j in range(m):
            a, b, c, d = i * m + j, i * m + (j + 1) % m, (i + 1) * m + j, (i + 1) * m + (j + 1) % m
            t += [(a, c, b), (b, c, d)]
    return p, np.array(t)


def rot_z(deg):
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


@pytest.mark.parametrize("case, error, needle", [
    ("sphere", AssetError, "no face found on the mesh"),
    ("two heads", AssetError, "separate pieces of a head's size"),
    ("upside down", AssetError, "upside down against the stage's up axis"),
    ("rolled 90", AssetError, "rolled or pitched 90 degrees"),
    ("empty", AssetError, "the mesh is empty"),
    ("non-manifold", AssetError, "non-manifold"),
])
def test_refusals(canonical_face, case, error, needle):
    p, t = canonical_face.points, canonical_face.triangles
    if case == "sphere":
        p, t = sphere()
    elif case == "two heads":
        p, t = np.r_[p, p + [20.0, 0, 0]], np.r_[t, t + len(p)]
    elif case == "upside down":
        p = p @ np.diag([1.0, -1.0, -1.0])
    elif case == "rolled 90":
        p = p @ rot_z(90).T
    elif case == "empty":
        t = t[:0]
    elif case == "non-manifold":  # a fin on every tenth edge
        fins = np.c_[t[::10, 0], t[::10, 1], np.full(len(t[::10]), len(p))]
        p, t = np.r_[p, [[0.0, 0.0, 20.0]]], np.r_[t, fins]
    with pytest.raises(error, match=needle):
        autokey.place(p, t, Y_UP)


def test_a_rolled_face_within_reach_is_recovered(canonical_face):
    r = autokey.place(canonical_face.points @ rot_z(20).T, canonical_face.triangles, Y_UP)
    assert 15 < r.tilt_deg < 25
    err = errors(r, {l: v @ rot_z(20).T for l, v in mp_truth(canonical_face.points).items()})
    assert max(err[l] for l in CORE) < 0.05


def test_a_fit_residual_over_the_limit_is_refused(canonical_face, monkeypatch):
    rng = np.random.default_rng(0)
    bumpy = canonical_face.points + rng.normal(0.0, 0.1, canonical_face.points.shape)  # measured: 0.014
    monkeypatch.setattr(autokey, "MAX_RESIDUAL", 0.01)
    with pytest.raises(AssetError, match="does not fit the mesh closely"):
        autokey.place(bumpy, canonical_face.triangles, Y_UP)


def test_key_points_out_of_order_are_refused():
    p = {l: autokey.Placed(l, np.zeros(3)) for l in CORE}
    layout = {"A": (0.2, 0.3), "B": (0.35, 0.32), "C": (0.5, 0.25), "D": (0.2, 0.0), "E": (0.35, 0.05),
              "F": (0.5, 0.02), "G": (0.35, -0.05)}
    for l in CORE:
        if len(l) == 2 and l[1] in layout:
            x, y = layout[l[1]]
            p[l].position = np.array([x if l[0] == "L" else -x, y, 0.0])
    p["LI"].position, p["RI"].position = np.array([0.3, -0.7, 0.0]), np.array([-0.3, -0.7, 0.0])
    p["J"].position, p["K"].position = np.array([0.0, -0.68, 0.1]), np.array([0.0, -0.72, 0.1])
    autokey._check_order(p, np.eye(3), 1.0)  # in order
    p["LE"].position, p["LG"].position = p["LG"].position.copy(), p["LE"].position.copy()
    with pytest.raises(KeyPointError, match="LE upper lid not above LG"):
        autokey._check_order(p, np.eye(3), 1.0)


def test_cli_refusal_is_one_line_and_writes_nothing(tmp_path):
    p, t = sphere()
    path = tmp_path / "ball.usda"
    samplefaces.write_face_asset(path, samplefaces.FaceMesh(p, t, None), name="Ball", rig=False)
    before = digest(path)
    proc = run_cli("author", path, "--mesh", "/Ball/Face", "--auto")
    assert proc.returncode == 1, proc.stderr
    lines = [l for l in proc.stderr.strip().splitlines() if l.strip()]
    assert len(lines) == 1 and "</Ball/Face>" in lines[0] and "no face found" in lines[0], proc.stderr
    assert digest(path) == before


@pytest.mark.parametrize("args, needle", [
    (["--auto", "--profile", "mediapipe468"], "not allowed with argument"),
    (["--profile", "mediapipe468", "--review", "x.png"], "--review draws the key points --auto found"),
    (["--auto", "--review", "x.png", "--dry-run"], "leave out --dry-run"),
    (["--auto", "--review", "x.gif"], "unknown image type"),
])
def test_cli_usage(bare_face, args, needle):
    proc = run_cli("author", bare_face, "--mesh", "/Face/Face", *args)
    assert proc.returncode == 2 and needle in proc.stderr, proc.stderr


@pytest.mark.gl
def test_review_draws_the_placed_key_points(tmp_path, canonical_face):
    from test_inspect import gl_problem, is_marker, read

    if problem := gl_problem():
        pytest.skip(problem)
    a = tmp_path / "a.usda"
    samplefaces.write_face_asset(a, canonical_face, name="A", rig=False)
    png, out = tmp_path / "review.png", tmp_path / "rig.usda"
    proc = run_cli("author", a, "--mesh", "/A/Face", "--auto", "-o", out, "--review", png, "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["review"] == str(png)
    img = read(png)
    assert is_marker((img * 255).round()).sum() > 20  # the key-point markers are drawn


@pytest.mark.parametrize("name", ["neutral", "wide"])
def test_what_author_auto_writes_on_an_ict_head_passes_validate(tmp_path, name):
    # every exit-0 output passes validate: author --auto's tolerances (pressed lips may cross
    # by LIPS_CROSS) are validate's too; the wide head's lips cross by 0.02 eye widths
    from usdsmile.validate.runner import validate_file

    p, t, _ = ict_face(ICT_FACES[name])
    path = tmp_path / f"ict_{name}.usda"
    samplefaces.write_face_asset(path, samplefaces.FaceMesh(p, t, None), name="Head", rig=False)
    out = tmp_path / f"ict_{name}_rig.usda"
    rc = main(["author", str(path), "--mesh", "/Head/Face", "--auto", "--no-attach", "-o", str(out)])
    assert rc == 0
    findings = [f"{f.rule}: {f.message}" for f in validate_file(str(out)).findings if f.severity == "error"]
    assert findings == []
