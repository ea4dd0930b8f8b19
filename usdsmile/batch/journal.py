"""The batch journal: one JSON line per finished task, so a rerun skips what is done.

A record holds the task's key (its command line and folder), its result, and the content
digest (SHA-256) of every file it read or wrote and of every local layer those pull in
(sublayers, references, clips), taken after it ran. A rerun skips a task
whose last record succeeded and whose files all still have those digests; anything else
runs again (a failed task, a changed input, a deleted or edited output). Each record is
written (appended under ``flock``, by the worker that ran the task in a local batch:
:func:`append`) before its task is counted as done, so a batch killed at any moment (SIGKILL
included: the kernel holds what was written) loses no finished task, and several processes
(a batch's workers, farm chunks on shared storage) can append to one journal. A running
batch (:class:`Writer`) fsyncs the file at most every :data:`SYNC_SECONDS` and when it ends, not
after every record (an fsync cost ~2 ms a task, as much as validating a small asset): a
machine that loses power mid-batch may lose the last fraction of a second of records,
whose tasks then simply run again.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

from usdsmile.core.atomic import TEMP_MARK
from usdsmile.core.errors import InputError, OutputError

FORMAT = "usdsmile.batch-journal"
VERSION = 1

#: a running batch's journal is fsynced at most this often (and when the batch ends)
SYNC_SECONDS = 0.25


def default_path(jobs: str) -> Path:
    return Path("usdsmile-batch.journal") if jobs == "-" else Path(str(jobs) + ".journal")


def digest(path: str) -> str | None:
    """SHA-256 of a file's bytes, of a folder's files (names and contents), or None if absent."""
    p = Path(path)
    if p.is_dir():
        h = hashlib.sha256()
        for f in sorted(q for q in p.rglob("*") if q.is_file() and TEMP_MARK not in q.name):
            h.update(str(f.relative_to(p)).encode() + b"\0" + (digest(str(f)) or "").encode() + b"\0")
        return "dir:" + h.hexdigest()
    known = _scan(path)
    return None if known is None else known[0]


def _scan(path: str) -> tuple[str, bool] | None:
    """A file's SHA-256 and whether its bytes hold an ``@`` (every asset path a .usda layer names
    is ``@...@``), from one read; None if absent or unreadable (or a folder)."""
    try:
        st = os.stat(path)
        key = (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)  # the file itself, whatever names it
        known = _DIGESTS.get(key)
        if known is not None:
            return known
        with open(path, "rb") as fh:
            data = fh.read()
    except (OSError, ValueError):  # absent, unreadable, a folder
        return None
    value = (hashlib.sha256(data).hexdigest(), b"@" in data)
    if len(_DIGESTS) < 65536:
        _DIGESTS[key] = value
    return value


#: (digest, holds an '@') by (device, inode, size, mtime): a source that 200 transfers read is
#: read and hashed once per process, not 400 times (after each task and at each rerun's check),
#: and a task's own files once for both its dependency scan and its record
_DIGESTS: dict[tuple, tuple[str, bool]] = {}


def digests(paths) -> dict[str, str | None]:
    return {p: digest(p) for p in sorted(set(paths))}


def layer_dependencies(paths) -> list[str]:
    """The local files the USD files among ``paths`` pull in (sublayers, references, payloads,
    value clips, transitively; :func:`usdsmile.usd.inputs.check_layer_tree`), not ``paths``
    themselves: a task's verdict also depends on them (``validate out/v.usda`` reads the
    ``villain.usda`` it sublayers)."""
    from usdsmile.usd.usdio import USD_SUFFIXES

    named = set(paths)
    usd = [p for p in named if p.lower().endswith(USD_SUFFIXES) and _may_refer(p)]
    if not usd:
        return []
    from usdsmile.core.errors import UsdSmileError
    from usdsmile.usd.inputs import check_layer_tree

    found: set[str] = set()
    for path in usd:
        try:
            layers = check_layer_tree(path, file=path)
        except UsdSmileError:  # the task has said what is wrong with it
            continue
        for layer in layers:
            real = layer.realPath
            if real and os.path.isfile(real) and real not in named and os.path.realpath(real) != os.path.realpath(path):
                found.add(real)
    return sorted(found)


def _may_refer(path: str) -> bool:
    """Whether ``path`` is a file that may pull in others: False for a missing one, and for a text
    layer that names no asset (no ``@``): no need to parse it for dependencies."""
    if not os.path.isfile(path):
        return False
    if not path.lower().endswith(".usda"):
        return True
    known = _scan(path)
    return True if known is None else known[1]


def record_files(reads, writes, ok: bool = True) -> dict[str, str | None]:
    """The digests a task's record keeps: what it names and, for a task that succeeded (the
    only kind a rerun may skip, :func:`is_done`), the layers those pull in."""
    named = list(reads) + list(writes)
    return digests(named + layer_dependencies(named)) if ok else digests(named)


def load(path: Path) -> dict[str, dict]:
    """The last record of each task key (a torn last line from a crash is ignored)."""
    records: dict[str, dict] = {}
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return records
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot be read as a batch journal ({exc})", file=str(path)) from None
    for line in text.splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue  # the line a killed writer left half-written
        if isinstance(rec, dict) and rec.get("format") == FORMAT and "key" in rec:
            records[rec["key"]] = rec
    return records


def is_done(record: dict | None, task) -> bool:
    """Whether ``task`` finished and nothing it touched has changed since."""
    if not record or record.get("status") != "ok":
        return False
    files = record.get("files", {})
    if not set(task.reads) | set(task.writes) <= set(files):  # the rest: layers they pulled in
        return False
    return all(files[p] is not None and digest(p) == files[p] for p in files)


def _line(record: dict) -> bytes:
    return (json.dumps({"format": FORMAT, "version": VERSION, **record}, sort_keys=True) + "\n").encode()


def _open(path: Path) -> int:
    try:
        return os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    except OSError as exc:
        raise OutputError(f"cannot write the batch journal ({exc.strerror or exc})", file=str(path)) from None


def _write_locked(fd: int, data: bytes) -> None:
    """One whole append under ``flock`` (other batches and farm chunks may share the file)."""
    try:
        import fcntl
    except ImportError:
        os.write(fd, data)
        return
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        os.write(fd, data)
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)


#: this process's open journals (a batch worker appends each task it finishes; opened once)
_APPEND_FDS: dict[str, int] = {}


def append(path: str, record: dict) -> None:
    """Append one record from a worker process: written (under ``flock``) before the worker
    returns the task, not fsynced (the batch's :class:`Writer` fsyncs the file for all)."""
    fd = _APPEND_FDS.get(path)
    if fd is not None and not _same_file(fd, path):  # removed or replaced since: append to the new one
        os.close(_APPEND_FDS.pop(path))
        fd = None
    if fd is None:
        fd = _APPEND_FDS[path] = _open(Path(path))
    _write_locked(fd, _line(record))


def _same_file(fd: int, path: str) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def size(path: Path) -> int:
    try:
        return os.path.getsize(path)
    except OSError:
        return 0


def records_since(path: Path, offset: int) -> list[dict]:
    """The records appended from byte ``offset`` on, in order (what a running batch's workers
    journaled: the parent reads them when a worker died before returning its chunk)."""
    records: list[dict] = []
    try:
        with open(path, "rb") as fh:
            fh.seek(offset)
            data = fh.read()
    except OSError:
        return records
    for line in data.decode("utf-8", "replace").splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict) and rec.get("format") == FORMAT and "key" in rec:
            records.append(rec)
    return records


