"""The ``usdsmile`` command: a thin argparse front over the library.

Each command lives in its own module here with ``register(subparsers)``, which
adds its parser and sets ``func`` to a ``run(args) -> int``. Command modules
import nothing heavy at module level (``usdsmile inspect --help`` must not load
VTK); the work happens in library functions a pipeline script can import.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from usdsmile import __version__
from usdsmile.core.errors import (
    EXIT_FAILURE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    EXIT_USAGE,
    UsdSmileError,
)

#: (module, one-line help) in the order ``usdsmile --help`` lists them.
COMMANDS: tuple[tuple[str, str], ...] = (
    ("catalogue", "list the 32 smile types of Li et al.'s Table 1, or resolve a name"),
    ("author", "put a smile rig (key points, face frame) on a face asset"),
    ("measure", "measure a smile parameter set from a neutral and a smiling pose"),
    ("transfer", "put one face's smile on another: key points and the whole mesh"),
    ("validate", "check face assets for CI: schema, geometry, parameter sets, stage"),
    ("bake", "animate a smile: UsdSkel blend shapes, point samples or key-point tracks"),
    ("solve", "a smile as weights of the rig's own ARKit blend shapes (JSON, SkelAnimation, Live Link CSV)"),
    ("inspect", "draw a face, its key points and its smiles (pyvista, OpenImageIO)"),
    ("batch", "run many usdsmile tasks from one jobs file: a local pool, a Dask cluster or a farm (OpenJD)"),
    ("export", "write a face's smiles as glTF 2.0 morph targets (.glb), outside USD"),
    ("upgrade", "migrate a face asset to the current usdSmile schema versions, losing nothing"),
    ("schema_path", "print what to put on PXR_PLUGINPATH_NAME: the schema and its validators"),
)


#: version of every command's ``--json`` document, ``{"format": "usdsmile.<command>", "version": N,
#: "tool": "usdsmile X.Y", ...}`` (validate's report has the same three keys: docs/validate.md).
#: Additions keep the version; a removal or a change of meaning bumps it.
JSON_VERSION = 1


def json_document(command: str, body: dict) -> dict:
    """``body`` under the versioned header of ``command``'s ``--json`` output."""
    return {"format": f"usdsmile.{command}", "version": JSON_VERSION, "tool": f"usdsmile {__version__}", **body}


def add_rig_flag(p, flag: str = "--rig", whose: str = "FACE's", more: str = "") -> None:
    """``--rig PATH`` (or ``flag``): which SmileRig, in a stage with several (usdsmile.usd.rigpick)."""
    p.add_argument(flag, metavar="PATH", help=f"{whose} SmileRig, in a stage with several (a shot): the rig "
                   f"or the character's root prim{more}")


def add_json_flag(p, command: str, what: str = "the summary") -> None:
    p.add_argument("--json", action="store_true", help=f"print {what} as JSON (versioned: format usdsmile.{command})")


def add_dry_run_flag(p, what: str = "what would change") -> None:
    p.add_argument("--dry-run", action="store_true", help=f"print {what}, write nothing")


def print_json(command: str, body: dict) -> None:
    import json

    print(json.dumps(json_document(command, body), indent=2, ensure_ascii=False))


def json_or_diff(args, body: dict, diff: list[str]) -> bool:
    """With ``--json``: print ``body`` (versioned) and return True; else print a dry run's ``diff``
    (the text lines follow) and return False."""
    if args.json:
        print_json(args.command, body)
        return True
    if getattr(args, "dry_run", False) and diff:
        print("\n".join(diff))
    return False


def report(args, diff: list[str], summary: dict, line: str) -> None:
    """What an editing command prints: the dry-run ``diff``, then ``line`` (or ``summary`` as JSON).

    ``line`` starts after the verb: "wrote OUT: ..." / "would write OUT: ...".
    """
    if not json_or_diff(args, summary, diff):
        print(("would write " if args.dry_run else "wrote ") + line)


