"""Where tasks run: a local pool of worker processes, or a Dask distributed cluster.

Both are existing engines (``concurrent.futures`` with spawned processes; ``distributed``)
driven by one loop, :func:`execute`: it submits every task whose predecessors are done,
retries a failed task up to ``retry`` times, and marks a task ``blocked`` when one it waits
for failed. Every finished task is journaled before it is counted: the local pool sends tasks
in chunks (:func:`chunks`) and its worker journals each as it finishes
(:func:`usdsmile.batch.worker.run_chunk`); a Dask result is journaled here as it arrives. The
engines only run :func:`usdsmile.batch.worker.run_chunk`; the order, the journal and the
report are the same whichever runs it."""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path
from typing import Callable

from usdsmile.batch import journal, worker
from usdsmile.core.errors import EXIT_TIMEOUT, UsageError


def _die_with_parent() -> None:
    """Spawned worker: end when the batch does (a SIGKILLed batch leaves no worker writing)."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
        if os.getppid() == 1:  # the parent already went
            os._exit(1)
    worker.warm()


def _ready() -> None:
    """A no-op task: submitting one per worker starts the workers (spawn, imports) at once."""


@contextlib.contextmanager
def _worker_env(jobs: int):
    """The environment the pool's workers start with: with two or more workers, the CPUs
    divided by the workers as OpenUSD work threads each (one each when they fill the CPUs: the
    workers are the parallelism; 2 workers x 2 TBB threads on 2 cores cost ~7% more CPU on
    1,000 small validates). A limit the user set is kept."""
    import os

    from usdsmile.batch.run import default_jobs

    threads = max(1, default_jobs() // max(1, jobs))
    if jobs <= 1 or "PXR_WORK_THREAD_LIMIT" in os.environ:
        yield
        return
    os.environ["PXR_WORK_THREAD_LIMIT"] = str(threads)
    try:
        yield
    finally:
        os.environ.pop("PXR_WORK_THREAD_LIMIT", None)


class LocalEngine:
    """``-j N`` worker processes on this machine, each importing USD once. ``start``: start
    them now (a batch does so before it reads and plans JOBS, so the workers' ~0.3 s of
    interpreter start and imports overlap the planning instead of following it)."""

    name = "local"

    def __init__(self, jobs: int, start: bool = False):
        self.jobs = jobs
        self._pool = self._new()
        if start:
            with _worker_env(jobs):  # the pool spawns a worker per submission until it has ``jobs``
                for _ in range(jobs):
                    self._pool.submit(_ready)

    def _new(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        return ProcessPoolExecutor(self.jobs, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_die_with_parent)

    #: tasks go in chunks (:func:`worker.run_chunk`), journaled by the worker that runs them
    chunked = True

    def submit(self, *args):
        with _worker_env(self.jobs):  # a submission may start a worker
            try:
                return self._pool.submit(worker.run_chunk, *args)
            except RuntimeError:  # a worker died (killed, out of memory): start a new pool
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = self._new()
                return self._pool.submit(worker.run_chunk, *args)

    def close(self, interrupted: bool = False) -> None:
        """Shut the pool, ending its workers with SIGTERM. ``interrupted`` (Ctrl-C, SIGTERM):
        that stops the running tasks, each of which then removes its temporary files as a
        stopped command does; otherwise every task has returned (and is journaled) and the
        idle workers just end, instead of tearing down an interpreter that loaded OpenUSD
        (~0.1 s at the end of every batch)."""
        for proc in list(getattr(self._pool, "_processes", {}).values()):
            with contextlib.suppress(OSError, AttributeError):
                proc.terminate()
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskEngine:
    """A Dask distributed cluster: ``tcp://HOST:PORT`` (a running scheduler) or ``local``."""

    name = "dask"
    chunked = False  # one task a Dask task (its own scheduling); the batch journals each result

    def __init__(self, address: str, jobs: int):
        self.jobs = jobs
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise UsageError("--dask needs the 'distributed' package (pip install 'usdsmile[batch]')") from None
        self._cluster = None
        if address == "local":
            self._cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                         dashboard_address=None)
            address = self._cluster.scheduler_address
        try:
            self._client = Client(address, timeout=30)
        except OSError as exc:
            if self._cluster is not None:
                self._cluster.close()
            raise UsageError(f"--dask {address}: no Dask scheduler answers there ({exc})") from None
        self._client.run(worker.warm)

    def submit(self, *args):
        return self._client.submit(worker.run_chunk, *args, pure=False)

    def close(self, interrupted: bool = False) -> None:
        self._client.close()  # releases this client's futures: the scheduler drops what still runs
        if self._cluster is not None:
            self._cluster.close()


#: a task lost with a worker another task ended (the open-timeout guard ends its process) runs
#: again, at most this many times
REQUEUES = 3


def _lost(task, log: str, since: float) -> dict | None:
    """The record of a task whose worker died under it: a timed-out open (its own log, written
    since ``since``, ends with the guard's line: exit 124) or None (a neighbour's doing, or unknown)."""
    import time

    try:
        fresh = os.path.getmtime(log) >= since - 1.0
    except OSError:
        fresh = False
    line = worker._last_line(log) if fresh else ""
    if "did not finish within" not in line:
        return None
    return {"key": task.key, "number": task.number, "line": task.line, "command": task.command,
            "argv": task.argv, "status": "failed", "exit": EXIT_TIMEOUT, "seconds": round(time.time() - since, 3),
            "log": log, "message": line, "files": journal.record_files(task.reads, task.writes, ok=False)}


