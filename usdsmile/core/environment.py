"""Every ``USDSMILE_*`` environment setting (and ``SOURCE_DATE_EPOCH``), read by one set of rules (pure, no USD).

Each setting has a kind, a default and one parser; unset or empty means the default.
A malformed value is a :class:`~usdsmile.core.errors.UsageError` naming the variable
(exit 2), never a silent fall-back to the default: a studio that sets
``USDSMILE_LOCK_TIMEOUT=5min`` should hear that it was not understood. The ``usdsmile``
command checks them all (:func:`check`) before any work, so a bad value cannot stop a
command halfway; library callers get the same error where the setting is read.

    from usdsmile.core import environment
    environment.get("USDSMILE_OPEN_TIMEOUT")   # -> 600.0
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Mapping

from usdsmile.core.errors import UsageError


@dataclass(frozen=True)
class Setting:
    name: str
    kind: str  # "seconds", "bytes", "whole", "choice", "flag", "path"
    default: object
    help: str
    choices: tuple[str, ...] = ()


SETTINGS: dict[str, Setting] = {s.name: s for s in (
    Setting("USDSMILE_OPEN_TIMEOUT", "seconds", 600.0,
            "seconds a stage may take to open before the command gives up (0: no guard)"),
    Setting("USDSMILE_LOCK_TIMEOUT", "seconds", 600.0,
            "seconds an in-place edit waits for another writer's lock on the same file"),
    Setting("USDSMILE_PROGRESS_DELAY", "seconds", 1.0,
            "seconds of work before a progress bar is drawn on a terminal"),
    Setting("USDSMILE_MAX_INPUT_BYTES", "bytes", 32 * 1024 ** 3,
            "bytes one asset's layer tree may hold (its file, sublayers, references, payloads, clips)"),
    Setting("USDSMILE_PROGRESS", "choice", "auto",
            "progress bars: auto (on a terminal only), always, never",
            choices=("auto", "always", "never")),
    Setting("USDSMILE_FSYNC", "flag", False,
            "1: fsync every output and its folder before the rename that publishes it"),
    Setting("SOURCE_DATE_EPOCH", "whole", None,
            "seconds since 1970 to stamp as provenance `created` instead of now (reproducible outputs)"),
    Setting("USDSMILE_CACHE_DIR", "path", None,
            "the deformation-basis cache folder (default $XDG_CACHE_HOME/usdsmile or ~/.cache/usdsmile)"),
    Setting("USDSMILE_WEB_DIR", "path", None,
            "the folder whose node_modules holds three.js and gltf-validator (default: the checkout's web/)"),
)}

_FLAGS = {"1": True, "true": True, "yes": True, "on": True,
          "0": False, "false": False, "no": False, "off": False}


def parse(name: str, text: str | None) -> object:
    """The value of setting ``name`` given its raw text (None or blank: the default)."""
    setting = SETTINGS[name]
    text = (text or "").strip()
    if not text:
        return setting.default
    if setting.kind == "seconds":
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (0 <= value < math.inf):
            hint = " (0 turns the guard off)" if name == "USDSMILE_OPEN_TIMEOUT" else ""
            raise UsageError(f"{name}={text[:40]!r}: expected a number of seconds{hint}")
        return value
    if setting.kind == "bytes":
        if not (text.isascii() and text.isdigit()) or len(text) > 20 or int(text) <= 0:
            raise UsageError(f"{name}={text[:40]!r}: expected a positive whole number of bytes")
        return int(text)
    if setting.kind == "whole":
        if not (text.isascii() and text.isdigit()) or len(text) > 12:
            raise UsageError(f"{name}={text[:40]!r}: expected a whole number of seconds since 1970")
        return int(text)
    if setting.kind == "choice":
        if text.lower() not in setting.choices:
            raise UsageError(f"{name}={text[:40]!r}: expected one of {', '.join(setting.choices)}")
        return text.lower()
    if setting.kind == "flag":
        if text.lower() not in _FLAGS:
            raise UsageError(f"{name}={text[:40]!r}: expected 1 or 0 (also true/false, yes/no, on/off)")
        return _FLAGS[text.lower()]
    return text  # path: any non-empty text


def get(name: str, environ: Mapping[str, str] | None = None) -> object:
    """Setting ``name`` from ``environ`` (default: this process's environment)."""
    env = os.environ if environ is None else environ
    return parse(name, env.get(name))


def check(environ: Mapping[str, str] | None = None) -> dict[str, object]:
    """Every setting's value; the first malformed one raises :class:`UsageError`."""
    return {name: get(name, environ) for name in SETTINGS}
