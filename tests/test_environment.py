"""Every USDSMILE_* setting is read by one set of rules: defaults, bad values refused by name."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from usdsmile.core import atomic, deadline, environment, limits, progress
from usdsmile.core.errors import UsageError

from conftest import run_cli

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name,text,value", [
    ("USDSMILE_OPEN_TIMEOUT", "", 600.0),
    ("USDSMILE_OPEN_TIMEOUT", " 0 ", 0.0),
    ("USDSMILE_LOCK_TIMEOUT", "2.5", 2.5),
    ("USDSMILE_PROGRESS_DELAY", "0", 0.0),
    ("USDSMILE_MAX_INPUT_BYTES", "1024", 1024),
    ("USDSMILE_PROGRESS", "ALWAYS", "always"),
    ("USDSMILE_FSYNC", "yes", True),
    ("USDSMILE_FSYNC", "0", False),
    ("USDSMILE_FSYNC", "", False),
    ("USDSMILE_CACHE_DIR", "/tmp/x", "/tmp/x"),
    ("SOURCE_DATE_EPOCH", "1700000000", 1700000000),
])
def test_a_well_formed_value_is_read(name, text, value):
    assert environment.get(name, {name: text}) == value


@pytest.mark.parametrize("name,text", [
    ("USDSMILE_OPEN_TIMEOUT", "soon"), ("USDSMILE_OPEN_TIMEOUT", "inf"),
    ("USDSMILE_LOCK_TIMEOUT", "5min"), ("USDSMILE_LOCK_TIMEOUT", "-1"),
    ("USDSMILE_PROGRESS_DELAY", "nan"), ("USDSMILE_MAX_INPUT_BYTES", "1e9"),
    ("USDSMILE_PROGRESS", "sometimes"), ("USDSMILE_FSYNC", "2"),
    ("SOURCE_DATE_EPOCH", "yesterday"),
])
def test_a_malformed_value_is_a_usage_error_naming_the_variable(name, text):
    with pytest.raises(UsageError, match=rf"^{name}=.*: expected "):
        environment.get(name, {name: text})


def test_the_modules_read_their_setting_through_the_one_table():
    assert deadline.DEFAULT_SECONDS == environment.SETTINGS[deadline.ENV].default
    assert limits.DEFAULT_MAX_INPUT_BYTES == environment.SETTINGS["USDSMILE_MAX_INPUT_BYTES"].default
    assert atomic.DEFAULT_LOCK_TIMEOUT == environment.SETTINGS["USDSMILE_LOCK_TIMEOUT"].default
    assert progress.DELAY == environment.SETTINGS[progress.DELAY_ENV].default
    assert deadline.seconds_from_env({"USDSMILE_OPEN_TIMEOUT": "3"}) == 3.0
    assert progress.mode_from_env({"USDSMILE_PROGRESS": "never"}) == "never"


def test_every_setting_is_documented_with_its_default():
    text = (ROOT / "docs" / "security.md").read_text()
    rows = dict(re.findall(r"^\| `([A-Z_]+)` \| [^|]+ \| ([^|]+) \|", text, re.M))
    assert set(rows) == set(environment.SETTINGS)
    for name, setting in environment.SETTINGS.items():
        shown = rows[name].strip()
        if setting.default is None:
            assert shown == "—"
        else:
            assert environment.parse(name, "0" if shown == "0" and setting.kind == "flag" else shown) \
                == setting.default, name


@pytest.mark.parametrize("name,text", [("USDSMILE_LOCK_TIMEOUT", "5min"),
                                       ("USDSMILE_PROGRESS_DELAY", "soon"),
                                       ("USDSMILE_FSYNC", "maybe")])
def test_the_command_refuses_a_bad_setting_before_any_work(tmp_path, name, text):
    out = tmp_path / "out.usda"
    proc = run_cli("transfer", ROOT / "samples" / "hero.usda", ROOT / "samples" / "villain.usda",
                   "--smile", "knowing", "-o", out, env={name: text})
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0], proc.stderr
    assert not out.exists() and not list(tmp_path.iterdir())
