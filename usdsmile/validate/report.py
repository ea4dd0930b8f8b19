"""Render a validation :class:`~usdsmile.validate.runner.Result` as text, JSON or JUnit XML.

The three formats carry the same findings (a test checks it) and are an
interface that CI gates parse: they are documented in docs/validate.md and
versioned (``JSON_FORMAT``, ``JSON_VERSION``). Additions keep the version;
a removal or a change of meaning bumps it.

Text, one line per finding, then a summary line::

    error [binding-drift] face.usda:</Face/SmileRig/LI>.neutralPosition: LI has drifted ... (fix: ...)
    usdsmile validate: FAILED: 3 assets, 1 failed; 1 error, 0 warnings

Nothing here imports ``pxr``.
"""

from __future__ import annotations

import json
from xml.sax.saxutils import escape, quoteattr

from usdsmile import __version__
from usdsmile.validate.findings import AssetResult, Finding, Result

JSON_FORMAT = "usdsmile.validate"
JSON_VERSION = 1


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def summary_line(result: Result) -> str:
    """``usdsmile validate: PASSED|FAILED: N assets, F failed; E errors, W warnings[ (strict)]``."""
    verdict = "PASSED" if result.ok else "FAILED"
    text = (f"usdsmile validate: {verdict}: {_plural(len(result.assets), 'asset')}, {result.failed} failed; "
            f"{_plural(result.errors, 'error')}, {_plural(result.warnings, 'warning')}")
    return text + (" (strict: warnings fail)" if result.strict else "")


def to_text(result: Result) -> str:
    lines = [f.text() for a in result.assets for f in a.findings]
    lines.append(summary_line(result))
    return "\n".join(lines) + "\n"


def _status(asset: AssetResult, strict: bool) -> str:
    if not asset.passed(strict):
        return "fail"
    return "warn" if asset.warnings else "pass"


def to_json_doc(result: Result) -> dict:
    """The versioned JSON document (see docs/validate.md, "JSON report")."""
    return {
        "format": JSON_FORMAT,
        "version": JSON_VERSION,
        "tool": f"usdsmile {__version__}",
        "strict": result.strict,
        "rules": list(result.rules),
        "summary": {
            "assets": len(result.assets),
            "passed": len(result.assets) - result.failed,
            "failed": result.failed,
            "errors": result.errors,
            "warnings": result.warnings,
            "ok": result.ok,
            "exit_code": result.exit_code,
        },
        "assets": [
            {"file": a.file, "status": _status(a, result.strict), "readable": a.readable,
             "errors": a.errors, "warnings": a.warnings,
             "findings": [f.to_json() for f in a.findings]}
            for a in result.assets
        ],
    }


def to_json(result: Result) -> str:
    return json.dumps(to_json_doc(result), indent=2, ensure_ascii=False) + "\n"


def rules_json(rules) -> str:
    return json.dumps({"format": "usdsmile.rules", "version": JSON_VERSION,
                       "rules": [r.info() for r in rules]}, indent=2) + "\n"


def rules_text(rules) -> str:
    width = max(len(r.name) for r in rules)
    return "".join(f"{r.name:<{width}}  {r.severity:<7}  {r.category:<8}  {r.description}\n" for r in rules)


def to_junit(result: Result) -> str:
    """JUnit XML: one <testsuite> per asset, one <testcase> per rule that ran on it.

    A rule with error findings (or warnings under --strict) is a <failure>; a
    rule that could not run because the file is unreadable is <skipped>;
    warnings that do not fail are listed in the testcase's <system-out>.
    """
    strict = result.strict
    suites = []
    total = failures = skipped = 0
    for a in result.assets:
        by_rule: dict[str, list[Finding]] = {}
        for f in a.findings:
            by_rule.setdefault(f.rule, []).append(f)
        cases = []
        s_fail = s_skip = 0
        for rule in a.rules:
            found = by_rule.get(rule, [])
            failing = [f for f in found if f.severity == "error" or strict]
            notes = [f for f in found if f not in failing]
            attrs = f'classname={quoteattr(a.file)} name={quoteattr(rule)}'
            body = []
            if failing:
                s_fail += 1
                message = failing[0].message if len(failing) == 1 else f"{len(failing)} findings"
                text = "\n".join(f.text() for f in failing)
                body.append(f"<failure message={quoteattr(message)} type={quoteattr(failing[0].severity)}>"
                            f"{escape(text)}</failure>")
            elif not a.readable and rule != "readable":
                s_skip += 1
                body.append('<skipped message="the file could not be read"/>')
            if notes:
                body.append(f"<system-out>{escape(chr(10).join(f.text() for f in notes))}</system-out>")
            cases.append(f"    <testcase {attrs}>{''.join(body)}</testcase>" if body else
                         f"    <testcase {attrs}/>")
        total += len(a.rules)
        failures += s_fail
        skipped += s_skip
        suites.append(f'  <testsuite name={quoteattr(a.file)} tests="{len(a.rules)}" failures="{s_fail}" '
                      f'errors="0" skipped="{s_skip}">\n' + "\n".join(cases) + "\n  </testsuite>")
    head = ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<testsuites name="usdsmile validate" tests="{total}" failures="{failures}" errors="0" '
            f'skipped="{skipped}">\n')
    return head + "\n".join(suites) + ("\n" if suites else "") + "</testsuites>\n"


__all__ = ["JSON_FORMAT", "JSON_VERSION", "to_text", "to_json", "to_json_doc", "to_junit", "summary_line",
           "rules_text", "rules_json"]
