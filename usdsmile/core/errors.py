"""The errors usdsmile raises, and the exit codes the command line maps them to.

Exit-code contract (tested, documented in docs/errors.md):

==== =====================================================================
0    success (``validate``: every asset passed)
1    failure: bad input, a failed check, a write that could not be done
2    usage error: bad flags or arguments (argparse and :class:`UsageError`)
124  a stage took longer to open than ``USDSMILE_OPEN_TIMEOUT`` (see ``core.deadline``)
130  interrupted (Ctrl-C)
==== =====================================================================

Every message names what it can of the file, the prim and the attribute, in the
form ``FILE:</Prim/Path>.attribute: what is wrong``.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_TIMEOUT = 124  # as coreutils' timeout(1): the open-timeout guard ended the command
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # 128 + SIGTERM, as a shell reports a process ended by it


def where(file: str | None = None, prim: str | None = None, attribute: str | None = None) -> str:
    """``file:</prim>.attribute`` with whatever parts are known."""
    parts = []
    if file:
        parts.append(str(file))
    if prim:
        loc = f"<{prim}>"
        if attribute:
            loc += f".{attribute}"
        parts.append(loc)
    elif attribute:
        parts.append(attribute)
    return ":".join(parts)


class UsdSmileError(Exception):
    """Base of every error usdsmile reports to a user (one line, no traceback)."""

    exit_code = EXIT_FAILURE

    def __init__(self, message: str, *, file: str | None = None, prim: str | None = None,
                 attribute: str | None = None, hint: str | None = None):
        self.message = message
        self.file = None if file is None else str(file)
        self.prim = None if prim is None else str(prim)
        self.attribute = attribute
        self.hint = hint
        super().__init__(self.__str__())

    def __str__(self) -> str:
        loc = where(self.file, self.prim, self.attribute)
        text = f"{loc}: {self.message}" if loc else self.message
        if self.hint:
            text += f" ({self.hint})"
        return text


class UsageError(UsdSmileError, ValueError):
    """The command was called wrongly (exit 2)."""

    exit_code = EXIT_USAGE


class InputError(UsdSmileError, ValueError):
    """An input file or its content is missing, unreadable or invalid."""


class AssetError(InputError):
    """A USD asset lacks what the command needs (a rig, a mesh, a smile set)."""


class KeyPointError(InputError):
    """Key points missing, duplicated, non-finite or inconsistent."""


class DegenerateFaceError(InputError):
    """A face whose proportions cannot be measured (coincident key points...)."""


class SmileNameError(UsdSmileError, LookupError):
    """A smile type name that is unknown or ambiguous."""

    def __init__(self, message: str, *, candidates: tuple[str, ...] = (), **kw):
        self.candidates = tuple(candidates)
        super().__init__(message, **kw)


class MissingDependencyError(UsdSmileError, ImportError):
    """An optional dependency is not installed (``pip install 'usdsmile[inspect]'``)."""


class OutputError(UsdSmileError, OSError):
    """An output could not be written; every input is left as it was."""