class Writer:
    """The journal of a running batch: each record written as its task finishes, fsynced at
    most every :data:`SYNC_SECONDS` and on close."""

    def __init__(self, path: Path):
        self.path = path
        self.fd = -1
        self.synced = True
        self.last_sync = 0.0

    def __enter__(self) -> "Writer":
        return self

    def append(self, record: dict) -> None:
        if self.fd < 0:
            self.fd = _open(self.path)
        _write_locked(self.fd, _line(record))
        self.synced = False
        now = time.monotonic()
        if now - self.last_sync >= SYNC_SECONDS:
            self.sync(now)

    def written_elsewhere(self) -> None:
        """Workers appended to the file: fsync it with this batch's own records (an fsync is the
        file's, whichever descriptor asks), at most every :data:`SYNC_SECONDS` and on close."""
        if self.fd < 0:
            self.fd = _open(self.path)
        self.synced = False
        now = time.monotonic()
        if now - self.last_sync >= SYNC_SECONDS:
            self.sync(now)

    def sync(self, now: float | None = None) -> None:
        if self.fd >= 0 and not self.synced:
            os.fsync(self.fd)
            self.synced = True
            self.last_sync = time.monotonic() if now is None else now

    def __exit__(self, *exc) -> None:
        if self.fd >= 0:
            try:
                self.sync()
            finally:
                os.close(self.fd)
                self.fd = -1
