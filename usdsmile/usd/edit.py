"""Editing a face asset without losing anything.

:func:`editing` opens an asset for changes and, when the block succeeds, writes
either the asset's own root layer in place (atomically: temporary file beside
it, then rename) or, with ``out``, a new layer that sublayers the asset (by a
path relative to ``out``) and holds only the changes, the asset untouched.
``dry_run`` writes nothing. Nothing is written if the block raises.

In place, the asset's edit lock (:func:`usdsmile.core.atomic.locked`) is held from
the copy to the rename, so concurrent edits of one asset serialise and each keeps
the others' changes. ``out`` is refused when it is any file the command reads: a
layer of the asset's layer stack, or one of ``inputs`` (other assets' stages or
files: a transfer's SRC, a measure's poses).
"""

from __future__ import annotations

import contextlib
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from usdsmile.core import atomic
from usdsmile.core.errors import OutputError, UsageError
from usdsmile.usd import usdio
from usdsmile.usd.usdio import USD_SUFFIXES, open_stage

STAGE_METADATA = ("upAxis", "metersPerUnit", "defaultPrim", "timeCodesPerSecond",
                  "framesPerSecond", "startTimeCode", "endTimeCode")


@dataclass
class Edit:
    stage: object
    asset: Path
    target: Path  # the file that will be written
    in_place: bool
    dry_run: bool
    before: str = ""
    written: bool = False

    @property
    def layer(self):
        return self.stage.GetEditTarget().GetLayer()

    def diff(self, context: int = 0, limit: int = 80) -> list[str]:
        """A unified diff of the edited layer (for ``--dry-run``)."""
        import difflib

        after = self.layer.ExportToString()
        lines = list(difflib.unified_diff(self.before.splitlines(), after.splitlines(),
                                          str(self.target), str(self.target), n=context, lineterm=""))
        lines = [summarise_line(line) for line in lines]
        return lines[:limit] + ([f"... ({len(lines) - limit} more lines)"] if len(lines) > limit else [])


#: a diff line longer than this shows its array as a summary (count, range, digest)
LONG_LINE = 160


