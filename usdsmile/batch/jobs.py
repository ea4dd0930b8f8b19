"""Reading a JOBS file: YAML, JSON or CSV (or ``-``, standard input) into numbered task lines.

YAML / JSON::

    defaults:               # flags added to every task whose command has them and lacks them
      smile: knowing
      no-progress: true     # true: a bare flag
    tasks:
      - validate assets/chars/*/face.usda          # one string: split like a shell line
      - [transfer, hero.usda, villain.usda, --smile, warm, -o, out/villain_warm.usda]
      - transfer hero.usda assets/chars/*/face.usda -o out/{stem}_knowing.usda

CSV: one task a row, either one cell holding the whole line or one cell an argument; a
first row starting ``command`` is a header; ``#`` rows are comments.

A task may hold one glob (``*``, ``?``, ``[``) among its paths: it becomes one task per
match, in sorted order, and ``{stem}``, ``{name}`` and ``{parent}`` in its other
arguments are that match's. Relative paths are relative to the JOBS file's folder. Pure:
no USD here; what the arguments mean is :mod:`usdsmile.batch.plan`'s.
"""

from __future__ import annotations

import csv
import fnmatch
import glob
import io
import os
import shlex
from dataclasses import dataclass
from pathlib import Path

from usdsmile.core.errors import InputError, UsageError

GLOB_CHARS = "*?["
MAX_JOBS_BYTES = 64 * 1024 ** 2
FORMATS = ("yaml", "json", "csv")


@dataclass
class Entry:
    """One line of the JOBS file, before globbing: ``argv`` without the program name."""

    line: int
    argv: list[str]
    match: str | None = None  # the glob match this task was made from
    number: int = 0  # 1-based position among all tasks, after globbing

    @property
    def label(self) -> str:
        return f"line {self.line}" + (f" ({self.match})" if self.match else "")


def read_text(jobs: str) -> tuple[str, Path]:
    """The JOBS file's text and the folder its relative paths start from."""
    if jobs == "-":
        import sys

        return sys.stdin.read(MAX_JOBS_BYTES + 1)[:MAX_JOBS_BYTES], Path.cwd()
    path = Path(jobs)
    try:
        if path.stat().st_size > MAX_JOBS_BYTES:
            raise InputError(f"is over {MAX_JOBS_BYTES // 1024 ** 2} MiB: not a jobs file", file=jobs)
        return path.read_text(encoding="utf-8"), path.resolve().parent
    except UnicodeDecodeError:
        raise InputError("is not UTF-8 text: not a jobs file", file=jobs) from None
    except OSError as exc:
        raise InputError(f"cannot be read ({exc.strerror or exc})", file=jobs) from None


def sniff(jobs: str, text: str) -> str:
    suffix = Path(jobs).suffix.lower()
    if suffix in (".yaml", ".yml"):
        return "yaml"
    if suffix == ".json":
        return "json"
    if suffix in (".csv", ".txt"):
        return "csv"
    head = text.lstrip()[:1]
    if head in "[{":
        return "json"
    return "yaml" if any(line.split("#")[0].strip().startswith(("tasks:", "defaults:", "- "))
                         for line in text.splitlines()) else "csv"


def _argv(value, line: int, jobs: str) -> list[str]:
    if isinstance(value, str):
        try:
            argv = shlex.split(value, comments=True)
        except ValueError as exc:
            raise InputError(f"line {line}: {exc} in {value[:60]!r}", file=jobs) from None
    elif isinstance(value, list) and all(isinstance(v, (str, int, float)) for v in value):
        argv = [str(v) for v in value]
    else:
        raise InputError(f"line {line}: a task is a command line (text) or a list of its words, "
                         f"not {type(value).__name__}", file=jobs)
    if not argv:
        raise InputError(f"line {line}: empty task", file=jobs)
    return argv


def _structured(text: str, fmt: str, jobs: str) -> tuple[list[Entry], dict]:
    import yaml  # JSON is read by the YAML parser too, for its line numbers

    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        raise InputError(f"{where}not valid {fmt.upper()} ({getattr(exc, 'problem', None) or exc})",
                         file=jobs) from None
    if root is None:
        return [], {}
    data = yaml.safe_load(text)
    if isinstance(data, list):
        data, items = {"tasks": data}, root.value
    elif isinstance(data, dict):
        items = next((v.value for k, v in root.value if k.value == "tasks"), [])
        unknown = sorted(set(data) - {"tasks", "defaults"})
        if unknown:
            raise InputError(f"unknown top-level key {unknown[0]!r} (expected tasks, defaults)", file=jobs)
    else:
        raise InputError("expected a list of tasks or a mapping with 'tasks'", file=jobs)
    tasks = data.get("tasks") or []
    if not isinstance(tasks, list):
        raise InputError("'tasks' must be a list", file=jobs)
    defaults = data.get("defaults") or {}
    if not isinstance(defaults, dict):
        raise InputError("'defaults' must be a mapping of flag names to values", file=jobs)
    entries = [Entry(node.start_mark.line + 1, _argv(value, node.start_mark.line + 1, jobs))
               for node, value in zip(items, tasks)]
    return entries, defaults


