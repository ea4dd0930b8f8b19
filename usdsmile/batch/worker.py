"""Running one task inside a long-lived worker: the ``usdsmile`` command, in process.

A worker imports OpenUSD and usdsmile once (:func:`warm`) and then runs task after task
through :func:`usdsmile.cli.main`, so a task costs its work, not a fresh interpreter. The
task's stdout and stderr (USD's own C++ messages included: the file descriptors are
redirected, not just ``sys.stdout``) go to its log file. The same function runs a task
whichever engine called it: the local pool, a Dask worker or a farm chunk.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time

from usdsmile.batch import journal


def warm() -> None:
    """Import what every task needs, once per worker process: OpenUSD, the command line and
    validation (every command's input checks). A command's own modules (transfer's solver,
    ~0.1 s) load with its first task in the worker, and only in a batch that has one."""
    import importlib

    with _no_thread_banner():
        for name in ("pxr.Usd", "pxr.UsdGeom", "pxr.UsdSkel"):
            importlib.import_module(name)
    for name in ("usdsmile.cli", "usdsmile.cli.validate", "usdsmile.validate.runner", "usdsmile.validate.report"):
        importlib.import_module(name)
    from usdsmile.core import progress

    progress.configure("never")


@contextlib.contextmanager
def _no_thread_banner():
    """OpenUSD prints a banner on stderr when ``PXR_WORK_THREAD_LIMIT`` is set, as the local pool
    sets it for its workers: keep it off the batch's terminal, pass anything else through."""
    import tempfile

    sys.stderr.flush()
    try:
        saved = os.dup(2)
        tmp = tempfile.TemporaryFile()
    except (OSError, ValueError):  # no real fd 2
        yield
        return
    os.dup2(tmp.fileno(), 2)
    try:
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        tmp.seek(0)
        text = tmp.read().decode("utf-8", "replace")
        tmp.close()
        kept = [ln for ln in text.splitlines(True)
                if not (set(ln.strip()) <= {"#"} or "PXR_WORK_THREAD_LIMIT is overridden" in ln)]
        if kept:
            sys.stderr.write("".join(kept))
            sys.stderr.flush()


def _open_log(log_path: str):
    try:
        return open(log_path, "w", encoding="utf-8", errors="replace")
    except FileNotFoundError:  # the first task of this log folder (the folder is made once, not each task)
        os.makedirs(os.path.dirname(log_path) or ".", exist_ok=True)
        return open(log_path, "w", encoding="utf-8", errors="replace")


@contextlib.contextmanager
def _captured(log_path: str):
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    py = sys.stdout, sys.stderr
    with _open_log(log_path) as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        sys.stdout = sys.stderr = log
        try:
            yield log
        finally:
            log.flush()
            sys.stdout, sys.stderr = py
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def _last_line(log_path: str) -> str:
    try:
        with open(log_path, encoding="utf-8", errors="replace") as fh:
            lines = [ln.rstrip() for ln in fh if ln.strip()]
    except OSError:
        return ""
    errors = [ln for ln in lines if ": error: " in ln or ln.startswith("usdsmile ")]
    return (errors or lines or [""])[-1][:500]


def _sigterm(handler=None):
    """The SIGTERM handler now; with ``handler``: put it back. (The command installs its own,
    which stops the task cleanly, for the time it runs.) No-op off the main thread (Dask)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    if handler is None:
        return signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, handler)
    return handler


def run_task(task: dict, base: str, log_path: str) -> dict:
    """Run one planned task (``Task.to_json()``) in folder ``base``; its result record."""
    from usdsmile import cli

    start = time.perf_counter()
    cwd = os.getcwd()
    os.chdir(base)
    on_term = _sigterm()
    try:
        with _captured(log_path) as log:
            print(f"$ usdsmile {' '.join(task['argv'])}", file=log, flush=True)
            code = cli.main(["--no-progress", *task["argv"]])
    finally:
        os.chdir(cwd)
        _sigterm(on_term)  # between tasks a SIGTERM just ends the worker (nothing of its own to clean)
    seconds = time.perf_counter() - start
    status = "ok" if code == 0 else "failed"
    return {"key": task["key"], "number": task["number"], "line": task["line"], "command": task["command"],
            "argv": task["argv"], "status": status, "exit": int(code), "seconds": round(seconds, 3),
            "message": "" if code == 0 else _last_line(log_path), "log": log_path,
            "files": journal.record_files(task["reads"], task["writes"], ok=code == 0)}


#: exit codes of a task stopped by Ctrl-C or SIGTERM: not finished, so neither journaled nor
#: followed by the rest of its chunk
_STOPPED = (130, 143)


def run_chunk(tasks: list[dict], base: str, logs: list[str], attempts: list[int], retry: int,
              journal_path: str | None = None) -> list[tuple[dict, bool]]:
    """Run several planned tasks in turn (the local pool sends a chunk per message: one message
    a task cost the batch process ~0.3 ms of CPU a task, a small validate ~4 ms); each one's
    record and whether this worker journaled it. With ``journal_path`` every finished task is appended to the
    journal here, as it finishes (an ok one, or a failed one with no retry left), so a batch
    killed mid-chunk loses none of the chunk's finished tasks."""
    out: list[tuple[dict, bool]] = []
    for task, log, attempt in zip(tasks, logs, attempts):
        rec = run_task(task, base, log)
        rec["attempts"] = attempt
        stopped = rec["exit"] in _STOPPED
        final = rec["status"] == "ok" or (attempt > retry and not stopped)
        if journal_path is not None and final:
            journal.append(journal_path, {k: v for k, v in rec.items() if k != "log"})
        out.append((rec, journal_path is not None and final))
        if stopped:
            break  # the batch is being stopped: the rest of the chunk is not started
    return out