def summarise_line(line: str) -> str:
    """``+ point3f[] offsets = [(0.1, ...), ...]`` -> ``... = [6990 values x3, -0.21..0.34, blake2b 1a2b3c4d]``.

    A dry run of a 7k-point face printed its whole offsets array (~320 KB); the summary keeps
    what a reviewer checks: which attribute, how many values, their range, and a digest to
    compare two runs by.
    """
    import hashlib
    import re

    if len(line) <= LONG_LINE:
        return line
    head, sep, value = line.partition(" = [")
    if not sep:
        return line[:LONG_LINE] + f"... ({len(line) - LONG_LINE:,} more characters)"
    digest = hashlib.blake2b(value.encode(), digest_size=4).hexdigest()
    strings = re.findall(r'"((?:[^"\\]|\\.)*)"', value)
    if strings:
        shown = ", ".join(strings[:8]) + (", ..." if len(strings) > 8 else "")
        return f"{head} = [{len(strings):,} strings: {shown}; blake2b {digest}]"
    numbers = re.findall(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?", value)
    tuples = value.count("(")
    count = f"{tuples:,} values x{len(numbers) // tuples}" if tuples and len(numbers) % tuples == 0 \
        else f"{len(numbers):,} values"
    span = ""
    if numbers:
        nums = [float(n) for n in numbers]
        span = f", {min(nums):.6g}..{max(nums):.6g}"
    return f"{head} = [{count}{span}, blake2b {digest}]"


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.abspath(a) == os.path.abspath(b)


def input_files(inputs) -> set[str]:
    """Real paths of the files behind ``inputs``: stages (every layer they use) or paths."""
    files: set[str] = set()
    for item in inputs:
        if item is None:
            continue
        if hasattr(item, "GetUsedLayers"):
            for layer in item.GetUsedLayers():
                if layer.realPath:
                    files.add(os.path.realpath(usdio.original_file(layer.realPath)))
        else:
            files.add(os.path.realpath(os.fspath(item)))
    return files


def check_not_input(target: str | os.PathLike, inputs, *, what: str = "output") -> None:
    """Raise :class:`UsageError` if writing ``target`` would replace one of ``inputs``."""
    real = os.path.realpath(os.fspath(target))
    if real in input_files(inputs):
        raise UsageError(f"{what} is one of the command's inputs; choose another file", file=str(target))


def check_output(path: str | os.PathLike, asset, stage=None, *, calibration=None, writable: bool = True) -> None:
    """The pre-flight of a file a command writes beside its asset: refuse (one line,
    :class:`UsageError`) an output that is the asset itself, the ``calibration`` file, or a
    layer ``stage`` uses, and (``writable``) one whose folder cannot take it."""
    from usdsmile.core import atomic

    if same_file(path, asset):
        raise UsageError("output is the asset itself", file=str(path))
    if calibration is not None and same_file(path, calibration):
        raise UsageError("output is the calibration file", file=str(path))
    if stage is not None:
        check_not_input(path, (stage,))
    if writable:
        atomic.check_writable(path)


def _local(asset) -> bool:
    """Whether ``asset`` names a local file (or a file inside a local package), not a resolver identifier."""
    from pxr import Ar

    text = os.fspath(asset)
    if Ar.IsPackageRelativePath(text):
        text = Ar.SplitPackageRelativePathOuter(text)[0]
    return os.path.lexists(text)


def relative_sublayer(asset: Path, target: Path) -> str:
    """How a new layer at ``target`` names ``asset``: a path relative to it, or a resolver's
    identifier as given (the resolver resolves it again from the new layer)."""
    if not _local(asset):
        return os.fspath(asset)
    rel = os.path.relpath(Path(asset).resolve(), Path(target).resolve().parent)
    return rel if rel.startswith(".") else f"./{rel}"


@contextlib.contextmanager
def editing(asset: str | os.PathLike, out: str | os.PathLike | None = None, *,
            dry_run: bool = False, compact: bool = False, inputs=()) -> Iterator[Edit]:
    """Open ``asset`` for editing; write on success (see module doc).

    In place, a crate (.usdc) layer is saved incrementally: USD appends the values that
    changed and leaves the old ones in the file, so repeated edits that change large
    arrays grow it. ``compact`` rewrites the whole layer instead (slower on big meshes).
    """
    asset = Path(asset)
    if out is None:
        real = _in_place_file(asset)  # a dry run refuses what the edit would
        if dry_run:
            stage = open_stage(asset)
            yield Edit(stage, asset, real, True, True, stage.GetRootLayer().ExportToString())
            return
        atomic.check_writable(real, what="asset")
        with atomic.locked(real):
            yield from _in_place(real, compact, shown=asset)
        return
    yield from _new_layer(asset, Path(out), dry_run, inputs)


def _in_place_file(asset: Path) -> Path:
    """The file an in-place edit of ``asset`` rewrites: the asset, or the local file USD's resolver
    resolves its identifier to (a search-path asset path); refused when there is none."""
    local = usdio.local_file(asset)
    if local is None:
        open_stage(asset)  # the one clear line for a missing asset
        raise UsageError("resolves to no local file (a file inside a package, or a resolver's identifier): "
                         "it cannot be edited in place", file=str(asset), hint="write a new layer with -o OUT")
    if local.lower().endswith(".usdz"):
        raise UsageError("is a .usdz package, which USD does not write: it cannot be edited in place",
                         file=str(asset), hint="write a new layer with -o OUT")
    if not os.path.isfile(local) or not os.access(local, os.R_OK):
        open_stage(asset)  # the one clear line for an odd or unreadable asset
    return Path(local)


def _in_place(asset: Path, compact: bool, shown: Path | None = None) -> Iterator[Edit]:
    """The in-place branch of :func:`editing`, run under the asset's edit lock (``shown``: the
    asset as the caller named it, for messages)."""
    shown = asset if shown is None else shown
    if compact:  # edit the asset's layer in memory, export it whole beside it, rename
        stage = open_stage(asset)
        edit = Edit(stage, asset, asset, True, False)
        yield edit
        atomic.export_layer(stage.GetRootLayer(), asset)
        edit.written = True
        return
    # edit a copy beside the asset and rename it over the asset: Save() of a crate file
    # appends only what changed (Export would rewrite every array), and relative asset
    # paths resolve the same from the same folder; messages about the copy name the asset
    with atomic.replacing(asset) as tmp, usdio.file_alias(tmp, shown):
        try:
            shutil.copyfile(asset, tmp)
        except (FileNotFoundError, PermissionError):
            open_stage(asset)  # the one clear line for a missing or unreadable asset
            raise
        stage = open_stage(tmp)
        edit = Edit(stage, asset, asset, True, False)
        yield edit
        if stage.GetRootLayer().dirty:
            _save(stage.GetRootLayer(), tmp, shown)
    edit.written = True


def _new_layer(asset: Path, target: Path, dry_run: bool, inputs) -> Iterator[Edit]:
    stage = open_stage(asset)
    if target.suffix.lower() not in USD_SUFFIXES[:3]:
        raise UsageError(f"output must end in {', '.join(USD_SUFFIXES[:3])}", file=str(target))
    if same_file(target, asset):
        raise UsageError("output is the asset itself; leave out -o to edit it in place", file=str(target))
    check_not_input(target, (stage, *inputs))
    if dry_run:
        edit = _over_layer(stage, asset, target, None, dry_run=True)
        edit.before = edit.layer.ExportToString()
        yield edit
        return
    # the new layer lives in a temporary file beside OUT from the start, so its
    # relative sublayer path resolves while we edit; it is renamed over OUT at the end
    with atomic.replacing(target) as tmp, usdio.file_alias(tmp, asset):  # messages name the asset
        edit = _over_layer(stage, asset, target, tmp, dry_run=False)
        yield edit
        _save(edit.layer, tmp, target, force=True)
        edit.written = True


def _save(layer, tmp: Path, shown: Path, *, force: bool = False) -> None:
    """Save ``layer`` (held at ``tmp``); failures name ``shown``, never the temporary file."""
    from usdsmile.core.progress import working

    try:
        with working(f"writing {shown.name}"):  # one C++ call: a ticker, shown only if it takes a while
            ok = layer.Save(force=force)
    except Exception as exc:  # noqa: BLE001 - Tf.ErrorException: a full disk, a size limit, ...
        raise OutputError(f"USD could not save the layer: {atomic.usd_reason(exc, tmp, shown)}",
                          file=str(shown)) from None
    if not ok:
        raise OutputError("USD could not save the layer", file=str(shown))


def _over_layer(stage, asset: Path, target: Path, tmp: Path | None, *, dry_run: bool) -> Edit:
    from pxr import Sdf, Usd

    if tmp is None:
        layer = Sdf.Layer.CreateAnonymous(target.suffix)
        sub = os.fspath(asset.resolve()) if _local(asset) else os.fspath(asset)
    else:
        tmp.unlink(missing_ok=True)
        layer = Sdf.Layer.CreateNew(os.fspath(tmp))
        if layer is None:
            raise OutputError("cannot create the output layer", file=str(target))
        sub = relative_sublayer(asset, target)
    root = stage.GetRootLayer()
    for key in STAGE_METADATA:
        if root.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, root.pseudoRoot.GetInfo(key))
    layer.subLayerPaths.append(sub)
    return Edit(Usd.Stage.Open(layer), asset, target, False, dry_run)


def beside(asset: str | os.PathLike, suffix: str) -> Path:
    """``<stem><suffix>`` beside the asset; for a file inside a package (``pkg.usdz[face.usda]``),
    beside the package (``pkg<suffix>``): where every command's default output goes."""
    from pxr import Ar

    text = os.fspath(asset)
    outer = Path(Ar.SplitPackageRelativePathOuter(text)[0] if Ar.IsPackageRelativePath(text) else text)
    return outer.with_name(f"{outer.stem}{suffix}")
