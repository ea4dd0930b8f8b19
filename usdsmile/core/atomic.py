"""Atomic writes: a temporary file beside the target, then rename.

A reader (or a process killed mid-write) sees either the old file whole or the
new file whole; two writers racing leave one of them complete. Set
``USDSMILE_FSYNC=1`` to also fsync the file and its folder before the rename, so
the new file survives a power loss too (slower on large assets).

Temporary files are named ``.<name>.usdsmile-tmp-<pid>-<random><suffix>`` beside the
target (:func:`is_temporary` recognises them; every command ignores them), and the
next write of the same target removes those whose process is gone (a killed edit).
A target that is a symbolic link is written through the link: the file it points to
is replaced, the link stays.

In-place edits hold an advisory lock (:func:`locked`: ``flock`` on the asset itself) from
reading the asset to renaming the new version over it, so concurrent writers of one asset
run one after the other and none loses another's change. ``USDSMILE_LOCK_TIMEOUT``
(seconds, default 600) bounds the wait.
"""

from __future__ import annotations

import contextlib
import glob
import os
from pathlib import Path
from typing import Callable, Iterator

from usdsmile.core import environment
from usdsmile.core.errors import OutputError

TEMP_MARK = ".usdsmile-tmp-"

#: temporaries this process has created and not yet renamed or removed (see
#: :func:`remove_live_temporaries`, what the open-timeout guard calls before it exits)
_LIVE: set[Path] = set()
#: outputs this process has published (renamed into place) since :func:`published` was last
#: reset: what a command stopped by a signal after its last rename has, in fact, written
PUBLISHED: list[Path] = []
DEFAULT_LOCK_TIMEOUT = environment.SETTINGS["USDSMILE_LOCK_TIMEOUT"].default


def is_temporary(path: str | os.PathLike) -> bool:
    """True for usdsmile's own temporary files (never assets)."""
    return TEMP_MARK in os.path.basename(os.fspath(path))


def real_target(path: str | os.PathLike) -> Path:
    """The file a write to ``path`` should replace: a symbolic link's target, else ``path``."""
    path = check_name(path)
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def check_name(path: str | os.PathLike, *, what: str = "output") -> Path:
    """``path``, or :class:`OutputError` if a part of it is over 255 bytes (NAME_MAX), which
    the operating system would refuse with ENAMETOOLONG on the first look at it."""
    path = Path(path)
    if any(len(os.fsencode(part)) > 255 for part in path.parts):
        raise OutputError(f"{what}'s name is longer than 255 bytes, which file systems refuse", file=_short(path))
    return path


def _pid_alive(pid: int) -> bool:
    """Whether process ``pid`` still runs. A zombie (killed, not yet reaped: a SIGKILLed batch's
    worker whose new parent never reaps it) writes nothing any more and counts as gone."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: it exists, owned by someone else
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            state = fh.read().rsplit(b")", 1)[1].split()[0]
        return state not in (b"Z", b"X")
    except (OSError, IndexError):
        return True


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Remove the temporary files (and folders: a rosbag2 being written) a killed writer left
    beside ``path``; return them."""
    path = Path(path)
    removed = []
    pattern = os.path.join(glob.escape(os.fspath(path.parent)), f".{glob.escape(path.name)}{TEMP_MARK}*")
    for tmp in glob.glob(pattern):
        rest = os.path.basename(tmp)[len(path.name) + 1 + len(TEMP_MARK):]
        pid = rest.split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            with contextlib.suppress(OSError):
                if os.path.isdir(tmp) and not os.path.islink(tmp):
                    import shutil

                    shutil.rmtree(tmp)
                else:
                    os.unlink(tmp)
                removed.append(Path(tmp))
    return removed


def _lock_timeout() -> float:
    return environment.get("USDSMILE_LOCK_TIMEOUT")


@contextlib.contextmanager
def locked(path: str | os.PathLike, *, timeout: float | None = None) -> Iterator[Path]:
    """Hold the advisory edit lock of the existing file ``path`` (waits for other writers).

    The lock is ``flock`` on the file itself, so no lock file is left anywhere. A writer
    replaces the file by rename, so a waiter that gets the lock checks that it locked the
    file now at ``path`` (same inode) and otherwise locks the new one. Where ``fcntl`` is
    missing (Windows) edits are not serialised.
    """
    import time

    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield Path(path)
        return
    target = real_target(path)
    wait = _lock_timeout() if timeout is None else timeout
    deadline = time.monotonic() + wait
    while True:
        try:
            fd = os.open(target, os.O_RDONLY)
        except OSError as exc:
            raise OutputError(f"cannot open to lock it: {exc.strerror or exc}", file=str(path)) from None
        try:
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        raise OutputError(f"another process is editing it (waited {wait:g} s for its lock; "
                                          "USDSMILE_LOCK_TIMEOUT sets the wait)", file=str(path)) from None
                    time.sleep(0.02)
            try:
                current = os.stat(target).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                current = False
        except BaseException:
            os.close(fd)
            raise
        if current:
            break
        os.close(fd)  # the file was replaced while we waited: lock the new one
    try:
        yield target
    finally:
        os.close(fd)


