"""A wall-clock guard for work that Python cannot interrupt: opening (composing) a stage.

``Usd.Stage.Open`` is one call into C++; neither Ctrl-C nor a Python alarm reaches it
until it returns. Every input usdsmile opens is bounded before USD sees it (regular
files only, at most 10,000 layers and 100,000 clip files, a byte budget: see
``usdsmile.usd.inputs``), so composition that never ends should not happen -- this is
the last line for what those bounds do not foresee (a pathological layer, a slow
network file system).

The ``usdsmile`` command arms the guard (:func:`arm`, from ``USDSMILE_OPEN_TIMEOUT``,
default :data:`DEFAULT_SECONDS`; ``0`` turns it off). When a guarded block runs over,
a watchdog thread (one per process) removes the temporary files this process has open (see
``usdsmile.core.atomic``), prints one line naming the file to the stderr the command
started with, and ends the process with exit code :data:`EXIT_TIMEOUT` (124, as
coreutils' ``timeout``). Inputs are never written in place, so nothing is lost; an
in-place edit's lock is released by the kernel with the process.

The library never arms it: ending the process is a command-line decision, never
something a pipeline script or a DCC session (Maya, Houdini) gets by importing usdsmile.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Iterator

from usdsmile.core import environment
from usdsmile.core.errors import EXIT_TIMEOUT

#: seconds a stage may take to open before the command gives up
ENV = "USDSMILE_OPEN_TIMEOUT"
DEFAULT_SECONDS = environment.SETTINGS[ENV].default

_armed: dict = {}  # {"seconds": float, "prog": str, "fd": int} while armed


def seconds_from_env(environ=None) -> float:
    """``USDSMILE_OPEN_TIMEOUT`` in seconds (``0``: no guard), or :data:`DEFAULT_SECONDS`."""
    return environment.get(ENV, environ)


def arm(seconds: float, prog: str) -> None:
    """Guard every :func:`guarded` block from now on (``seconds`` 0: disarm)."""
    disarm()
    if seconds > 0:
        try:
            fd = os.dup(2)  # the command's stderr, even while USD's output is captured
        except OSError:
            fd = -1
        _armed.update(seconds=float(seconds), prog=prog, fd=fd)


def disarm() -> None:
    fd = _armed.get("fd", -1)
    _armed.clear()
    if fd >= 0:
        with contextlib.suppress(OSError):
            os.close(fd)


def is_armed() -> bool:
    return bool(_armed)


class _Watchdog:
    """One daemon thread per process that ends it when a guarded block runs over.

    A thread started for each guarded block (``threading.Timer``) cost ~0.7 ms a stage,
    as much as opening a small asset; this one starts once and sleeps until the earliest
    deadline of the blocks now running."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.running: dict[int, tuple] = {}  # token -> (deadline, what, file, seconds, prog, fd)
        self.next_token = 0
        self.pid = -1

    def enter(self, entry: tuple) -> int:
        with self.cond:
            if self.pid != os.getpid():  # first use, or a forked child (threads do not survive fork)
                self.pid = os.getpid()
                threading.Thread(target=self._watch, name="usdsmile-deadline", daemon=True).start()
            self.next_token += 1
            self.running[self.next_token] = entry
            self.cond.notify()
            return self.next_token

    def leave(self, token: int) -> None:
        with self.cond:
            self.running.pop(token, None)

    def _watch(self) -> None:
        with self.cond:
            while True:
                if not self.running:
                    self.cond.wait()
                    continue
                first = min(self.running.values())
                left = first[0] - time.monotonic()
                if left <= 0:
                    _expire(*first[1:])
                self.cond.wait(left)


_WATCHDOG = _Watchdog()
if hasattr(os, "register_at_fork"):  # a child starts with the lock free and no blocks running
    os.register_at_fork(after_in_child=lambda: _WATCHDOG.__init__())


@contextlib.contextmanager
def guarded(what: str, file: str) -> Iterator[None]:
    """Run the block under the armed deadline (a no-op when the guard is not armed)."""
    if not _armed:
        yield
        return
    seconds, prog, fd = _armed["seconds"], _armed["prog"], _armed["fd"]
    token = _WATCHDOG.enter((time.monotonic() + seconds, what, file, seconds, prog, fd))
    try:
        yield
    finally:
        _WATCHDOG.leave(token)


def _expire(what: str, file: str, seconds: float, prog: str, fd: int) -> None:
    from usdsmile.core import atomic

    atomic.remove_live_temporaries()
    line = (f"{prog}: error: {file}: {what} did not finish within {seconds:g} s "
            f"(limit {ENV}; 0 turns it off); nothing was written\n")
    with contextlib.suppress(OSError):
        os.write(fd if fd >= 0 else 2, line.encode("utf-8", "replace"))
    os._exit(EXIT_TIMEOUT)
