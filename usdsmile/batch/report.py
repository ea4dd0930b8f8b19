"""The batch summary: one line a task that did not succeed, as text, versioned JSON or JUnit.

Statuses: ``ok`` (ran and succeeded), ``done`` (finished in an earlier run and nothing it
touched changed: skipped), ``failed`` (its command exited non-zero, or its worker died),
``blocked`` (not run: a task it waits for failed). A batch succeeds when every task is
``ok`` or ``done``.
"""

from __future__ import annotations

from xml.sax.saxutils import escape, quoteattr

STATUSES = ("ok", "done", "failed", "blocked")


def counts(records: list[dict]) -> dict[str, int]:
    return {s: sum(r["status"] == s for r in records) for s in STATUSES}


def succeeded(records: list[dict]) -> bool:
    return all(r["status"] in ("ok", "done") for r in records)


def task_line(r: dict) -> str:
    where = f"line {r['line']}"
    head = f"{r['status'].upper():<7} {where}: {' '.join(r['argv'])}"
    tail = f"\n          {r['message']}" if r.get("message") else ""
    log = f"\n          log: {r['log']}" if r.get("log") and r["status"] == "failed" else ""
    return head + tail + log


def to_text(jobs: str, records: list[dict], engine: str, seconds: float) -> str:
    c = counts(records)
    head = (f"batch {jobs}: {len(records)} tasks: {c['ok']} ran ok, {c['done']} done before (unchanged), "
            f"{c['failed']} failed, {c['blocked']} blocked ({engine}, {seconds:.1f} s)")
    bad = [task_line(r) for r in records if r["status"] in ("failed", "blocked")]
    return "\n".join([head, *bad]) + "\n"


def to_json_body(jobs: str, records: list[dict], engine: str, seconds: float) -> dict:
    keep = ("number", "line", "command", "argv", "status", "exit", "message", "seconds", "attempts", "files")
    return {"jobs": jobs, "engine": engine, "ok": succeeded(records), "counts": counts(records),
            "seconds": round(seconds, 3), "tasks": [{k: r.get(k) for k in keep} for r in records]}


def to_junit(jobs: str, records: list[dict]) -> str:
    c = counts(records)
    cases = []
    for r in records:
        name = f"line {r['line']}: " + " ".join(r["argv"])
        attrs = f"classname={quoteattr(r['command'])} name={quoteattr(name)}"
        attrs += f' time="{float(r.get("seconds") or 0):.3f}"'
        if r["status"] == "failed":
            body = f"<failure message={quoteattr(r.get('message') or 'failed')}>{escape(r.get('log') or '')}</failure>"
        elif r["status"] == "blocked":
            body = f"<skipped message={quoteattr(r.get('message') or 'blocked')}/>"
        elif r["status"] == "done":
            body = "<system-out>done in an earlier run; nothing it touched changed</system-out>"
        else:
            body = ""
        cases.append(f"    <testcase {attrs}>{body}</testcase>" if body else f"    <testcase {attrs}/>")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<testsuites name="usdsmile batch" tests="{len(records)}" failures="{c["failed"]}" errors="0" '
            f'skipped="{c["blocked"]}">\n'
            f'  <testsuite name={quoteattr(jobs)} tests="{len(records)}" failures="{c["failed"]}" errors="0" '
            f'skipped="{c["blocked"]}">\n' + "\n".join(cases) + ("\n" if cases else "")
            + "  </testsuite>\n</testsuites>\n")
