"""A batch as an Open Job Description job bundle, for a render farm (Deadline Cloud, any OpenJD runtime).

``write_bundle`` turns a planned batch into ``OUTDIR/template.yaml`` (an OpenJD
``jobtemplate-2023-09``), ``OUTDIR/parameter_values.yaml`` (the values this machine would
use, in the job-bundle form Deadline Cloud reads) and ``OUTDIR/plan.json`` (the tasks,
already checked and ordered). Tasks are grouped into one step per depth and command
(``d0-transfer``, ``d1-bake``...), each step's tasks into chunks (one OpenJD task each, an
INT parameter ``Chunk``), and a step depends on the steps holding the tasks it waits
for; a last ``summary`` step depends on every other and prints the batch report. A chunk
runs ``usdsmile batch --run-chunk PLAN --step NAME --chunk K``: the same task function
and the same journal as a local batch, so a rerun on the farm skips what is done too.

    openjd run OUTDIR/template.yaml --step summary --run-dependencies -p Python=...
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from usdsmile.batch import journal, plan as planner, report, worker

FORMAT = "usdsmile.batch-plan"
VERSION = 1
SPEC = "jobtemplate-2023-09"


def steps_of(tasks, chunk_size: int) -> dict[str, dict]:
    """Step name -> {"chunks": [[task numbers]], "after": [step names]}, in run order."""
    depth = planner.levels(tasks)
    names: dict[int, str] = {t.number: f"d{depth[t.number]}-{t.command}" for t in tasks}
    order = sorted(set(names.values()), key=lambda s: (int(s.split("-", 1)[0][1:]), s))
    steps: dict[str, dict] = {}
    for name in order:
        members = [t for t in tasks if names[t.number] == name]
        numbers = [t.number for t in members]
        after = sorted({names[n] for t in members for n in t.after} - {name}, key=order.index)
        steps[name] = {"chunks": [numbers[i:i + chunk_size] for i in range(0, len(numbers), chunk_size)],
                       "after": after}
    return steps


def _step(name: str, chunks: int, after: list[str], args: list[str]) -> dict:
    step = {"name": name,
            "script": {"actions": {"onRun": {"command": "{{Param.Python}}",
                                             "args": ["-m", "usdsmile", "--no-progress", "batch", *args]}}}}
    if chunks:
        step["parameterSpace"] = {"taskParameterDefinitions": [
            {"name": "Chunk", "type": "INT", "range": list(range(chunks))}]}
    if after:
        step["dependencies"] = [{"dependsOn": a} for a in after]
    return step


def write_bundle(jobs: str, outdir, tasks, base: Path, journal_path: Path, log_dir: Path, *,
                 chunk_size: int = 10, python: str | None = None) -> Path:
    """Write the job bundle for planned ``tasks``; the template's path."""
    import yaml

    from usdsmile.core.atomic import write_text

    out = Path(outdir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    steps = steps_of(tasks, max(1, int(chunk_size)))
    plan_path = out / "plan.json"
    doc = {"format": FORMAT, "version": VERSION, "jobs": jobs, "base": str(base), "journal": str(journal_path),
           "logs": str(log_dir), "tasks": [t.to_json() | {"label": t.label} for t in tasks], "steps": steps}
    write_text(plan_path, json.dumps(doc, indent=1) + "\n")
    template = {
        "specificationVersion": SPEC,
        "name": f"usdsmile batch {Path(jobs).name if jobs != '-' else 'stdin'}",
        "parameterDefinitions": [
            {"name": "Python", "type": "STRING", "default": python or sys.executable,
             "description": "the Python interpreter that has usdsmile installed, on the worker"},
            {"name": "Plan", "type": "PATH", "objectType": "FILE", "dataFlow": "IN", "default": plan_path.name,
             "description": "the checked, ordered tasks (plan.json of this bundle)"},
        ],
        "steps": [_step(name, len(s["chunks"]), s["after"],
                        ["--run-chunk", "{{Param.Plan}}", "--step", name, "--chunk", "{{Task.Param.Chunk}}"])
                  for name, s in steps.items()]
        + [_step("summary", 0, list(steps), ["--report-plan", "{{Param.Plan}}"])],
    }
    template_path = out / "template.yaml"
    write_text(template_path, yaml.safe_dump(template, sort_keys=False))
    values = {"parameterValues": [{"name": "Python", "value": python or sys.executable},
                                  {"name": "Plan", "value": str(plan_path)}]}
    write_text(out / "parameter_values.yaml", yaml.safe_dump(values, sort_keys=False))
    return template_path


def read_plan(path) -> dict:
    from usdsmile.core.errors import InputError

    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"is not a usdsmile batch plan ({exc})", file=str(path)) from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError("is not a usdsmile batch plan (no format usdsmile.batch-plan)", file=str(path))
    return doc


def _tasks(doc: dict) -> dict[int, planner.Task]:
    out = {}
    for t in doc["tasks"]:
        task = planner.Task(t["number"], t["line"], t["argv"], t["command"], t["reads"], t["writes"],
                            set(t["after"]), label=t.get("label", ""), key=t["key"])
        out[task.number] = task
    return out


def run_chunk(plan_path, step: str, chunk: int) -> int:
    """Run one chunk of one step (what a farm task does); 0 if every task in it succeeded."""
    from usdsmile.batch.engines import log_path
    from usdsmile.core.errors import UsageError

    doc = read_plan(plan_path)
    if step not in doc["steps"] or not 0 <= chunk < len(doc["steps"][step]["chunks"]):
        raise UsageError(f"--step {step!r} --chunk {chunk}: not in {plan_path}")
    tasks = _tasks(doc)
    jpath, logs = Path(doc["journal"]), Path(doc["logs"])
    previous = journal.load(jpath)
    from usdsmile.batch.run import make_folders

    make_folders([tasks[n] for n in doc["steps"][step]["chunks"][chunk]])
    worker.warm()
    ok = True
    with journal.Writer(jpath) as book:
        for n in doc["steps"][step]["chunks"][chunk]:
            t = tasks[n]
            if journal.is_done(previous.get(t.key), t):
                print(f"done before: {t.label}: {' '.join(t.argv)}")
                continue
            rec = worker.run_task(t.to_json(), doc["base"], log_path(logs, t))
            rec["attempts"] = 1
            book.append({k: v for k, v in rec.items() if k != "log"})
            print(report.task_line(rec))
            ok &= rec["status"] == "ok"
    return 0 if ok else 1


def records_from_journal(doc: dict) -> list[dict]:
    """Each task's last journal record (``blocked`` if it never ran), in task order."""
    previous = journal.load(Path(doc["journal"]))
    tasks = _tasks(doc)
    out = []
    for n in sorted(tasks):
        t = tasks[n]
        rec = previous.get(t.key)
        if rec is None:
            rec = {"key": t.key, "command": t.command, "argv": t.argv, "status": "blocked", "exit": None,
                   "message": "not run", "seconds": 0.0}
        out.append({**rec, "number": t.number, "line": t.line})
    return out
