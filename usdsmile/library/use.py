"""The library on any rigged face: ``transfer --library``, ``bake --library``, ``inspect --library``.

A library set is transferred like any other face's set (:func:`usdsmile.transfer.transfer_set`:
the ``fapu`` parameters applied to the face's own neutral key points), from the library's rig
(:func:`usdsmile.library.rig`). ``--library`` on bake and inspect takes every type named by
``--smile`` from the library, even where the face has its own set of that name; without the
flag a face that lacks the set is refused as before (the message names the flag).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from usdsmile.core.model import FaceRig, SmileSet


def names_for(smile: str) -> list[str]:
    """The library types ``smile`` names: ``all``, one name, or bake's ``TYPE:A-B,...`` sequence."""
    from usdsmile import library
    from usdsmile.core import timing

    if smile == "all":
        return list(library.types())
    return list(dict.fromkeys(library.resolve(name) for name, _ in timing.parse_smiles(smile)))


def match_face(face: str | os.PathLike, smile: str, rig: str | None = None):
    """``catalogue --match``: (FACE's rig, the set's name, the library types nearest first)."""
    from usdsmile import library
    from usdsmile.core import catalogue
    from usdsmile.library import match
    from usdsmile.usd import usdio

    face_rig = usdio.read_rig(usdio.open_stage(face), rig).with_(file=str(face))
    name = catalogue.select(smile, face_rig.smiles, file=str(face), prim=face_rig.path)
    return face_rig, name, match.rank(face_rig, face_rig.smiles[name], library.rig())


def library_sets(dst: FaceRig, names) -> dict[str, SmileSet]:
    """The library's sets ``names`` expressed on ``dst`` (provenance ``transferred``)."""
    from usdsmile import library
    from usdsmile.transfer import transfer_set

    src = library.rig()
    return {n: transfer_set(src, dst, n, source_label=library.source_label()) for n in names}


def with_library(rig: FaceRig, smile: str) -> FaceRig:
    """``rig`` with the library's sets of the types ``smile`` names (replacing its own)."""
    return rig.with_(smiles={**rig.smiles, **library_sets(rig, names_for(smile))})


@contextlib.contextmanager
def library_layer(face: str | os.PathLike, smile: str | None, rig: str | None = None):
    """A temporary layer over ``face`` carrying the library's sets ``smile`` names (no mesh shapes):
    yields its path, named like ``face`` so pictures caption it as the face; removed afterwards."""
    from usdsmile.core.errors import UsageError
    from usdsmile.transfer import transfer

    if smile is None:
        raise UsageError("--library needs --smile TYPE (or all)")
    names = names_for(smile)
    with tempfile.TemporaryDirectory(prefix="usdsmile-library-") as tmp:
        out = Path(tmp) / Path(os.fspath(face)).name
        if out.suffix.lower() not in (".usda", ".usdc", ".usd"):
            out = out.with_suffix(".usda")
        result = transfer(None, face, names, library=True, out=out, mesh=False, dst_rig=rig)
        _keep_only(out, result.target_rig, names)
        yield out


def _keep_only(path: Path, rig_path: str, names) -> None:
    """Hide the face's own sets in the temporary layer: only the library's are drawn."""
    from pxr import Usd

    from usdsmile.usd import rigwrite
    from usdsmile.usd.versions import smile_set_schemas

    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath(rig_path)
    for name in list(smile_set_schemas(prim)):
        if name not in names:
            rigwrite.remove_smile_set(prim, name)
    stage.GetRootLayer().Save()
