"""``usdsmile batch JOBS [-j N] [--retry N] [--json] [--junit FILE] [--dask ADDR | --openjd OUTDIR]``."""

from __future__ import annotations

import argparse
import sys

from usdsmile.core.errors import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_OK, EXIT_TERMINATED, UsageError


def register(sub, help_text: str) -> None:
    from . import add_json_flag

    p = sub.add_parser("batch", help=help_text, description=help_text + ". JOBS is a YAML, JSON or CSV file "
                       "of usdsmile command lines ('-': standard input); see docs/batch.md.")
    p.add_argument("jobs", nargs="?", metavar="JOBS", help="the jobs file (.yaml/.json/.csv), or - for stdin")
    p.add_argument("-j", "--jobs", dest="workers", type=int, default=0, metavar="N",
                   help="worker processes (default: this machine's CPUs)")
    p.add_argument("--retry", type=int, default=0, metavar="N", help="run a failed task up to N more times")
    p.add_argument("--format", choices=["yaml", "json", "csv"], help="JOBS's format (default: from its name "
                   "or content)")
    p.add_argument("--journal", metavar="FILE", help="the journal of finished tasks (default JOBS.journal)")
    p.add_argument("--log-dir", metavar="DIR", help="one log per task (default JOBS.logs/)")
    p.add_argument("--force", action="store_true", help="run every task, even those the journal says are done")
    p.add_argument("--check", action="store_true", help="read and order the tasks, print the plan, run nothing")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--dask", metavar="ADDRESS", help="run on a Dask cluster: tcp://HOST:PORT, or 'local'")
    where.add_argument("--openjd", metavar="OUTDIR", help="write an Open Job Description job bundle to OUTDIR "
                       "instead of running")
    p.add_argument("--chunk-size", type=int, default=10, metavar="N", help="tasks per farm task (--openjd)")
    p.add_argument("--junit", metavar="FILE", help="also write a JUnit XML report")
    p.add_argument("-q", "--quiet", action="store_true", help="no line per finished task, only the summary")
    add_json_flag(p, "batch")
    p.add_argument("--run-chunk", metavar="PLAN", help=argparse.SUPPRESS)
    p.add_argument("--step", help=argparse.SUPPRESS)
    p.add_argument("--chunk", type=int, help=argparse.SUPPRESS)
    p.add_argument("--report-plan", metavar="PLAN", help=argparse.SUPPRESS)
    p.set_defaults(func=run)


def _finish(args, outcome) -> int:
    from . import print_json

    if args.junit:
        from usdsmile.core.atomic import write_text

        write_text(args.junit, outcome.junit())
    if args.json:
        print_json("batch", outcome.json_body())
    else:
        sys.stdout.write(outcome.text())
    return EXIT_OK if outcome.ok else EXIT_FAILURE


def run(args) -> int:
    from usdsmile.batch import openjd, run as batchrun

    if args.run_chunk:
        if args.step is None or args.chunk is None:
            raise UsageError("--run-chunk needs --step and --chunk")
        return openjd.run_chunk(args.run_chunk, args.step, args.chunk)
    if args.report_plan:
        doc = openjd.read_plan(args.report_plan)
        return _finish(args, batchrun.Outcome(doc["jobs"], "openjd", openjd.records_from_journal(doc)))
    if not args.jobs:
        raise UsageError("give JOBS (a .yaml, .json or .csv file of tasks, or - for stdin)")
    if args.workers < 0 or args.retry < 0 or args.chunk_size < 1:
        raise UsageError("-j and --retry must be >= 0, --chunk-size >= 1")
    if args.openjd and args.retry:
        raise UsageError("--retry goes with a batch run here or on Dask; a farm retries its own tasks "
                         "(a resubmitted OpenJD job skips what its journal says is done)")
    if args.check or args.openjd:
        tasks, base = batchrun.load(args.jobs, args.format)
        if args.openjd:
            jpath, logs = batchrun.paths_for(args.jobs, args.journal, args.log_dir)
            path = openjd.write_bundle(args.jobs, args.openjd, tasks, base, jpath, logs, chunk_size=args.chunk_size)
            print(f"wrote {path}: {len(tasks)} tasks; run it with: openjd run {path} --step summary "
                  "--run-dependencies")
            return EXIT_OK
        for t in tasks:
            after = f" (after {', '.join(f'#{n}' for n in sorted(t.after))})" if t.after else ""
            print(f"#{t.number} {t.label}: {' '.join(t.argv)}{after}")
        return EXIT_OK
    from usdsmile.core import progress

    state: dict = {"bar": None, "n": 0}

    def on_start(todo: int) -> None:
        state["bar"] = progress.bar(todo, "batch")

    def on_result(rec: dict) -> None:
        state["n"] += 1
        bar = state["bar"]
        if bar is not None and bar.on:
            bar.advance()
        elif not args.quiet and not args.json:
            print(f"batch: {state['n']}: {rec['status']} line {rec['line']}: {' '.join(rec['argv'])}"
                  f" ({rec.get('seconds') or 0:.1f} s)", file=sys.stderr, flush=True)

    try:
        outcome = batchrun.run_batch(args.jobs, workers=args.workers, retry=args.retry, fmt=args.format,
                                     journal_path=args.journal, log_dir=args.log_dir, dask=args.dask,
                                     force=args.force, on_start=on_start, on_result=on_result)
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: the finished tasks stay finished
        from . import Terminated

        how = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
        print(f"usdsmile batch: {how}; the {state['n']} tasks that finished are in the journal (a rerun "
              "goes on from there), the running ones were stopped", file=sys.stderr)
        return EXIT_TERMINATED if isinstance(exc, Terminated) else EXIT_INTERRUPTED
    finally:
        if state["bar"] is not None:
            state["bar"].close()
    return _finish(args, outcome)
