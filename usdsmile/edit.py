"""Editing a face asset without losing anything.

:func:`editing` opens an asset for changes and, when the block succeeds, writes
either the asset's own root layer in place (atomically: temporary file beside
it, then rename) or, with ``out``, a new layer that sublayers the asset and
holds only the changes (the asset untouched). ``dry_run`` writes nothing.
Nothing is written if the block raises.
"""

from __future__ import annotations

import contextlib
import difflib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from . import atomic
from .errors import UsageError
from .usdio import USD_SUFFIXES, open_stage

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
    notes: list[str] = field(default_factory=list)

    def diff(self, context: int = 0, limit: int = 80) -> list[str]:
        """A unified diff of the edited layer (for ``--dry-run``)."""
        after = self.stage.GetEditTarget().GetLayer().ExportToString()
        lines = list(difflib.unified_diff(self.before.splitlines(), after.splitlines(),
                                          str(self.target), str(self.target), n=context, lineterm=""))
        return lines[:limit] + ([f"... ({len(lines) - limit} more lines)"] if len(lines) > limit else [])


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.abspath(a) == os.path.abspath(b)


@contextlib.contextmanager
def editing(asset: str | os.PathLike, out: str | os.PathLike | None = None, *,
            dry_run: bool = False) -> Iterator[Edit]:
    """Open ``asset`` for editing; write on success (see module doc)."""
    from pxr import Sdf

    asset = Path(asset)
    stage = open_stage(asset)
    if out is None:
        target = asset
        if not dry_run:
            atomic.check_writable(asset, what="asset")
        layer = stage.GetRootLayer()
        edit = Edit(stage, asset, target, True, dry_run, layer.ExportToString())
    else:
        target = Path(out)
        if target.suffix.lower() not in USD_SUFFIXES[:3]:
            raise UsageError(f"output must end in {', '.join(USD_SUFFIXES[:3])}", file=str(target))
        if same_file(target, asset):
            raise UsageError("output is the asset itself; leave out -o to edit it in place", file=str(target))
        if not dry_run:
            atomic.check_writable(target)
        layer = Sdf.Layer.CreateAnonymous(target.suffix)
        root = stage.GetRootLayer()
        _copy_metadata(root, layer)
        layer.subLayerPaths.append(os.fspath(asset.resolve()))
        from pxr import Usd

        stage = Usd.Stage.Open(layer)
        edit = Edit(stage, asset, target, False, dry_run, layer.ExportToString())
    yield edit
    if dry_run:
        return
    layer = edit.stage.GetEditTarget().GetLayer()
    if not edit.in_place:
        rel = os.path.relpath(asset.resolve(), target.resolve().parent)
        layer.subLayerPaths[0] = rel if rel.startswith(".") else f"./{rel}"
    atomic.export_layer(layer, target)
    edit.written = True


def _copy_metadata(src, dst) -> None:
    pseudo_src, pseudo_dst = src.pseudoRoot, dst.pseudoRoot
    for key in STAGE_METADATA:
        if pseudo_src.HasInfo(key):
            pseudo_dst.SetInfo(key, pseudo_src.GetInfo(key))
