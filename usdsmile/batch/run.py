"""``run_batch``: read a JOBS file, plan it, skip what the journal says is done, run the rest.

    from usdsmile.batch import run_batch
    outcome = run_batch("jobs.yaml", workers=2)         # local pool of 2 workers
    outcome = run_batch("jobs.yaml", dask="local")    # a Dask cluster
    outcome.ok, outcome.records
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from usdsmile.batch import engines, jobs as jobsfile, journal, plan as planner, report
from usdsmile.core.errors import UsageError


@dataclass
class Outcome:
    jobs: str
    engine: str
    records: list[dict] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return report.succeeded(self.records)

    def text(self) -> str:
        return report.to_text(self.jobs, self.records, self.engine, self.seconds)

    def json_body(self) -> dict:
        return report.to_json_body(self.jobs, self.records, self.engine, self.seconds)

    def junit(self) -> str:
        return report.to_junit(self.jobs, self.records)


def default_jobs() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def load(jobs: str, fmt: str | None = None):
    """The planned tasks of ``jobs`` and the folder they run in (everything checked up front)."""
    entries, defaults, base = jobsfile.read(jobs, fmt)
    return planner.plan(entries, defaults, base, jobs), base


def paths_for(jobs: str, journal_path=None, log_dir=None) -> tuple[Path, Path]:
    jpath = Path(journal_path) if journal_path else journal.default_path(jobs)
    logs = Path(log_dir) if log_dir else Path(str(jpath).removesuffix(".journal") + ".logs")
    return jpath.resolve(), logs.resolve()


def done_record(rec: dict, task) -> dict:
    return {**rec, "number": task.number, "line": task.line, "status": "done", "seconds": 0.0,
            "message": "", "log": ""}


def make_folders(tasks) -> None:
    """Create the folders the tasks write into (``-o out/{stem}.usda`` with no ``out/`` yet)."""
    from usdsmile.core.errors import OutputError

    for folder in sorted({os.path.dirname(p) for t in tasks for p in t.writes}):
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot make the output folder ({exc.strerror or exc})", file=folder) from None


def _sweep(tasks) -> None:
    """Remove what writers killed with an earlier batch left beside these outputs (a SIGKILLed
    batch's workers die mid-write; their temporaries are stale once they are gone)."""
    from usdsmile.core.atomic import remove_stale_temporaries

    for path in sorted({p for t in tasks for p in t.writes}):
        if os.path.isdir(os.path.dirname(path)):
            remove_stale_temporaries(path)


def run_batch(jobs: str, *, workers: int | None = None, retry: int = 0, fmt: str | None = None,
              journal_path=None, log_dir=None, dask: str | None = None, force: bool = False,
              on_start=lambda todo: None, on_result=lambda r: None) -> Outcome:
    """Run every task of ``jobs`` (a JOBS file, or ``-``) not already done, on ``workers``
    processes (default: this machine's CPUs) or a Dask cluster; the outcome in task order."""
    n = default_jobs() if not workers else int(workers)
    if n < 1 or retry < 0:
        raise UsageError("-j and --retry must be >= 0, --chunk-size >= 1")
    start = time.perf_counter()
    # the local workers start first: their interpreter start and imports overlap the planning
    engine = None if dask else engines.LocalEngine(n, start=True)
    interrupted = True
    try:
        tasks, base = load(jobs, fmt)
        jpath, logs = paths_for(jobs, journal_path, log_dir)
        previous = {} if force else journal.load(jpath)
        done = {t.number: done_record(previous[t.key], t) for t in tasks
                if journal.is_done(previous.get(t.key), t)}
        todo = [t for t in tasks if t.number not in done]
        make_folders(todo)
        on_start(len(todo))
        results: dict[int, dict] = dict(done)
        if todo:
            engine = engine or engines.DaskEngine(dask, n)
            results.update(engines.execute(tasks, engine, base, logs, jpath, retry=retry, done=set(done),
                                           on_result=on_result))
        interrupted = not todo  # nothing ran: stop the workers that were starting, do not wait for them
    finally:
        if engine is not None:
            engine.close(interrupted)
    _sweep(tasks)
    engine_name = f"dask {dask}" if dask else f"local, {n} worker{'s' if n != 1 else ''}"
    records = [results[t.number] for t in tasks if t.number in results]
    return Outcome(jobs, engine_name, records, time.perf_counter() - start)
