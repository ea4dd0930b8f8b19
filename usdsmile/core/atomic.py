"""Atomic writes: a temporary file beside the target, then rename.

A reader (or a process killed mid-write) sees either the old file whole or the
new file whole; two writers racing leave one of them complete. Set
``USDSMILE_FSYNC=1`` to also fsync the file and its folder before the rename, so
the new file survives a power loss too (slower on large assets).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Callable, Iterator

from usdsmile.core.errors import OutputError


def check_writable(path: str | os.PathLike, *, what: str = "output") -> Path:
    """Raise :class:`OutputError` early if ``path`` cannot be (re)written."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.exists() and (not os.access(path, os.W_OK) or not path.stat().st_mode & 0o222):
        # no write bit for anyone: read-only by intent, even for root
        raise OutputError(f"{what} is read-only", file=str(path))
    if path.is_dir():
        raise OutputError(f"{what} is a folder", file=str(path))
    if not parent.is_dir():
        raise OutputError(f"folder of the {what} does not exist", file=str(path))
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"folder of the {what} is not writable", file=str(path))
    return path


@contextlib.contextmanager
def replacing(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); rename it over ``path`` on success."""
    path = Path(path)
    check_writable(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if not tmp_path.is_file() or tmp_path.stat().st_size == 0:
            raise OutputError("nothing was written", file=str(path))
        durable = os.environ.get("USDSMILE_FSYNC", "") not in ("", "0")
        if durable:
            with open(tmp_path, "rb+") as fh:
                os.fsync(fh.fileno())
        if path.exists():
            os.chmod(tmp_path, path.stat().st_mode & 0o7777)
        else:
            os.chmod(tmp_path, 0o666 & ~_umask())
        os.replace(tmp_path, path)
        if durable:
            _fsync_dir(path.parent)
    except OSError as exc:
        raise OutputError(f"could not write: {exc.strerror or exc}", file=str(path)) from exc
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()


def write_with(path: str | os.PathLike, writer: Callable[[Path], object]) -> Path:
    """Call ``writer(tmp_path)`` and move the result over ``path`` atomically."""
    with replacing(path) as tmp:
        writer(tmp)
    return Path(path)


def write_text(path: str | os.PathLike, text: str) -> Path:
    return write_with(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def export_layer(layer, path: str | os.PathLike) -> Path:
    """Export an Sdf.Layer to ``path`` atomically (the format follows the suffix)."""

    def _export(tmp: Path) -> None:
        if not layer.Export(os.fspath(tmp)):
            raise OutputError("USD could not export the layer", file=str(path))

    return write_with(path, _export)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
