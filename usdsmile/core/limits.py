"""The byte budget of what a command reads (pure: the CLI checks it before importing USD).

Every regular file of an asset's layer tree counts: the file, its sublayers, references,
payloads and value clips (``usdsmile.usd.inputs`` adds them up before USD reads each one).
"""

from __future__ import annotations

import os

from usdsmile.core.errors import UsageError

DEFAULT_MAX_INPUT_BYTES = 32 * 1024 ** 3  # 32 GiB: a shot's caches, not a face asset, get near it
MAX_INPUT_BYTES_ENV = "USDSMILE_MAX_INPUT_BYTES"


def max_input_bytes(environ=os.environ) -> int:
    """The byte budget of one asset's layer tree (``USDSMILE_MAX_INPUT_BYTES``, an integer)."""
    text = environ.get(MAX_INPUT_BYTES_ENV, "").strip()
    if not text:
        return DEFAULT_MAX_INPUT_BYTES
    if not (text.isascii() and text.isdigit()) or len(text) > 20 or int(text) <= 0:
        raise UsageError(f"{MAX_INPUT_BYTES_ENV}={text[:40]!r}: expected a positive whole number of bytes")
    return int(text)
