"""What each task reads and writes, and the order that follows from it.

Every task is parsed by the ``usdsmile`` command's own parser, so a batch accepts exactly
the flags the command does and refuses a mistyped one the same way (naming its line).
Its inputs and outputs come from the parsed arguments (:data:`READS`, :func:`outputs`).
A task that reads a file another task writes runs after it; two tasks that write the same
file run in the order the JOBS file gives; a cycle is an error naming its lines. An input
that neither exists nor is written by a task is refused before anything runs.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import os
from dataclasses import dataclass, field
from pathlib import Path

from usdsmile.batch import jobs as jobsfile
from usdsmile.batch.jobs import Entry
from usdsmile.core.errors import InputError

#: the commands a batch runs, with the parsed arguments that name files they read
READS: dict[str, tuple[str, ...]] = {
    "validate": ("paths",),
    "transfer": ("src", "dst"),
    "bake": ("face", "calibration"),
    "measure": ("neutral", "smiling", "into"),
    "author": ("face", "keypoints"),
    "upgrade": ("face",),
    "inspect": ("face", "compare"),
    "export": ("face",),
    "solve": ("face",),
}


@dataclass
class Task:
    number: int
    line: int
    argv: list[str]
    command: str
    reads: list[str]
    writes: list[str]
    after: set[int] = field(default_factory=set)
    label: str = ""
    key: str = ""

    def to_json(self) -> dict:
        return {"number": self.number, "line": self.line, "argv": self.argv, "command": self.command,
                "reads": self.reads, "writes": self.writes, "after": sorted(self.after), "key": self.key}


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def _with_defaults(argv: list[str], sub: argparse.ArgumentParser, defaults) -> list[str]:
    given = {a.split("=", 1)[0] for a in argv if a.startswith("-")}
    out = list(argv)
    for flag, value in defaults:
        action = sub._option_string_actions.get(flag)
        if action is None or given & set(action.option_strings):
            continue
        out += [flag] if value is None else [flag, value]
    return out


def _parse(parser, argv: list[str], entry: Entry, jobs: str) -> argparse.Namespace:
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            return parser.parse_args(argv)
    except SystemExit:
        lines = [ln for ln in err.getvalue().strip().splitlines() if ln.strip()]
        why = lines[-1].split(": error: ", 1)[-1] if lines else "not a usdsmile command line"
        raise InputError(f"{entry.label}: {argv[0]}: {why}", file=jobs) from None


def _abs(base: Path, value: str) -> str:
    return os.path.normpath(value if os.path.isabs(value) else os.path.join(base, value))


def outputs(command: str, ns: argparse.Namespace) -> list[str]:
    """The files a parsed task writes (as given, before resolving)."""
    out = getattr(ns, "output", None)
    if command == "validate":
        junit = getattr(ns, "junit", None)
        return [junit] if junit and junit != "-" else []
    if command == "transfer":
        return [out or ns.dst]
    if command == "measure":
        return [out or ns.into]
    if command in ("author", "upgrade"):
        review = getattr(ns, "review", None)
        return [out or ns.face] + ([review] if review else [])
    if command == "bake":
        from usdsmile.bake import default_output, keypoint_outputs

        if ns.as_ == "keypoints":
            return [str(p) for p in keypoint_outputs(out, Path(ns.face))]
        if ns.as_ == "trajectory":
            from usdsmile.bake_trajectory import outputs as trajectory_outputs

            return [str(p) for p in trajectory_outputs(out, Path(ns.face), ns.calibration is not None).values()]
        return [str(out or default_output(Path(ns.face)))]
    if command == "solve":
        from usdsmile.core.catalogue import resolve
        from usdsmile.core.errors import SmileNameError
        from usdsmile.solve import outputs as solve_outputs

        try:
            smile = resolve(ns.smile)
        except SmileNameError:  # a studio's own type: the command says what it is
            smile = ns.smile
        return [str(p) for p in solve_outputs(out, Path(ns.face), smile)]
    if command == "inspect":
        return [p for p in (out, getattr(ns, "html", None)) if p]
    if command == "export":
        return [out] if out else []
    return []


def _reads(command: str, ns: argparse.Namespace) -> list[str]:
    found = []
    for name in READS[command]:
        value = getattr(ns, name, None)
        found += [v for v in (value if isinstance(value, list) else [value]) if v]
    return found


def plan(entries: list[Entry], defaults, base: Path, jobs: str) -> list[Task]:
    """Parse, resolve and order the tasks; refuse a bad one before anything runs."""
    from usdsmile.cli import build_parser

    parser = build_parser()
    subs = _subparsers(parser)
    plain = {id(e): _parsed([e], parser, subs, defaults, base, jobs)[0]
             for e in entries if not jobsfile.has_glob(e)}
    planned = {p for t in plain.values() for p in t.writes}
    # a glob matches the files on disk, what every task without a glob writes, and what the
    # tasks of the globs above it write (never its own outputs: a glob cannot feed itself);
    # each entry is parsed once, the tasks numbered in file order after
    tasks: list[Task] = []
    for e in entries:
        if id(e) in plain:
            tasks.append(plain[id(e)])
            continue
        matched = _parsed(jobsfile.expand([e], base, jobs, planned), parser, subs, defaults, base, jobs)
        planned |= {p for t in matched for p in t.writes}
        tasks.extend(matched)
    for number, t in enumerate(tasks, start=1):
        t.number = number
    _order(tasks, jobs)
    return tasks


def _parsed(entries, parser, subs, defaults, base: Path, jobs: str) -> list[Task]:
    tasks: list[Task] = []
    for e in entries:
        command = e.argv[0]
        if command not in READS:
            near = ", ".join(READS)
            raise InputError(f"{e.label}: unknown command {command!r} (a batch runs {near})", file=jobs)
        argv = _with_defaults(e.argv, subs[command], defaults)
        ns = _parse(parser, argv, e, jobs)
        if getattr(ns, "dry_run", False):
            raise InputError(f"{e.label}: --dry-run has no place in a batch (it writes nothing to resume)",
                             file=jobs)
        key = hashlib.sha256("\0".join([str(base), *argv]).encode()).hexdigest()[:16]
        tasks.append(Task(e.number, e.line, argv, command, [_abs(base, p) for p in _reads(command, ns)],
                          [_abs(base, p) for p in outputs(command, ns)], label=e.label, key=key))
    return tasks


def _order(tasks: list[Task], jobs: str) -> None:
    writers: dict[str, list[Task]] = {}
    for t in tasks:
        for p in t.writes:
            writers.setdefault(p, []).append(t)
    for t in tasks:
        for p in t.reads:
            ws = [w for w in writers.get(p, []) if w is not t]
            if not ws and not os.path.exists(p):
                raise InputError(f"{t.label}: {t.command}: {os.path.relpath(p)} does not exist "
                                 "and no task writes it", file=jobs)
            t.after |= {w.number for w in ws}
        for p in t.writes:
            t.after |= {w.number for w in writers[p] if w.number < t.number}
    cycle = find_cycle(tasks)
    if cycle:
        by = {t.number: t for t in tasks}
        path = " -> ".join(by[n].label for n in cycle)
        raise InputError(f"tasks wait for each other in a cycle: {path}", file=jobs)


def find_cycle(tasks: list[Task]) -> list[int]:
    """A cycle of task numbers (first repeated at the end), or [] when the order exists."""
    after = {t.number: sorted(t.after) for t in tasks}
    state: dict[int, int] = {}  # 1: on the path, 2: done
    for start in after:
        if state.get(start):
            continue
        stack = [(start, iter(after[start]))]
        path = [start]
        state[start] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                state[node] = 2
                stack.pop()
                path.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            elif not state.get(nxt):
                state[nxt] = 1
                stack.append((nxt, iter(after[nxt])))
                path.append(nxt)
    return []


def levels(tasks: list[Task]) -> dict[int, int]:
    """Each task's depth in the order (0: waits for nothing): what a farm's steps follow."""
    by = {t.number: t for t in tasks}
    waiting = {t.number: len(t.after) for t in tasks}
    blocks: dict[int, list[int]] = {}
    for t in tasks:
        for n in t.after:
            blocks.setdefault(n, []).append(t.number)
    depth = {n: 0 for n, w in waiting.items() if w == 0}
    ready = sorted(depth)
    while ready:
        n = ready.pop()
        for m in blocks.get(n, []):
            waiting[m] -= 1
            if waiting[m] == 0:
                depth[m] = 1 + max(depth[k] for k in by[m].after)
                ready.append(m)
    return depth
