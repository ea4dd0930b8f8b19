"""The smile catalogue: Table 1's 32 types and the resolution every --smile uses."""

from __future__ import annotations

import json

import pytest

from usdsmile.cli import main
from usdsmile.core import catalogue
from usdsmile.core.errors import SmileNameError


def test_the_catalogue_holds_table1s_32_types_and_184_adjectives():
    types = catalogue.types()
    assert [t.number for t in types] == list(range(1, 33))
    assert sum(len(t.adjectives) for t in types) == 184
    assert len({t.id for t in types}) == 32
    from pxr import Sdf

    assert all(Sdf.Path.IsValidIdentifier(t.id) for t in types)


@pytest.mark.parametrize("name, expected", [
    ("knowing", "knowing"), ("Knowing smile", "knowing"), ("knowing-smile", "knowing"),
    ("KNOWING_SMILE", "knowing"), ("17", "knowing"), ("conspiratorial", "knowing"),
    ("Naïve", "naive"), ("naive smile", "naive"), ("with-tear", "with_tear"), ("moved", "with_tear"),
    ("Keep straight face", "straight_face"), ("hiddenly", "straight_face"), ("winner's", "victory"),
    ("supercilious smile", "supercilious"), ("Forced smile", "forced"), ("from-heart", "warm"),
])
def test_names_resolve_in_any_reasonable_spelling(name, expected):
    assert catalogue.resolve(name) == expected


@pytest.mark.parametrize("adjective, groups", [
    ("weak", {"forced", "rueful"}), ("lopsided", {"forced", "shy"}),
    ("crazy", {"supercilious", "excited"}), ("happy", {"hearty", "satisfied"}),
    ("joyful", {"hearty", "satisfied"}), ("slight", {"cold", "satisfied"}),
])
def test_an_adjective_under_several_groups_is_ambiguous_and_lists_them(adjective, groups):
    with pytest.raises(SmileNameError) as err:
        catalogue.resolve(adjective)
    assert set(err.value.candidates) == groups
    assert "ambiguous" in str(err.value)


def test_every_id_the_catalogue_prints_resolves_to_its_type():
    # "forced" is also an adjective of bitter, "supercilious" of hypocrite: the id still wins
    for t in catalogue.types():
        assert catalogue.resolve(t.id) == t.id
        assert catalogue.resolve(t.id.upper().replace("_", "-")) == t.id
    assert catalogue.resolve("forced") == "forced" and catalogue.resolve("supercilious") == "supercilious"


def test_an_unknown_name_suggests_the_nearest():
    with pytest.raises(SmileNameError, match="did you mean knowing"):
        catalogue.resolve("knowin")
    with pytest.raises(SmileNameError, match="unknown"):
        catalogue.resolve("zzzz")


def test_custom_types_on_an_asset_resolve_to_themselves():
    assert catalogue.resolve("paper_table4", extra=["paper_table4"]) == "paper_table4"
    assert catalogue.select("knowing smile", ["knowing", "paper_table4"]) == "knowing"


def test_select_says_which_sets_the_asset_has():
    from usdsmile.core.errors import AssetError

    with pytest.raises(AssetError, match="the asset has: knowing, paper_table4"):
        catalogue.select("warm", ["knowing", "paper_table4"], file="hero.usda")


def test_cli_lists_all_types(capsys):
    assert main(["catalogue"]) == 0
    assert len(capsys.readouterr().out.strip().splitlines()) == 32
    assert main(["catalogue", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["types"]) == 32


def test_cli_resolves_a_name(capsys):
    assert main(["catalogue", "conspiratorial", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["id"] == "knowing"


@pytest.mark.parametrize("name", ["happy", "grinning-ish"])
def test_cli_exits_1_on_ambiguous_or_unknown_names_with_one_line(capsys, name):
    assert main(["catalogue", name]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("usdsmile catalogue: error:")
