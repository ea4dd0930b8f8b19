"""The smile library (issue 13): FACS recipes for the 32 types, measured on the ICT face with
usdsmile's own measure path, reproducible exactly, and usable on any rigged face."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usdsmile import library
from usdsmile.core import catalogue, params, recipes
from usdsmile.core.tolerances import LIPS_CROSS

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples"
DATA = ROOT / "usdsmile" / "data"


def run(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, env=env, cwd=cwd or ROOT)


def usdsmile(*args):
    return run("usdsmile", *map(str, args))


# ---------------------------------------------------------------- recipes and sets


def test_every_type_of_table_1_has_a_recipe_with_reasons_and_references_and_a_measured_set():
    ids = [t.id for t in catalogue.types()]
    assert list(recipes.type_ids()) == ids and len(ids) == 32
    assert list(library.types()) == ids
    doc = recipes.document()
    cited = {k for t in ids for k in recipes.get(t).references}
    assert {"EF1982", "ACR2009", "R2017", "EDF1990"} <= cited
    for t in ids:
        r = recipes.get(t)
        assert r.aus and len(r.reasoning) > 60 and r.references, t
        assert all(0 < max(lr) <= 1 for lr in r.aus.values()), t
        assert r.table1_only == (r.references == ("LI_TABLE1",)), t  # no study: the adjectives alone decide
        s = library.rig().smiles[t]
        assert s.provenance.method == "measured" and s.mode == "fapu"
        assert f"smile_recipes v{doc['version']}" in s.provenance.source and "sha256:" in s.provenance.source
        assert np.abs(s.parameters).max() > 0.01, t  # every recipe moves the key points
        np.testing.assert_array_equal(s.rotation, r.head)
    # what the literature says, in shapes: Duchenne = AU6 + AU12; contempt one-sided; false without AU6
    assert recipes.shape_weights(recipes.get("warm")) == {
        "cheekSquint_L": 1.0, "cheekSquint_R": 1.0, "mouthSmile_L": 1.0, "mouthSmile_R": 1.0}
    sup = recipes.shape_weights(recipes.get("supercilious"))
    assert sup["mouthDimple_L"] > 0 and "mouthDimple_R" not in sup and sup["mouthSmile_L"] > sup["mouthSmile_R"]
    assert "AU6" not in recipes.get("forced").aus and "AU15" in recipes.get("bitter").aus
    assert recipes.get("shy").head[0] > 0 and recipes.gaze(recipes.get("shy"))[1] < 0  # head and gaze down


def test_the_au_table_is_the_ict_readme_s_and_names_only_shapes_ict_has():
    from ictfaces import ict_data

    names = {str(n) for n in ict_data()["expression_names"]}
    table = recipes.au_shapes()
    readme = (SAMPLES / "source" / "ict" / "README.md").read_text()
    for au, entry in table.items():
        shapes = entry.get("both", []) + entry.get("left", []) + entry.get("right", [])
        assert shapes and set(shapes) <= names, au
        row = next(l for l in readme.splitlines() if l.startswith(f"| {au.rstrip('LR')} {entry['name']}"))
        assert all(s in row for s in shapes), au


def test_the_usd_layer_holds_the_same_sets_as_the_json_readable_with_smile_set_api():
    from usdsmile.usd import usdio

    stage = usdio.open_stage(DATA / library.USDA_NAME)
    rig = usdio.read_rig(stage)
    assert rig.path == library.RIG_PATH and sorted(rig.smiles) == sorted(library.types())
    assert all(stage.GetPrimAtPath(rig.path).HasAPI("SmileSetAPI_1", t) for t in library.types())
    ref = library.rig()
    for t in library.types():
        np.testing.assert_array_equal(rig.smiles[t].parameters, ref.smiles[t].parameters)
        assert rig.smiles[t].provenance.source == ref.smiles[t].provenance.source
    np.testing.assert_array_equal(rig.neutral(), ref.neutral())


def test_regenerating_the_library_reproduces_the_shipped_numbers_exactly_and_names_a_difference(tmp_path, capsys):
    from usdsmile.library.__main__ import main

    assert main(["--check"]) == 0, capsys.readouterr().err
    assert "32 smile sets reproduce" in capsys.readouterr().out
    shutil.copy(DATA / library.JSON_NAME, tmp_path)
    shutil.copy(DATA / library.USDA_NAME, tmp_path)
    doc = json.loads((tmp_path / library.JSON_NAME).read_text())
    doc["sets"][21]["parameters"][16][0] += 1e-12  # warm, LI.x: a change far below any printed digit
    (tmp_path / library.JSON_NAME).write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n")
    assert main(["--check", "--data", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.endswith(": warm") and len(err.splitlines()) == 1
    assert run("usdsmile.library", "--check", "--npz", tmp_path / "none.npz").returncode == 1


# ---------------------------------------------------------------- on other faces


def _in_order(smiling: dict) -> list[str]:
    """Anatomical order of smiling key points (face frame): what a smile must not break."""
    x = {l: p[0] for l, p in smiling.items()}
    y = {l: p[1] for l, p in smiling.items()}
    bad = []
    for s, sign in (("L", 1.0), ("R", -1.0)):
        if min(y[f"{s}A"], y[f"{s}B"], y[f"{s}C"]) <= max(y[f"{s}D"], y[f"{s}E"], y[f"{s}F"]):
            bad.append(f"{s} brow not above its eye")
        if y[f"{s}E"] <= y[f"{s}G"]:
            bad.append(f"{s}E not above {s}G")
        if not sign * x[f"{s}A"] < sign * x[f"{s}B"] < sign * x[f"{s}C"] or not sign * x[f"{s}D"] < sign * x[f"{s}F"]:
            bad.append(f"{s} inner/outer swapped")
    es = (x["LD"] + x["LF"] - x["RD"] - x["RF"]) / 2
    # pressed lips may cross a little, as validate's face-frame rule and author allow
    if min(y["LG"], y["RG"]) <= max(y["LI"], y["RI"], y["J"]) or y["J"] < y["K"] - LIPS_CROSS * es \
            or x["LI"] <= x["RI"]:
        bad.append("lips out of order")
    return bad


def _check_on(path: Path, rig_prim: str | None = None) -> None:
    from usdsmile.mesh import shapes
    from usdsmile.usd import usdio

    rig = usdio.read_rig(usdio.open_stage(path), rig_prim)
    assert set(library.types()) <= set(rig.smiles)
    for t in library.types():
        s = rig.smiles[t]
        assert s.provenance.method == "transferred" and library.LABEL in s.provenance.source
        assert _in_order(shapes.smiling_positions(rig, s)) == [], (path.name, t)


def test_library_types_go_onto_the_hero_and_the_villain_validate_and_keep_anatomical_order(tmp_path):
    outs = []
    for face in ("hero", "villain"):
        out = tmp_path / f"{face}_lib.usda"
        r = usdsmile("transfer", "--library", SAMPLES / f"{face}.usda", "--smile", "all", "-o", out)
        assert r.returncode == 0, r.stderr
        _check_on(out)
        outs.append(out)
    one = usdsmile("transfer", SAMPLES / "villain.usda", "--smile", "warm", "-o", tmp_path / "v_warm.usda")  # SRC omitted
    assert one.returncode == 0 and "from usdsmile smile library v1" in one.stdout, one.stderr
    v = usdsmile("validate", *outs, tmp_path / "v_warm.usda")
    assert v.returncode == 0, v.stdout + v.stderr


def test_library_types_go_onto_ict_faces_of_other_identities(tmp_path):
    from ictfaces import ict_face

    outs = []
    # wide: its inner lips cross by 0.47 mm at rest (0.020 eye widths), a real closed mouth
    for identity in ("narrow", "wide", {"identity004": 3.0, "identity006": -3.0, "identity008": 3.0}):
        face = ict_face(tmp_path, identity, smile=False, name=None if isinstance(identity, str) else "other")
        out = tmp_path / f"{face.stem}_lib.usda"
        r = usdsmile("transfer", "--library", face, "--smile", "all", "--no-mesh", "-o", out)
        assert r.returncode == 0, r.stderr
        _check_on(out)
        outs.append(out)
        shy = tmp_path / f"{face.stem}_shy.usda"  # with the mesh and the attached meshes
        r = usdsmile("transfer", face, "--smile", "shy", "-o", shy)
        assert r.returncode == 0 and "attached meshes" in r.stdout, r.stderr
        outs.append(shy)
    v = usdsmile("validate", *outs)
    assert v.returncode == 0, v.stdout + v.stderr


def test_warm_from_the_library_lies_close_to_ict_s_own_duchenne_on_another_identity(tmp_path):
    """ICT adds the same expression deltas (cm) to every identity; the library's fapu set scales
    with each face's proportions, so the two differ by the identity's proportions only."""
    from ictfaces import ict_face

    from usdsmile.library.use import library_sets
    from usdsmile.usd import usdio

    figures = []
    for identity in ("wide", "mixed"):
        rig = usdio.read_rig(usdio.open_stage(ict_face(tmp_path, identity, smile=True)))
        own = rig.smiles["duchenne"]  # measured from this identity's AU6 + AU12 shapes at weight 1
        neutral = rig.neutral(own.labels)
        duchenne = params.apply(own.labels, neutral, own.parameters, mode=own.mode)
        warm = library_sets(rig, ["warm"])["warm"].smiling
        err = np.linalg.norm(warm - duchenne, axis=1)
        motion = np.linalg.norm(duchenne - neutral, axis=1)
        figures.append((identity, err.max() / motion.max(), np.sqrt((err ** 2).mean() / (motion ** 2).mean())))
        assert motion.max() > 1.0  # cm: the lip corners move
    print("warm vs ICT's Duchenne (max error / max motion, rms / rms):", figures)
    assert all(f[1] < 0.3 and f[2] < 0.3 for f in figures), figures
    assert min(f[1] for f in figures) < 0.1


def test_bake_and_inspect_take_library_types_and_say_so_when_the_face_lacks_one(tmp_path):
    out = tmp_path / "v.bake.usda"
    r = usdsmile("bake", SAMPLES / "villain.usda", "--library", "--smile", "warm:1-24,shy:25-48", "-o", out)
    assert r.returncode == 0, r.stderr
    assert "warm: 1-24" in r.stdout and "shy: 25-48" in r.stdout
    assert usdsmile("validate", out).returncode == 0
    no = usdsmile("bake", SAMPLES / "hero.usda", "--smile", "warm", "-o", tmp_path / "h.bake.usda")
    assert no.returncode == 1 and "--library" in no.stderr and len(no.stderr.strip().splitlines()) == 1
    bad = usdsmile("bake", SAMPLES / "villain.usda", "--library", "--smile", "duchenne", "-o", tmp_path / "x.usda")
    assert bad.returncode == 1 and "unknown smile name 'duchenne'" in bad.stderr
    usage = usdsmile("transfer", "--library", SAMPLES / "hero.usda", SAMPLES / "villain.usda", "--smile", "warm")
    assert usage.returncode == 2 and "give DST only" in usage.stderr
    assert not list(tmp_path.glob("x*")) and not (tmp_path / "h.bake.usda").exists()


def test_catalogue_name_shows_the_library_set_and_the_recipe():
    r = usdsmile("catalogue", "radiant")
    assert r.returncode == 0
    assert "library: yes" in r.stdout and "AU6 1 + AU12 1" in r.stdout and "Ekman" in r.stdout
    j = json.loads(usdsmile("catalogue", "gloomy", "--json").stdout)
    assert j["library"] is True and j["recipe"]["table1_only"] is True
    assert j["recipe"]["shapes"]["mouthPress_L"] == 0.3


def test_match_puts_a_set_measured_from_a_recipe_first(tmp_path):
    """A recipe measured on another ICT identity (its own neutral + the shapes) is recognised."""
    from ictfaces import ict_data, ict_face, ict_points

    from usdsmile.library import build, match
    from usdsmile.measure import fit_to
    from usdsmile.usd import rigwrite, usdio
    from usdsmile.usd.edit import editing

    face = ict_face(tmp_path, "mixed", smile=False)
    runs = build.measure_recipes(face, ict_data(), library.types(), ict_points("mixed"))
    _, rig = next(runs)
    measured = {t: s for t, _, _, _, s in runs}
    firsts = {t: match.rank(rig, s, library.rig())[0].type_id for t, s in measured.items()}
    assert firsts == {t: t for t in measured}
    with editing(face) as edit:
        prim = edit.stage.GetPrimAtPath(rig.path)
        rigwrite.write_smile_set(prim, fit_to(usdio.read_rig(edit.stage), measured["sheepish"].with_(name="mine")))
    r = usdsmile("catalogue", "--match", face, "--smile", "mine", "--json")
    assert r.returncode == 0, r.stderr
    ranking = json.loads(r.stdout)["ranking"]
    assert len(ranking) == 32 and ranking[0]["type"] == "sheepish"
    assert ranking[0]["distance"] < ranking[1]["distance"]


@pytest.mark.gl
def test_inspect_draws_a_library_type_on_a_face_that_lacks_it(tmp_path):
    out = tmp_path / "villain_shy.png"
    r = usdsmile("inspect", SAMPLES / "villain.usda", "--library", "--smile", "shy", "-o", out, "--size", "320x180",
                 "--json")
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 1000 and json.loads(r.stdout)["smiles"] == ["shy"]
    no = usdsmile("inspect", SAMPLES / "villain.usda", "--library", "-o", out)
    assert no.returncode == 2 and "--library needs --smile" in no.stderr


def test_the_usd_layer_is_compared_by_its_sets_not_its_text(tmp_path):
    from usdsmile.library.__main__ import usda_differs

    doc = library.document()
    assert usda_differs(DATA / library.USDA_NAME, doc) == []
    text = (DATA / library.USDA_NAME).read_text()
    (tmp_path / "a.usda").write_text(text.replace("\n", "\n\n", 40))  # other spacing: the same layer
    assert usda_differs(tmp_path / "a.usda", doc) == []
    at = text.index("smileSet:bitter:parameters = [(") + len("smileSet:bitter:parameters = [(")
    end = text.index(",", at)
    value = float(text[at:end])
    (tmp_path / "b.usda").write_text(text[:at] + repr(value * (1 + 1e-12)) + text[end:])
    assert usda_differs(tmp_path / "b.usda", doc) == ["bitter"]


def test_top_keeps_the_nearest_n_of_the_full_ranking_in_order_and_refuses_zero():
    hero = SAMPLES / "hero.usda"
    full = usdsmile("catalogue", "--match", hero, "--smile", "knowing", "--json")
    top = usdsmile("catalogue", "--match", hero, "--smile", "knowing", "--json", "--top", "3")
    assert full.returncode == 0 and top.returncode == 0, full.stderr + top.stderr
    ranking = json.loads(full.stdout)["ranking"]
    assert len(ranking) == 32 and json.loads(top.stdout)["ranking"] == ranking[:3]
    text = usdsmile("catalogue", "--match", hero, "--smile", "knowing", "--top", "2")
    rows = [ln for ln in text.stdout.splitlines() if ln[:4].strip().rstrip(".").isdigit()]
    assert [r.split()[1] for r in rows] == [m["type"] for m in ranking[:2]]
    bad = usdsmile("catalogue", "--match", hero, "--smile", "knowing", "--top", "0")
    assert bad.returncode == 2 and bad.stderr.strip().endswith("--top must be at least 1, got 0")