def check_writable(path: str | os.PathLike, *, what: str = "output") -> Path:
    """Raise :class:`OutputError` early if ``path`` cannot be (re)written."""
    path = check_name(path, what=what)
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
def replacing(path: str | os.PathLike, *, record: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); rename it over ``path`` on success
    (and add it to :data:`PUBLISHED`, unless ``record`` is False: a cache file, not an output)."""
    path = real_target(path)
    check_writable(path)
    remove_stale_temporaries(path)
    tmp_path = None
    try:  # created inside the try: a signal right after the file appears still removes it
        tmp_path = _new_temporary(path)
        yield tmp_path
        if not tmp_path.is_file() or tmp_path.stat().st_size == 0:
            raise OutputError("nothing was written", file=str(path))
        durable = environment.get("USDSMILE_FSYNC")
        if durable:
            with open(tmp_path, "rb+") as fh:
                os.fsync(fh.fileno())
        if path.exists():
            os.chmod(tmp_path, path.stat().st_mode & 0o7777)
        else:
            os.chmod(tmp_path, 0o666 & ~_umask())
        with signals_held():  # a Ctrl-C or SIGTERM lands after the bookkeeping, never between
            os.replace(tmp_path, path)
            if record:
                PUBLISHED.append(path)
        if durable:
            _fsync_dir(path.parent)
    except OutputError:
        raise  # already names the output (an OSError too: not wrapped again)
    except OSError as exc:
        raise OutputError(f"could not write: {exc.strerror or exc}", file=str(path)) from exc
    finally:
        if tmp_path is not None:
            _LIVE.discard(tmp_path)
            with contextlib.suppress(FileNotFoundError):
                tmp_path.unlink()


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Defer SIGINT and SIGTERM for a few instructions (main thread); delivered after. Hold
    them around a rename that publishes an output and its note in :data:`PUBLISHED`.

    Python runs a signal's handler in the main thread whichever thread the kernel gave the
    signal to (USD's worker threads do not block it), so the handlers are swapped for one
    that only notes the signal, and the noted signals are raised again once the real handlers
    are back: a signal during the section lands after its bookkeeping, never between."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []
    held = (signal.SIGINT, signal.SIGTERM)
    real = {signum: signal.signal(signum, lambda signum, _frame: noted.append(signum)) for signum in held}
    try:
        yield
    finally:
        for signum, handler in real.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)  # None: set outside Python
        for signum in dict.fromkeys(noted):
            signal.raise_signal(signum)


def remove_live_temporaries() -> None:
    """Remove every temporary this process still holds (for an exit that skips ``finally``)."""
    for tmp in list(_LIVE):
        _LIVE.discard(tmp)
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def _new_temporary(path: Path) -> Path:
    """Create an empty, uniquely named temporary file beside ``path`` (see the module doc)."""
    import secrets

    for _ in range(100):
        tmp = path.parent / f".{path.name}{TEMP_MARK}{os.getpid()}-{secrets.token_hex(4)}{path.suffix}"
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
            _LIVE.add(tmp)
            return tmp
        except FileExistsError:
            continue
    raise OutputError("cannot create a temporary file beside it", file=str(path))


def write_with(path: str | os.PathLike, writer: Callable[[Path], object], *, record: bool = True) -> Path:
    """Call ``writer(tmp_path)`` and move the result over ``path`` atomically."""
    with replacing(path, record=record) as tmp:
        writer(tmp)
    return Path(path)


def write_text(path: str | os.PathLike, text: str, *, record: bool = True) -> Path:
    return write_with(path, lambda tmp: tmp.write_text(text, encoding="utf-8"), record=record)


def export_layer(layer, path: str | os.PathLike) -> Path:
    """Export an Sdf.Layer to ``path`` atomically (the format follows the suffix)."""

    def _export(tmp: Path) -> None:
        try:
            ok = layer.Export(os.fspath(tmp))
        except Exception as exc:  # noqa: BLE001 - Tf.ErrorException (core imports no pxr): disk full, ...
            raise OutputError(f"USD could not export the layer: {usd_reason(exc, tmp, path)}",
                              file=str(path)) from None
        if not ok:
            raise OutputError("USD could not export the layer", file=str(path))

    return write_with(path, _export)


def usd_reason(exc: Exception, tmp: str | os.PathLike, path: str | os.PathLike) -> str:
    """The gist of a USD write error, naming ``path`` where USD named the temporary ``tmp``."""
    import re

    text = " ".join(str(exc).split())
    quoted = re.findall(r" : '([^']*)'", text)  # the commentary of each error, without USD's source lines
    return ("; ".join(dict.fromkeys(quoted)) or text).replace(os.fspath(tmp), os.fspath(path))[:300]


def _short(path: Path) -> str:
    """The path for a message: a 300-byte name is cut in the middle."""
    text = str(path)
    return text if len(text) <= 120 else f"{text[:60]}...{text[-40:]}"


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
