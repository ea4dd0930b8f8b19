"""The batch journal: one JSON line per finished task, so a rerun skips what is done.

A record holds the task's key (its command line and folder), its result, and the content
digest (SHA-256) of every file it read or wrote, taken after it ran. A rerun skips a task
whose last record succeeded and whose files all still have those digests; anything else
runs again (a failed task, a changed input, a deleted or edited output). Each record is
appended under ``flock`` and fsynced before the next task is counted as done, so a batch
killed at any moment (SIGKILL included) loses no finished task, and several processes
(farm chunks on shared storage) can append to one journal.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from pathlib import Path

from usdsmile.core.atomic import TEMP_MARK
from usdsmile.core.errors import InputError, OutputError

FORMAT = "usdsmile.batch-journal"
VERSION = 1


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
    try:
        with open(p, "rb") as fh:
            return hashlib.file_digest(fh, "sha256").hexdigest()
    except FileNotFoundError:
        return None
    except OSError:
        return None


def digests(paths) -> dict[str, str | None]:
    return {p: digest(p) for p in sorted(set(paths))}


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
    if set(files) != set(task.reads) | set(task.writes):
        return False
    return all(files[p] is not None and digest(p) == files[p] for p in files)


def append(path: Path, record: dict) -> None:
    """Add one record durably (flock, write, fsync)."""
    line = json.dumps({"format": FORMAT, "version": VERSION, **record}, sort_keys=True) + "\n"
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    except OSError as exc:
        raise OutputError(f"cannot write the batch journal ({exc.strerror or exc})", file=str(path)) from None
    try:
        with contextlib.suppress(ImportError):
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX)
        os.write(fd, line.encode())
        os.fsync(fd)
    finally:
        os.close(fd)
