"""Which file a message names: the asset as the user gave it, never the working copy an
in-place edit writes, the path USD resolved, or the anonymous layer an edit sublayers it in.

Every reader (:mod:`usdsmile.usd.usdio`, :mod:`usdsmile.usd.meshread`,
:mod:`usdsmile.usd.rigpick`) names files through :func:`stage_file`.
"""

from __future__ import annotations

import contextlib
import os

_ALIASES: dict[str, str] = {}


@contextlib.contextmanager
def file_alias(working_copy: str | os.PathLike, shown_as: str | os.PathLike):
    """Name ``shown_as`` in messages about a stage opened from ``working_copy``."""
    key = os.path.realpath(working_copy)
    _ALIASES[key] = str(shown_as)
    try:
        yield
    finally:
        _ALIASES.pop(key, None)


def original_file(path: str) -> str:
    """The asset a working copy stands for (see :func:`file_alias`), else ``path`` itself."""
    return _ALIASES.get(os.path.realpath(path), path)


_GIVEN: dict[str, str] = {}  # real path -> the path as a caller gave it to open_stage (for messages)


def forget() -> None:
    """Start a new command's naming (a batch worker runs thousands of commands in one process)."""
    _GIVEN.clear()


def remember(path: str, file: str) -> None:
    """Name ``file`` (as the caller gave it) in messages about the stage opened from ``path``."""
    if len(_GIVEN) < 4096:
        _GIVEN.setdefault(os.path.realpath(path), file)


def _shown(path: str) -> str:
    real = os.path.realpath(path)
    return _ALIASES.get(real) or _GIVEN.get(real, path)


def stage_file(stage) -> str:
    """The file a stage's messages should name (the asset as given, not a working copy or edit layer)."""
    root = stage.GetRootLayer()
    if root.anonymous and root.subLayerPaths:
        return _shown(str(root.subLayerPaths[0]))
    return _shown(root.realPath) if root.realPath else root.identifier