class _Parser(argparse.ArgumentParser):
    """argparse, but a mistyped flag is named even when a required one is then missing
    (``--smlie knowing`` says "unrecognized arguments: --smlie (did you mean --smile?)",
    not "the following arguments are required: --smile")."""

    def parse_known_args(self, args=None, namespace=None):
        self._typed = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def _unknown_flags(self) -> list[str]:
        known = [o for o in self._option_string_actions if o.startswith("--")]
        out = []
        for token in getattr(self, "_typed", ()):
            if token == "--":
                break
            flag = token.split("=", 1)[0]
            if flag.startswith("--") and len(flag) > 2 and not any(k.startswith(flag) for k in known):
                out.append(flag)
        return out

    def error(self, message):
        unknown = self._unknown_flags() if "arguments are required" in message else []
        if unknown:
            import difflib

            near = [difflib.get_close_matches(f, self._option_string_actions, n=1, cutoff=0.6) for f in unknown]
            hints = [f"{f} (did you mean {n[0]}?)" if n else f for f, n in zip(unknown, near)]
            message = "unrecognized arguments: " + " ".join(hints)
        super().error(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="usdsmile",
        description="Numerical, portable, checkable smiles for OpenUSD face assets.",
        epilog="Exit codes: 0 ok, 1 failure (bad input, failed check), 2 usage error. "
               "See docs/errors.md.",
    )
    parser.add_argument("--version", action="version", version=f"usdsmile {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    shown = parser.add_mutually_exclusive_group()
    shown.add_argument("--progress", action="store_true",
                       help="always draw progress bars on stderr (default: only on a terminal; "
                            "USDSMILE_PROGRESS=auto|always|never)")
    shown.add_argument("--no-progress", action="store_true", help="never draw progress bars")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module, help_text in COMMANDS:
        mod = importlib.import_module(f"{__name__}.{module}")
        mod.register(sub, help_text)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM (what CI timeouts and farm schedulers send), raised like Ctrl-C so that every
    ``finally`` runs and no temporary copy of a target stays behind."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _install_sigterm() -> None:
    import signal
    import threading

    if threading.current_thread() is threading.main_thread() and \
            signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _on_sigterm)


_PARSER: list[argparse.ArgumentParser] = []


def _parser() -> argparse.ArgumentParser:
    """The one parser of this process: building it (eleven commands' flags) costs more than
    a small validate, and a batch worker calls :func:`main` once a task."""
    if not _PARSER:
        _PARSER.append(build_parser())
    return _PARSER[0]


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit code (never raises SystemExit)."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help/--version (0) or a usage error (2)
        return int(exc.code or 0) if isinstance(exc.code, int) else EXIT_USAGE
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    _install_sigterm()
    from usdsmile.cli import tuning

    tuning.tune_memory()
    from usdsmile.core import atomic, deadline

    atomic.PUBLISHED.clear()
    if "usdsmile.usd.filenames" in sys.modules:  # names given to an earlier command (a batch worker's)
        sys.modules["usdsmile.usd.filenames"].forget()
    try:
        from usdsmile.core import environment

        environment.check()  # a malformed USDSMILE_* setting is a usage error before any work
        deadline.arm(deadline.seconds_from_env(), f"usdsmile {args.command}")
        from usdsmile.core import progress

        progress.configure("always" if args.progress else "never" if args.no_progress
                           else progress.mode_from_env())
        return int(args.func(args) or EXIT_OK)
    except UsdSmileError as exc:
        if args.debug:
            raise
        print(f"usdsmile {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (Terminated)
        how = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
        done = ", ".join(map(str, atomic.PUBLISHED))
        # the signal may land after the last rename: then say what was written, whole
        what = f"it had already written {done} (complete); nothing else was written" if done \
            else "nothing was written"
        print(f"usdsmile {args.command}: {how}; {what}", file=sys.stderr)
        return EXIT_TERMINATED if isinstance(exc, Terminated) else EXIT_INTERRUPTED
    except BrokenPipeError:  # `usdsmile catalogue | head`: the reader left, nothing is wrong
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except Exception as exc:  # an unexpected fault: one line, still no traceback
        if args.debug:
            raise
        print(f"usdsmile {args.command}: internal error: {type(exc).__name__}: {exc} "
              "(run with --debug for the traceback, and please report it)", file=sys.stderr)
        return EXIT_FAILURE
    finally:
        deadline.disarm()
        from usdsmile.core import progress

        progress.configure("never")  # main() called in-process leaves the library quiet


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())
