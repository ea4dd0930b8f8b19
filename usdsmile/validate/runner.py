"""Validation of face assets: rule classes and the runner behind ``usdsmile validate``.

One implementation, two front ends: the command line (:mod:`usdsmile.cli.validate`,
rendered by :mod:`usdsmile.validate.report`) and OpenUSD's validation framework
(:mod:`usdsmile.usd.validators`, keyword ``usdsmile``). Both run the rule classes
of :data:`RULES` on one :class:`Asset` per stage.

A rule has a stable ``name`` (an interface: CI configurations select rules by
it), a ``category``, a default ``severity`` (``"error"`` or ``"warning"``) and a
one-line ``description``. Every :class:`Finding` names its rule, and its text
form ends in ``(fails 'rule-name')`` as usdchecker's messages do.

Speed: each stage is opened once and traversed once; the rig, its smile sets
and (only when some key point is bound to it) the mesh are read once, lazily,
into arrays the rules share; the geometry checks are numpy.

Tolerances come from :mod:`usdsmile.core.tolerances` and are relative to the face:
"ES" below is the eye separation unit of :func:`usdsmile.core.params.face_units`.
"""

from __future__ import annotations

import glob as _glob
import os
from typing import Callable, Iterable, Sequence

from usdsmile.core.atomic import is_temporary
from usdsmile.core.tolerances import TOLERANCES, Tolerances
from usdsmile.usd.usdio import USD_SUFFIXES
from usdsmile.validate.asset import Asset
from usdsmile.validate.findings import (  # noqa: F401  (re-exported)
    CATEGORIES,
    SEVERITIES,
    AssetResult,
    Finding,
    Result,
)
from usdsmile.validate.rules import RULES, RULES_BY_NAME, select_rules  # noqa: F401  (re-exported)
from usdsmile.validate.rules.base import Rule
from usdsmile.validate.rules.file import Readable

# --------------------------------------------------------------------------- running


def check_asset(asset: Asset, rules: Sequence[type[Rule]] | Sequence[Rule] = RULES) -> list[Finding]:
    """Run ``rules`` on an opened :class:`Asset`; a rule that crashes becomes an error finding."""
    out: list[Finding] = []
    for rule in rules:
        r = rule() if isinstance(rule, type) else rule
        try:
            out.extend(r.check(asset))
        except Exception as exc:  # a rule bug must not hide the other findings, nor crash CI
            out.append(Finding(r.name, "error", asset.file,
                               f"internal error while checking: {type(exc).__name__}: {exc}",
                               hint="please report this with the asset"))
    return out


def validate_stage(stage, rules: Sequence[type[Rule]] = RULES, *, file: str | None = None,
                   tol: Tolerances = TOLERANCES) -> list[Finding]:
    """The findings of ``rules`` on an already opened stage."""
    if file is None:
        layer = stage.GetRootLayer()
        file = layer.realPath or layer.identifier
    return check_asset(Asset(stage, file, tol), rules)


def _unreadable(file: str, message: str, hint: str | None = None) -> AssetResult:
    return AssetResult(file, [Finding(Readable.name, "error", file, message, hint=hint)],
                       (Readable.name,), readable=False)


def open_asset(path: str, tol: Tolerances = TOLERANCES):
    """``(Asset, None)`` or ``(None, AssetResult with a 'readable' finding)``."""
    from usdsmile.core.errors import InputError
    from usdsmile.usd.usdio import open_stage

    file = os.fspath(path)
    try:
        stage = open_stage(file)
    except InputError as exc:
        return None, _unreadable(file, exc.message, exc.hint)
    return Asset(stage, file, tol), None


def validate_file(path: str, rules: Sequence[type[Rule]] = RULES, tol: Tolerances = TOLERANCES) -> AssetResult:
    """Open and check one file; never raises for a bad file (it becomes a ``readable`` finding)."""
    rules = tuple(rules)
    names = tuple(r.name for r in rules)
    asset, failed = open_asset(path, tol)
    if failed is not None:
        failed.rules = names
        return failed
    return AssetResult(asset.file, check_asset(asset, [r for r in rules if r is not Readable]), names)


