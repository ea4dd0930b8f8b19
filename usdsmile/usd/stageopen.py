"""Opening a face asset as a USD stage, with one clear line for every way a file can be wrong,
and the name messages give it (the asset, never a working copy or an edit layer).

Part of the rig reader (:mod:`usdsmile.usd.usdio` re-exports every name here).
"""

from __future__ import annotations

import contextlib
import os

from usdsmile.core.errors import InputError

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def open_stage(path: str | os.PathLike, *, load_all: bool = True):
    """Open a USD stage, or raise :class:`InputError` with one clear line."""
    import stat

    file = original_file(os.fspath(path))  # messages name the asset, not a working copy
    path = os.fspath(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            raise InputError(f"dangling symbolic link (to {os.readlink(path)})", file=file) from None
        resolved = _resolve_identifier(path)
        if resolved is None:
            raise InputError("no such file", file=file) from None
        if not os.path.exists(resolved):  # a resolver identifier that is no local file: USD's to open
            return _open(path, file, load_all)
        path, st = resolved, os.stat(resolved)
    except OSError as exc:
        raise InputError(f"cannot stat: {exc.strerror or exc}", file=file) from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError("is a folder, not a USD file", file=file)
    if not stat.S_ISREG(st.st_mode):
        raise InputError("is not a regular file (a FIFO, device or socket); usdsmile reads regular files only",
                         file=file)
    if not path.lower().endswith(USD_SUFFIXES):
        raise InputError(f"not a USD file (expected {', '.join(USD_SUFFIXES)})", file=file)
    if st.st_size == 0:
        raise InputError("empty file, not a USD layer", file=file)
    if not os.access(path, os.R_OK):
        raise InputError("cannot read the file (permission denied)", file=file)
    return _open(path, file, load_all)


def _resolve_identifier(path: str) -> str | None:
    """What USD's asset resolver makes of a name that is no file here, or None."""
    from pxr import Ar

    try:
        resolved = str(Ar.GetResolver().Resolve(path))
    except Exception:  # noqa: BLE001 - a resolver's own failure: treat as "no such file"
        return None
    return resolved or None


def _open(path: str, file: str, load_all: bool):
    from pxr import Sdf, Tf, Usd

    from usdsmile.usd.inputs import check_layer_tree

    try:
        cached = Sdf.Layer.Find(path)
        if cached is not None and not cached.dirty:
            cached.Reload()  # another handle may hold a stale copy of a file changed on disk
        layers = check_layer_tree(path, file=file)  # noqa: F841 - held so the stage reuses them
        stage = Usd.Stage.Open(path, Usd.Stage.LoadAll if load_all else Usd.Stage.LoadNone)
    except InputError:
        raise
    except Tf.ErrorException as exc:
        raise InputError(f"cannot open as USD: {_first_error(exc).replace(path, file)}", file=file,
                         hint="is the file truncated or corrupt, or not USD at all?") from None
    except Exception as exc:  # noqa: BLE001 - anything else the USD bindings raise
        raise InputError(f"cannot open as USD: {type(exc).__name__}: {exc}", file=file) from None
    if stage is None:
        raise InputError("cannot open as USD", file=file)
    return stage


def _first_error(exc: Exception) -> str:
    """The useful part of a Tf.ErrorException: the quoted commentary of its first error."""
    import re

    try:
        text = " ".join(str(exc).split())
    except UnicodeDecodeError:  # USD's message quotes the bad bytes of a non-UTF-8 text layer
        return "the text layer is not UTF-8 (USD's .usda files are UTF-8 text)"
    start = text.find(" : '")
    if start >= 0:
        end = text.find("'", start + 4)
        if end > start:
            text = text[start + 4:end]
    return re.sub(r"pxrInternal_v[0-9_]+__pxrReserved__::", "", text)[:300]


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


def stage_file(stage) -> str:
    """The file a stage's messages should name (the asset, not a working copy or edit layer)."""
    root = stage.GetRootLayer()
    if root.anonymous and root.subLayerPaths:
        return str(root.subLayerPaths[0])
    path = root.realPath or root.identifier
    return _ALIASES.get(os.path.realpath(path), path) if root.realPath else path