def _csv(text: str, jobs: str) -> list[Entry]:
    entries = []
    for number, row in enumerate(csv.reader(io.StringIO(text)), start=1):
        cells = [c.strip() for c in row]
        while cells and not cells[-1]:
            cells.pop()
        if not cells or cells[0].startswith("#"):
            continue
        if number == 1 and cells[0].lower() == "command":
            continue
        argv = _argv(cells[0], number, jobs) if len(cells) == 1 else cells
        entries.append(Entry(number, argv))
    return entries


def _defaults(defaults: dict, jobs: str) -> list[tuple[str, str | None]]:
    out = []
    for key, value in defaults.items():
        flag = "--" + str(key).lstrip("-")
        if value is False or value is None:
            continue
        if isinstance(value, (dict, list)):
            raise InputError(f"defaults: {key!r} must be a single value", file=jobs)
        out.append((flag, None if value is True else str(value)))
    return out


def _glob_fields(argv: list[str]) -> list[int]:
    return [i for i, a in enumerate(argv) if i > 0 and not a.startswith("-") and any(c in a for c in GLOB_CHARS)
            and "{" not in a]


def has_glob(entry: Entry) -> bool:
    return bool(_glob_fields(entry.argv))


def expand(entries: list[Entry], base: Path, jobs: str, planned: set[str] = frozenset()) -> list[Entry]:
    """One entry per glob match (``{stem}``/``{name}``/``{parent}`` filled in), numbered.

    A glob matches existing files and ``planned`` ones (absolute paths other tasks write)."""
    out: list[Entry] = []
    for e in entries:
        fields = _glob_fields(e.argv)
        if len(fields) > 1:
            raise InputError(f"line {e.line}: two globs in one task ({e.argv[fields[0]]}, {e.argv[fields[1]]}); "
                             "give one per task", file=jobs)
        if not fields:
            out.append(e)
            continue
        pattern = e.argv[fields[0]]
        full = pattern if os.path.isabs(pattern) else str(base / pattern)
        matches = sorted(set(glob.glob(full, recursive=True))
                         | {p for p in planned if fnmatch.fnmatchcase(p, os.path.normpath(full))})
        if not matches:
            raise InputError(f"line {e.line}: {pattern!r} matches no file", file=jobs)
        for m in matches:
            shown = os.path.relpath(m, base) if not os.path.isabs(pattern) else m
            p = Path(shown)
            words = {"stem": p.stem, "name": p.name, "parent": str(p.parent)}
            argv = [shown if i == fields[0] else _fill(a, words, e.line, jobs) for i, a in enumerate(e.argv)]
            out.append(Entry(e.line, argv, match=shown))
    for number, e in enumerate(out, start=1):
        e.number = number
    return out


def _fill(arg: str, words: dict, line: int, jobs: str) -> str:
    if "{" not in arg:
        return arg
    try:
        return arg.format(**words)
    except (KeyError, IndexError, ValueError) as exc:
        raise InputError(f"line {line}: {arg!r}: only {{stem}}, {{name}} and {{parent}} may be filled in "
                         f"({exc})", file=jobs) from None


def read(jobs: str, fmt: str | None = None) -> tuple[list[Entry], list[tuple[str, str | None]], Path]:
    """The JOBS file's entries (globs not yet expanded: :func:`expand`), its defaults as
    (flag, value) and its folder."""
    if fmt is not None and fmt not in FORMATS:
        raise UsageError(f"--format {fmt!r}: expected one of {', '.join(FORMATS)}")
    text, base = read_text(jobs)
    fmt = fmt or sniff(jobs, text)
    if fmt == "csv":
        entries, defaults = _csv(text, jobs), {}
    else:
        entries, defaults = _structured(text, fmt, jobs)
    if not entries:
        raise InputError("holds no task", file=jobs)
    return entries, _defaults(defaults, jobs), base
