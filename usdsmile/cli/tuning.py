"""How the ``usdsmile`` process asks for memory: two settings that matter on large meshes.

Both are set once, when the command starts, and never override what the user set.

* :func:`no_hugepages`: numpy stops asking the kernel for transparent huge pages (unless the
  user's ``NUMPY_MADVISE_HUGEPAGE`` says otherwise): where THP defrag is ``madvise`` (the
  common default) every large temporary then waits on direct compaction.  On the bench VM
  that was 2.3 of the 2.9 s of sorting a 1M-point face's 2M triangles, and the first transfer
  of that face 21 -> 16 s (docs/transfer.md, Speed).
* :func:`keep_freed_memory`: glibc's malloc keeps large freed blocks for reuse instead of
  handing each back to the kernel (``M_MMAP_THRESHOLD`` and ``M_TRIM_THRESHOLD`` at 1 GiB,
  unless the user set ``MALLOC_MMAP_THRESHOLD_`` or ``MALLOC_TRIM_THRESHOLD_``): numpy's
  temporaries of a 1M-point face are tens of MB each, and every fresh one costs thousands
  of page faults.  A first transfer at 1M points: 6-11 % faster in three paired runs, peak
  memory 907 -> 967 MB (docs/transfer.md, Speed).  Elsewhere (macOS, Windows, musl) nothing.
"""

from __future__ import annotations

import os
import sys

#: glibc's mallopt parameters (malloc.h)
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
#: both thresholds (bytes)
KEEP = 1 << 30


def tune_memory() -> None:
    """Both settings of the module doc."""
    no_hugepages()
    keep_freed_memory()


def no_hugepages() -> None:
    """See the module doc."""
    if "NUMPY_MADVISE_HUGEPAGE" in os.environ:
        return
    if "numpy" not in sys.modules:  # read when numpy is imported (and by our subprocesses)
        os.environ["NUMPY_MADVISE_HUGEPAGE"] = "0"
        return
    import numpy as np

    setter = getattr(getattr(np, "_core", np).multiarray, "_set_madvise_hugepage", None)
    if setter is not None:
        setter(False)


def keep_freed_memory() -> bool:
    """See the module doc; True when glibc took the settings."""
    if not sys.platform.startswith("linux") or any(
            name in os.environ for name in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_")):
        return False
    try:
        if not os.confstr("CS_GNU_LIBC_VERSION").startswith("glibc"):
            return False
    except (ValueError, OSError, AttributeError):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL("libc.so.6")
        return bool(libc.mallopt(M_MMAP_THRESHOLD, KEEP)) and bool(libc.mallopt(M_TRIM_THRESHOLD, KEEP))
    except (OSError, AttributeError):
        return False
