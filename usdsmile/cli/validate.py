"""``usdsmile validate PATH... [--json] [--junit FILE] [--strict] [--rules NAMES] [--list-rules]``.

Exit codes (an interface, see docs/validate.md): 0 every asset passed; 1 any
error finding (or any warning with ``--strict``), including unreadable files
and PATHs that name no USD file; 2 usage error (bad flags, unknown rule name,
no PATH). Reports go to stdout, diagnostics to stderr.
"""

from __future__ import annotations

import sys

from usdsmile.core.errors import EXIT_FAILURE, EXIT_OK, UsageError


def register(sub, help_text: str) -> None:
    p = sub.add_parser(
        "validate", help=help_text,
        description=help_text + ". PATH may be a file, a folder (searched recursively for .usd, .usda, "
        ".usdc, .usdz) or a glob. Exit 0: every asset passes; 1: any error (or warning with --strict); "
        "2: usage error. See docs/validate.md for the report formats.")
    p.add_argument("paths", nargs="*", metavar="PATH", help="assets, folders or globs to check")
    p.add_argument("--json", action="store_true", help="print the versioned JSON report instead of text")
    p.add_argument("--junit", metavar="FILE", help="also write a JUnit XML report to FILE ('-': stdout)")
    p.add_argument("--strict", action="store_true", help="warnings fail too (exit 1)")
    p.add_argument("--rules", action="append", metavar="NAMES",
                   help="comma-separated rule names or categories to run (file, schema, geometry, smile, "
                        "stage); prefix a name with '-' to skip it, e.g. --rules=-mirror-symmetry. "
                        "'readable' always runs")
    p.add_argument("--list-rules", action="store_true", help="list the rules (name, severity, category, "
                                                              "description) and exit")
    p.add_argument("-q", "--quiet", action="store_true", help="text report: print the summary line only")
    p.add_argument("-j", "--jobs", type=int, default=0, metavar="N",
                   help="worker processes (default 0: one per CPU from 200 assets on; 1: no workers)")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile.validate import report
    from usdsmile.validate import runner as validation

    try:
        rules = validation.select_rules(args.rules)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.list_rules:
        sys.stdout.write(report.rules_json(rules) if args.json else report.rules_text(rules))
        return EXIT_OK
    if not args.paths:
        raise UsageError("give at least one PATH (or --list-rules)")
    if args.json and args.junit == "-":
        raise UsageError("--json and --junit - both print to stdout: write the JUnit report to a file")
    if args.junit and args.junit != "-":
        from usdsmile.core.atomic import check_writable
        from usdsmile.usd.usdio import USD_SUFFIXES

        if args.junit.lower().endswith(USD_SUFFIXES):
            raise UsageError("--junit names a USD file; the JUnit report is XML (e.g. report.xml)",
                             file=args.junit)
        from usdsmile.core.errors import OutputError

        try:
            check_writable(args.junit, what="--junit file")
        except OutputError as exc:  # a flag's value, checked before any work: a usage error
            raise UsageError(exc.message, file=exc.file) from None
    if args.jobs < 0:
        raise UsageError("--jobs must be >= 0")
    result = validation.validate_paths(args.paths, rules, strict=args.strict, jobs=args.jobs)
    if getattr(args, "debug", False) and validation.quiet_usd.captured:
        sys.stderr.write(validation.quiet_usd.captured)
    if args.junit:
        xml = report.to_junit(result)
        if args.junit == "-":
            sys.stdout.write(xml)
        else:
            from usdsmile.core.atomic import write_text

            from usdsmile.usd.edit import check_not_input

            check_not_input(args.junit, [a.file for a in result.assets], what="--junit file")
            write_text(args.junit, xml)
    if args.json:
        sys.stdout.write(report.to_json(result))
    elif args.junit != "-":
        sys.stdout.write(report.summary_line(result) + "\n" if args.quiet else report.to_text(result))
    return EXIT_OK if result.ok else EXIT_FAILURE