def collect(paths: Iterable[str]) -> tuple[list[str], list[AssetResult]]:
    """Expand PATHs (files, folders searched recursively, globs) into USD files.

    Returns ``(files, results)``: the files to validate (sorted, each once) and
    ``readable`` findings for paths that name nothing: a missing file, a glob or a
    folder with no USD file in it, a symlink loop. Symbolic links to folders are
    not followed (no loops); links to files are validated like files.
    """
    files: list[str] = []
    problems: list[AssetResult] = []
    seen: set[str] = set()

    def add(f: str, identifier: bool = False) -> None:
        key = f if identifier else os.path.normpath(f)
        if key not in seen:
            seen.add(key)
            files.append(key)

    for raw in paths:
        path = os.fspath(raw)
        if os.path.isdir(path):
            found = _walk(path, problems)
            if not found:
                problems.append(_unreadable(path, "no USD files (.usd, .usda, .usdc, .usdz) under this folder"))
            for f in _not_sublayered(found):
                add(f)
        elif os.path.lexists(path):
            add(path)
        elif _glob.has_magic(path):
            matches = sorted(_glob.glob(path, recursive=True))
            usd = [m for m in matches if not os.path.isdir(m) and m.lower().endswith(USD_SUFFIXES)
                   and not is_temporary(m)]
            for d in (m for m in matches if os.path.isdir(m)):
                usd.extend(_walk(d, problems))
            if not usd and _resolves(path):  # pkg.usdz[face.usda]: brackets, yet no pattern
                add(path, identifier=True)
            elif not usd:
                problems.append(_unreadable(path, "the pattern matches no USD file"))
            for f in usd:
                add(f)
        elif _resolves(path):  # a resolver's identifier (a search-path asset path, ...): USD opens it
            add(path, identifier=True)
        else:
            problems.append(_unreadable(path, "no such file or folder"))
    files.sort()
    return files, problems


def _not_sublayered(files: list[str]) -> list[str]:
    """``files`` (found in a folder) less the layers another of them sublayers: such a layer
    (samples/ict_face_arkit.usdc, the ICT face's blend shapes) is part of that asset, checked
    with it, not an asset of its own. Only the layers' metadata is read."""
    if len(files) < 2:
        return files
    from pxr import Sdf

    inside = set()
    for f in files:
        try:
            layer = Sdf.Layer.OpenAsAnonymous(f, True)
        except Exception:  # noqa: BLE001 - the file's own validation reports it
            continue
        if layer is None:
            continue
        for sub in layer.subLayerPaths:
            inside.add(os.path.normpath(os.path.join(os.path.dirname(f), sub)))
    return [f for f in files if os.path.normpath(f) not in inside]


def _resolves(path: str) -> bool:
    """Whether USD's asset resolver resolves ``path``, which names no local file or folder."""
    from usdsmile.core.errors import InputError
    from usdsmile.usd.usdio import _resolve_identifier

    try:
        return _resolve_identifier(path) is not None
    except InputError:  # a package that is no regular file: validate reports it as unreadable
        return True


def _walk(top: str, problems: list[AssetResult]) -> list[str]:
    """USD files under ``top``, following symbolic links to folders once each.

    A link back to one of its own ancestors (a loop) becomes a ``readable``
    finding and is not entered; a folder reached twice is listed once.
    """
    out: list[str] = []
    visited: set[tuple[int, int]] = set()

    def onerror(err: OSError) -> None:
        problems.append(_unreadable(err.filename or top, f"cannot list folder: {err.strerror or err}"))

    for root, dirs, names in os.walk(top, followlinks=True, onerror=onerror):
        try:
            st = os.stat(root)
        except OSError:
            dirs[:] = []
            continue
        key = (st.st_dev, st.st_ino)
        if key in visited:
            dirs[:] = []
            continue
        visited.add(key)
        real_root = os.path.realpath(root)
        keep = []
        for d in sorted(dirs):
            full = os.path.join(root, d)
            if os.path.islink(full):
                target = os.path.realpath(full)
                if real_root == target or real_root.startswith(target.rstrip(os.sep) + os.sep):
                    problems.append(_unreadable(full, f"symbolic link loop: points back to {target}; "
                                                      "not followed"))
                    continue
            keep.append(d)
        dirs[:] = keep
        for name in sorted(names):
            if name.lower().endswith(USD_SUFFIXES) and not is_temporary(name):
                out.append(os.path.join(root, name))
    return out