def log_path(log_dir: Path, task) -> str:
    return str(log_dir / f"{task.number:04d}-{task.command}.log")


#: the most tasks one message to a local worker holds
MAX_CHUNK = 16


def chunks(ready: list[int], jobs: int, chunked: bool = True) -> list[list[int]]:
    """``ready`` (task numbers, in order) in chunks that shrink as they run out (guided
    scheduling: a quarter of what is left per worker, at most :data:`MAX_CHUNK`), so the
    last messages hold one task each and no worker is left with a long tail."""
    if not chunked:
        return [[n] for n in ready]
    out, i = [], 0
    while i < len(ready):
        k = max(1, min(MAX_CHUNK, -(-(len(ready) - i) // (4 * max(1, jobs)))))
        out.append(ready[i:i + k])
        i += k
    return out


def _salvage(chunk: list, log_dir: Path, journal_path: Path, offset: int, submitted: dict) -> list:
    """A chunk whose worker died: the records its tasks got before (the worker journaled them:
    read back from byte ``offset`` on), the timed-out open's own record (:func:`_lost`), and
    ``(task, None)`` for a task to run again."""
    journaled = {(r["key"], r.get("number")): r for r in journal.records_since(journal_path, offset)}
    out = []
    for t in chunk:
        rec = journaled.get((t.key, t.number))
        if rec is not None:
            keep = {k: v for k, v in rec.items() if k not in ("format", "version")}
            out.append((t, {**keep, "log": log_path(log_dir, t)}, True))
        else:
            out.append((t, _lost(t, log_path(log_dir, t), submitted[t.number]), False))
    return out


def execute(tasks, engine, base: Path, log_dir: Path, journal_path: Path, *, retry: int = 0,
            done: set[int] = frozenset(), on_result: Callable[[dict], None] = lambda r: None) -> dict[int, dict]:
    """Run ``tasks`` (numbers in ``done`` are skipped as finished); each task's result record."""
    import queue
    import time

    results: dict[int, dict] = {}
    by = {t.number: t for t in tasks}
    finished = set(done)
    failed: set[int] = set()
    attempts: dict[int, int] = {}
    waiting = {t.number for t in tasks} - finished  # not submitted (again) yet
    running: dict = {}
    arrived: queue.SimpleQueue = queue.SimpleQueue()  # futures as they finish (their done callbacks)
    submitted: dict[int, float] = {}
    requeued: dict[int, int] = {}
    offset = journal.size(journal_path)  # what the workers journal in this batch starts here
    in_worker = str(journal_path) if engine.chunked else None

    def block(number: int) -> None:
        t = by[number]
        culprit = min(n for n in t.after if n in failed)
        rec = {"key": t.key, "number": t.number, "line": t.line, "command": t.command, "argv": t.argv,
               "status": "blocked", "exit": None, "seconds": 0.0, "log": "",
               "message": f"not run: {by[culprit].label} failed"}
        results[number] = rec
        failed.add(number)
        waiting.discard(number)
        on_result(rec)

    def again(n: int) -> None:  # lost with its worker, not its own attempt: run it again
        requeued[n] = requeued.get(n, 0) + 1
        attempts[n] -= 1
        waiting.add(n)

    with journal.Writer(journal_path) as book:
        while waiting or running:
            progressed, ready = True, []
            while progressed:  # block what waits for a failure, gather what is ready
                progressed = False
                for n in sorted(waiting):
                    t = by[n]
                    if t.after & failed:
                        block(n)
                        progressed = True
                    elif t.after <= finished:
                        ready.append(n)
                        waiting.discard(n)
            for chunk in chunks(sorted(ready), engine.jobs, engine.chunked):
                for n in chunk:
                    attempts[n] = attempts.get(n, 0) + 1
                    submitted[n] = time.time()
                fut = engine.submit([by[n].to_json() for n in chunk], str(base),
                                    [log_path(log_dir, by[n]) for n in chunk], [attempts[n] for n in chunk],
                                    retry, in_worker)
                running[fut] = [by[n] for n in chunk]
                fut.add_done_callback(arrived.put)
            if not running:
                break
            fut = arrived.get()
            chunk = running.pop(fut)
            why = ""
            try:
                outcome = [(by[rec["number"]], rec, journaled) for rec, journaled in fut.result()]
            except Exception as exc:  # the worker died: a task's open timed out, or a neighbour's did
                outcome = _salvage(chunk, log_dir, journal_path, offset, submitted)
                why = f"the worker running it failed: {type(exc).__name__}: {exc}"[:500]
            got = {t.number for t, _, _ in outcome}
            for t in chunk:
                if t.number not in got:  # the chunk stopped early (its worker was told to stop)
                    again(t.number)
            for t, rec, journaled in outcome:
                n = t.number
                if rec is None:
                    if requeued.get(n, 0) < REQUEUES:
                        again(n)
                        continue
                    rec = {"key": t.key, "number": n, "line": t.line, "command": t.command, "argv": t.argv,
                           "status": "failed", "exit": None, "seconds": 0.0, "log": log_path(log_dir, t),
                           "message": why, "files": journal.record_files(t.reads, t.writes, ok=False)}
                rec["attempts"] = attempts[n]
                if journaled:
                    book.written_elsewhere()
                else:
                    if rec["status"] != "ok" and attempts[n] <= retry:
                        waiting.add(n)  # submitted again on the next pass
                        continue
                    book.append({k: v for k, v in rec.items() if k != "log"})
                results[n] = rec
                (finished if rec["status"] == "ok" else failed).add(n)
                on_result(rec)
    return results
