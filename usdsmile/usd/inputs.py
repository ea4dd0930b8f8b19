"""What a command may read: regular files only, the whole layer tree checked before USD opens it.

USD opens sublayers, references, payloads and value clips by itself, and a FIFO or a
device among them blocks ``Usd.Stage.Open`` forever (or reads without end). Before a
stage is opened, :func:`check_layer_tree` walks the asset's layer tree with
``Sdf.Layer.FindOrOpen`` -- the layers it opens are the ones the stage then reuses,
so nothing is read twice -- and refuses, with one line naming the layer that points
to it:

* any dependency that is not a regular file (FIFO, device, socket, folder);
* more than :data:`MAX_LAYERS` layers in one asset;
* a value-clip template that expands to more than :data:`MAX_CLIP_FILES` clip files
  (a template with a huge end time makes USD enumerate them all);
* more than :func:`max_input_bytes` bytes in all (``USDSMILE_MAX_INPUT_BYTES``, default
  ``usdsmile.core.limits.DEFAULT_MAX_INPUT_BYTES``), counted file by file before USD reads each one --
  every file is regular by then, so its size is what will be read.

What the bounds do not foresee, the command line's open-timeout guard ends
(``usdsmile.core.deadline``).

Dependencies that do not resolve to a local file (a studio resolver's identifiers,
missing files) are left to USD's asset resolver, which reports them as usual.
"""

from __future__ import annotations

import os
import stat

from usdsmile.core.errors import InputError
from usdsmile.core.limits import MAX_INPUT_BYTES_ENV, max_input_bytes

MAX_LAYERS = 10_000
MAX_CLIP_FILES = 100_000


class _Budget:
    """Bytes counted so far against :func:`max_input_bytes`."""

    def __init__(self, file: str):
        self.limit, self.used, self.file = max_input_bytes(), 0, file

    def add(self, path: str, referrer: str | None = None) -> None:
        try:
            self.used += os.stat(path).st_size
        except OSError:
            return
        if self.used > self.limit:
            where = f" (at {path}, used by {referrer})" if referrer else ""
            raise InputError(f"its layers hold more than {self.limit:,} bytes{where}; "
                             f"raise {MAX_INPUT_BYTES_ENV} if that is intended", file=self.file)


def check_regular(path: str, *, file: str, referrer: str | None = None) -> None:
    """Raise :class:`InputError` unless ``path`` is a regular file (after links)."""
    try:
        st = os.stat(path)
    except OSError:
        return  # missing: USD's resolver says so in its own words
    if stat.S_ISREG(st.st_mode):
        return
    kind = ("a folder" if stat.S_ISDIR(st.st_mode) else "a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode)
            else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
            else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
    where = f" (used by {referrer})" if referrer else ""
    raise InputError(f"{path} is {kind}, not a regular file{where}; usdsmile reads regular files only",
                     file=file)


def check_package(identifier: str, *, file: str, referrer: str | None = None) -> None:
    """For a path inside a package (``pkg.usdz[face.usda]``), :func:`check_regular` on the package
    file itself. Call it before USD's resolver sees ``identifier``: Ar opens the package to resolve
    inside it, and a FIFO there would block it."""
    from pxr import Ar

    if not Ar.IsPackageRelativePath(identifier):
        return
    outer = Ar.SplitPackageRelativePathOuter(identifier)[0]
    try:
        resolved = str(Ar.GetResolver().Resolve(outer)) or outer
    except Exception:  # noqa: BLE001 - unresolvable: USD reports it
        resolved = outer
    check_regular(resolved, file=file, referrer=referrer)


def _resolved(layer, asset_path: str, *, file: str, referrer: str) -> str | None:
    from pxr import Ar, Sdf

    if not asset_path:
        return None
    try:
        identifier = Sdf.ComputeAssetPathRelativeToLayer(layer, asset_path)
    except Exception:  # noqa: BLE001 - an unresolvable identifier is USD's to report
        return None
    check_package(identifier, file=file, referrer=referrer)
    try:
        resolved = str(Ar.GetResolver().Resolve(identifier))
    except Exception:  # noqa: BLE001 - an unresolvable identifier is USD's to report
        return None
    return resolved or None


def _prim_specs(layer):
    """Every prim spec of ``layer``, variants' prims included (iterative; asking a spec for its
    variant sets, not for its ``variantSetNames`` metadata, is what keeps it ~0.06 ms a face asset)."""
    todo = list(layer.rootPrims)
    while todo:
        spec = todo.pop()
        yield spec
        children = spec.nameChildren
        if children:
            todo.extend(children)
        if spec.variantSets:
            for vset in spec.variantSets.values():
                for variant in vset.variants.values():
                    todo.extend(variant.primSpec.nameChildren)


def _clip_paths(layer, file: str) -> list[str]:
    """The clip files named by ``layer``'s value-clip metadata (templates bounded)."""
    out: list[str] = []
    for prim in _prim_specs(layer):
        clips = prim.GetInfo("clips") if prim.HasInfo("clips") else None
        if not clips:
            continue
        for name, clip_set in dict(clips).items():
            for p in clip_set.get("assetPaths", ()):
                out.append(p.path)
            manifest = clip_set.get("manifestAssetPath")
            if manifest is not None:
                out.append(manifest.path)
            if "templateAssetPath" in clip_set:
                start = float(clip_set.get("templateStartTime", 0.0))
                end = float(clip_set.get("templateEndTime", 0.0))
                stride = float(clip_set.get("templateStride", 1.0))
                count = (end - start) / stride if stride > 0 else float("inf")
                if not count < MAX_CLIP_FILES:
                    raise InputError(f"value-clip template of clip set {name!r} expands to "
                                     f"{count:.3g} clip files (limit {MAX_CLIP_FILES:,})",
                                     file=file, prim=str(prim.path), attribute="clips")
    return out


def check_layer_tree(path: str, *, file: str) -> list:
    """Open ``path``'s layer tree layer by layer, checking every dependency (see module doc).

    Returns the opened layers: hold them while the stage is opened so USD reuses them.
    """
    from pxr import Sdf, Tf

    check_regular(path, file=file)
    budget = _Budget(file)
    budget.add(path)
    try:
        root = Sdf.Layer.FindOrOpen(path)
    except Tf.ErrorException:
        return []  # open_stage reports the root's own error in its words
    if root is None:
        return []
    layers, seen, todo = [root], {root.identifier}, [root]
    while todo:
        layer = todo.pop()
        shown = file if layer is root else (layer.realPath or layer.identifier)
        deps = [p for p in layer.GetCompositionAssetDependencies()] + _clip_paths(layer, shown)
        for dep in deps:
            resolved = _resolved(layer, dep, file=file, referrer=shown)
            if resolved is None or not os.path.exists(resolved):
                continue
            check_regular(resolved, file=file, referrer=shown)
            if resolved in seen or not os.path.splitext(resolved)[1].lower().startswith(".usd"):
                continue
            seen.add(resolved)
            budget.add(resolved, referrer=shown)
            if len(seen) > MAX_LAYERS:
                raise InputError(f"uses more than {MAX_LAYERS:,} layers", file=file)
            try:
                sub = Sdf.Layer.FindOrOpen(resolved)
            except Tf.ErrorException:
                continue  # USD reports a broken dependency when it composes
            if sub is not None and sub.identifier not in seen:
                seen.add(sub.identifier)
            if sub is not None:
                layers.append(sub)
                todo.append(sub)
    return layers
