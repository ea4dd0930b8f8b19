"""The Khronos glTF validator on usdsmile's exports: ``node web/validate.mjs FILE...``.

The validator is the npm package ``gltf-validator`` (Dart compiled to JS), vendored into
``web/node_modules`` by ``scripts/bootstrap.sh`` (``npm ci`` in web/); ``web/validate.mjs``
prints its reports as JSON.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess

from usdsmile.core.errors import InputError, MissingDependencyError
from usdsmile.export.page import web_dir


def available() -> str | None:
    """Why the validator cannot run here, or None when it can."""
    if shutil.which("node") is None:
        return "node is not installed"
    if not (web_dir() / "node_modules" / "gltf-validator" / "package.json").is_file():
        return f"gltf-validator is not vendored in {web_dir() / 'node_modules'} (run scripts/bootstrap.sh)"
    return None


def reports(*paths) -> list[dict]:
    """The validator's JSON report of each file."""
    why = available()
    if why:
        raise MissingDependencyError(f"cannot run the glTF validator: {why}")
    run = subprocess.run(["node", str(web_dir() / "validate.mjs"), *map(os.fspath, paths)],
                         capture_output=True, text=True, timeout=300)
    if run.returncode != 0:
        last = (run.stderr.strip().splitlines() or ["no output"])[-1]
        raise InputError(f"the glTF validator failed: {last}", file=os.fspath(paths[0]) if paths else None)
    return json.loads(run.stdout)


def check(path) -> dict:
    """``{"version", "errors", "warnings", "infos", "messages"}`` of one file; its errors raise
    :class:`InputError` naming the first."""
    report = reports(path)[0]
    issues = report["issues"]
    summary = {"version": report.get("validatorVersion", "?"), "errors": issues["numErrors"],
               "warnings": issues["numWarnings"], "infos": issues["numInfos"],
               "messages": issues["messages"]}
    if summary["errors"]:
        first = next(m for m in issues["messages"] if m["severity"] == 0)
        raise InputError(f"the glTF validator found {summary['errors']} errors, the first {first['code']} at "
                         f"{first.get('pointer', '?')}: {first['message']}", file=os.fspath(path))
    return summary