def validate_paths(paths: Iterable[str], rules: Sequence[type[Rule]] | None = None, *,
                   strict: bool = False, tol: Tolerances = TOLERANCES,
                   progress: Callable[[AssetResult], None] | None = None,
                   jobs: int | None = None) -> Result:
    """Validate every asset that ``paths`` names; the :class:`Result` lists them sorted by file.

    ``jobs``: worker processes; ``None``/1 checks in this process, ``0`` means one per
    CPU once there are at least ``PARALLEL_MIN_FILES`` files (what ``usdsmile validate``
    does by default). Workers start from a fresh forkserver, never a fork of a
    process that already ran USD's threads; as with any multiprocessing, a calling
    script needs the ``if __name__ == "__main__":`` guard.
    """
    rules = tuple(rules or RULES)
    names = tuple(r.name for r in rules)
    files, problems = collect(paths)
    for p in problems:
        p.rules = names
    results = list(problems)
    if jobs == 0:
        jobs = min(os.cpu_count() or 1, 8) if len(files) >= PARALLEL_MIN_FILES else 1
    jobs = 1 if jobs is None else jobs
    jobs = max(1, min(int(jobs), len(files) or 1))
    from usdsmile.core.progress import bar

    with bar(len(files), "validate") as shown:  # a terminal's bar (the CLI's choice; off in the library)
        checked = (_validate_serial(files, rules, tol) if jobs == 1
                   else _validate_parallel(files, rules, tol, jobs))
        for res in checked:
            results.append(res)
            shown.advance()
            if progress is not None:
                progress(res)
    results.sort(key=lambda r: r.file)
    return Result(results, names, strict)


#: below this many files validation stays in one process (a worker costs ~0.3 s to start)
PARALLEL_MIN_FILES = 200


def _validate_serial(files: list[str], rules, tol: Tolerances):
    with quiet_usd():
        for f in files:
            yield validate_file(f, rules, tol)


def _validate_chunk(job: tuple[list[str], tuple[str, ...], Tolerances]) -> list[AssetResult]:
    files, rule_names, tol = job
    rules = [RULES_BY_NAME[n] for n in rule_names]
    with quiet_usd():
        return [validate_file(f, rules, tol) for f in files]


def _validate_parallel(files: list[str], rules, tol: Tolerances, jobs: int):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["usdsmile.validate.runner"])
    size = max(8, len(files) // (jobs * 4))
    chunks = [files[i:i + size] for i in range(0, len(files), size)]
    names = tuple(r.name for r in rules)
    # one USD work thread per worker: the workers are the parallelism (else 2 workers x N
    # TBB threads oversubscribe the cores); read by pxr when the forkserver first imports it
    saved = os.environ.get("PXR_WORK_THREAD_LIMIT")
    os.environ.setdefault("PXR_WORK_THREAD_LIMIT", "1")
    try:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
            for chunk in pool.map(_validate_chunk, [(c, names, tol) for c in chunks]):
                yield from chunk
    finally:
        if saved is None:
            os.environ.pop("PXR_WORK_THREAD_LIMIT", None)


class quiet_usd:
    """Keep USD's own diagnostics (TF warnings printed on stderr) out of the report.

    Redirects file descriptor 2 to a temporary file while assets are opened;
    what USD printed is kept in ``captured`` (the CLI shows it with ``--debug``).
    Composition problems it would print are reported as ``composition`` findings.
    """

    captured: str = ""
    #: (pid, file): the scratch file this process captures into, reused (a batch worker
    #: validates thousands of single assets: a new temporary file each cost a few syscalls)
    _spare: tuple[int, object] | None = None

    def __enter__(self):
        import sys
        import tempfile

        self._tmp = None
        try:
            sys.stderr.flush()
            self._saved = os.dup(2)
            spare, quiet_usd._spare = quiet_usd._spare, None  # nested: the inner one makes its own
            if spare is not None and spare[0] == os.getpid():
                self._tmp = spare[1]
                self._tmp.seek(0)
                self._tmp.truncate()
            else:
                self._tmp = tempfile.TemporaryFile(mode="w+b")
            os.dup2(self._tmp.fileno(), 2)
        except (OSError, ValueError, AttributeError):  # no real fd 2 (embedded interpreters)
            self._tmp = None
        return self

    def __exit__(self, *exc):
        if self._tmp is None:
            return False
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._tmp.seek(0)
        quiet_usd.captured = self._tmp.read().decode("utf-8", "replace")
        if quiet_usd._spare is None:
            quiet_usd._spare = (os.getpid(), self._tmp)
        else:
            self._tmp.close()
        return False


__all__ = [
    "Finding", "AssetResult", "Result", "Asset", "Rule", "RULES", "RULES_BY_NAME", "select_rules",
    "check_asset", "validate_stage", "validate_file", "validate_paths", "collect", "open_asset", "quiet_usd",
]

