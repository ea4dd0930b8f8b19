"""The process settings the CLI makes for large meshes (usdsmile.cli.tuning), in real
subprocesses: what they set, and that they leave the user's own settings alone."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = r"""
import os, sys
from usdsmile.cli import tuning
took = tuning.keep_freed_memory()
tuning.no_hugepages()
import numpy as np

def rss():
    return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

a = np.ones(8 << 20)  # 64 MB, touched
held = rss()
del a
kept = rss() > held - (32 << 20)  # freed to the heap (kept for reuse) or back to the kernel
print(took, os.environ.get("NUMPY_MADVISE_HUGEPAGE"), kept)
"""


def run(env_extra=None) -> list[str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMPY_MADVISE_HUGEPAGE", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_")}
    env.update(env_extra or {})
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    return out.stdout.split()


@pytest.mark.skipif(not sys.platform.startswith("linux") or not os.confstr("CS_GNU_LIBC_VERSION").startswith("glibc"),
                    reason="glibc's mallopt only")
def test_glibc_keeps_freed_memory_and_numpy_asks_no_huge_pages():
    assert run() == ["True", "0", "True"]


def test_the_users_own_settings_win():
    took, hugepages, _ = run({"MALLOC_TRIM_THRESHOLD_": "131072", "NUMPY_MADVISE_HUGEPAGE": "1"})
    assert (took, hugepages) == ("False", "1")
    assert run({"MALLOC_MMAP_THRESHOLD_": "131072"})[::2] == ["False", "False"]  # glibc's own: freed at once
