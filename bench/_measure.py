"""Shared by the benchmarks: run a command in a fresh subprocess, time it, read its peak RSS."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

MEASURE = r"""
import resource, subprocess, sys, time, json
t = time.perf_counter()
p = subprocess.run(sys.argv[1:], capture_output=True, text=True)
dt = time.perf_counter() - t
rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
print(json.dumps({"seconds": dt, "peak_mb": rss, "rc": p.returncode, "err": p.stderr[-600:]}))
"""


def timed(cmd: list[str], env: dict, out: Path | None = None) -> dict:
    """``{"seconds", "peak_mb", "bytes"}`` of one run of ``cmd`` (``bytes``: size of ``out``)."""
    proc = subprocess.run([sys.executable, "-c", MEASURE, *cmd], capture_output=True, text=True, env=env)
    res = json.loads(proc.stdout)
    if res["rc"] != 0:
        raise SystemExit(f"bench: {' '.join(cmd)} failed:\n{res['err']}")
    res["bytes"] = out.stat().st_size if out is not None and out.exists() else None
    return res
