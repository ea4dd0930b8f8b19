"""The byte budget of what a command reads (pure: the CLI checks it before importing USD).

Every regular file of an asset's layer tree counts: the file, its sublayers, references,
payloads and value clips (``usdsmile.usd.inputs`` adds them up before USD reads each one).
"""

from __future__ import annotations

from usdsmile.core import environment

MAX_INPUT_BYTES_ENV = "USDSMILE_MAX_INPUT_BYTES"
DEFAULT_MAX_INPUT_BYTES = environment.SETTINGS[MAX_INPUT_BYTES_ENV].default  # 32 GiB: a shot's caches get near it


def max_input_bytes(environ=None) -> int:
    """The byte budget of one asset's layer tree (``USDSMILE_MAX_INPUT_BYTES``, an integer)."""
    return environment.get(MAX_INPUT_BYTES_ENV, environ)
