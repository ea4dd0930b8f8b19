"""Progress of long work on stderr: a bar with counts, elapsed time and ETA.

Shown only where someone watches: on a terminal (stderr is a TTY), never in a log, a
pipe or CI, and never from the library unless asked. The ``usdsmile`` command sets the
mode from ``--progress`` / ``--no-progress`` or ``USDSMILE_PROGRESS`` (``auto``, the
default; ``always``; ``never``). On a terminal a bar appears only once its work has run
for :data:`DELAY` seconds (``USDSMILE_PROGRESS_DELAY``), so quick runs print nothing;
forced on, it is drawn from the start. It is redrawn at most ten times a second. Pure Python; no dependency.

    with progress.bar(len(files), "validate") as bar:
        for f in files:
            ...
            bar.advance()
"""

from __future__ import annotations

import os
import sys
import time

from usdsmile.core import environment
from usdsmile.core.errors import UsageError

ENV = "USDSMILE_PROGRESS"
MODES = environment.SETTINGS[ENV].choices  # auto, always, never
DELAY_ENV = "USDSMILE_PROGRESS_DELAY"
DELAY = environment.SETTINGS[DELAY_ENV].default  # seconds of work before a bar is drawn on a terminal


def _delay() -> float:
    return environment.get(DELAY_ENV)

WIDTH = 24

_mode = "never"  # the library is quiet; the CLI calls configure()


def mode_from_env(environ=None) -> str:
    return environment.get(ENV, environ)


def configure(mode: str) -> None:
    """Set the mode for this process (``auto``: only when stderr is a terminal)."""
    global _mode
    if mode not in MODES:
        raise UsageError(f"progress mode {mode!r}: expected one of {', '.join(MODES)}")
    _mode = mode


def enabled(stream=None) -> bool:
    stream = sys.stderr if stream is None else stream
    if _mode == "always":
        return True
    if _mode == "never":
        return False
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}" if seconds >= 60 else f"{seconds} s"


class Bar:
    """One line, redrawn in place: ``validate [#####-------] 12/40  3 s, ETA 7 s``."""

    def __init__(self, total: int, what: str, *, stream=None, delay: float | None = None):
        self.total, self.what, self.done = max(int(total), 0), what, 0
        self.stream = sys.stderr if stream is None else stream
        self.on = enabled(self.stream) and self.total > 0
        self._own = None
        if self.on and stream is None:  # a copy of fd 2: still the terminal while USD's output is captured
            try:
                self._own = self.stream = os.fdopen(os.dup(sys.stderr.fileno()), "w", buffering=1)
            except (OSError, ValueError, AttributeError):
                pass
        # forced on (--progress): drawn from the start; on a terminal: after a delay, so quick runs stay quiet
        delay = (0.0 if _mode == "always" else _delay()) if delay is None else delay
        self.delay, self.start, self.drawn_at, self.width = delay, time.monotonic(), 0.0, 0

    def advance(self, n: int = 1) -> None:
        self.done = min(self.done + n, self.total)
        if not self.on:
            return
        now = time.monotonic()
        if now - self.start < self.delay or (now - self.drawn_at < 0.1 and self.done < self.total):
            return
        self.drawn_at = now
        self._draw(now)

    def _line(self, now: float) -> str:
        elapsed = now - self.start
        frac = self.done / self.total
        filled = int(WIDTH * frac)
        eta = elapsed / frac - elapsed if frac > 0 else float("nan")
        tail = f", ETA {_clock(eta)}" if self.done < self.total and frac > 0 else ""
        return (f"{self.what} [{'#' * filled}{'-' * (WIDTH - filled)}] {self.done}/{self.total}"
                f"  {_clock(elapsed)}{tail}")

    def _draw(self, now: float) -> None:
        self.write(self._line(now))

    def write(self, line: str, *, end: str = "") -> None:
        """Redraw the line in place (``end="\n"`` finishes it); a broken stream turns the bar off."""
        pad = max(self.width - len(line), 0)
        self.width = 0 if end else len(line)
        try:
            self.stream.write("\r" + line + " " * pad + end)
            self.stream.flush()
        except (OSError, ValueError):
            self.on = False

    def close(self, final: str | None = None) -> None:
        """Finish the line if it was drawn (with ``final`` in place of the last count)."""
        if self.on and self.width:
            self.write(final or self._line(time.monotonic()), end="\n")
        self.on = False
        if self._own is not None:
            self._own.close()
            self._own = None

    def __enter__(self) -> Bar:
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False


def bar(total: int, what: str, *, stream=None, delay: float | None = None) -> Bar:
    return Bar(total, what, stream=stream, delay=delay)


class Working:
    """For one long step that has no count (a basis build): ``transfer: building … 12 s``,
    redrawn every half second from a background thread, finished with the time it took."""

    def __init__(self, what: str, *, stream=None, delay: float | None = None):
        import threading

        self.bar = Bar(1, what, stream=stream, delay=delay)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._tick, daemon=True) if self.bar.on else None

    def _tick(self) -> None:
        bar = self.bar
        if self._stop.wait(bar.delay):
            return
        while bar.on:
            bar.write(f"{bar.what} ... {_clock(time.monotonic() - bar.start)}")
            if self._stop.wait(0.5):
                return

    def __enter__(self) -> Working:
        if self._thread is not None:
            self._thread.start()
        return self

    def __exit__(self, *exc) -> bool:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        bar = self.bar
        bar.close(f"{bar.what}: {'done' if exc[0] is None else 'stopped'} in "
                  f"{_clock(time.monotonic() - bar.start)}")
        return False


def working(what: str, *, stream=None, delay: float | None = None) -> Working:
    return Working(what, stream=stream, delay=delay)
