"""Smiles outside USD: ``usdsmile export`` (glTF 2.0 morph targets) and ``inspect --html``.

* :func:`export` writes a face asset's rig as a GLB: every mesh of the rig, one morph target
  per smile, the key points as nodes, the head rotation as node animations and, with
  ``bake``, the bake's clip (:mod:`usdsmile.export.gather` reads, :mod:`usdsmile.export.gltfio`
  writes through pygltflib).
* :func:`read_glb` / :func:`point_offsets` read such a file back (morph targets -> offsets,
  in glTF's space or the mesh's USD space).
* :func:`write_html` writes the self-contained page (:mod:`usdsmile.export.page`).
* :func:`usdsmile.export.validator.check` runs the Khronos glTF validator (npm) on a file.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from usdsmile.core.errors import UsageError
from usdsmile.export.gltfio import point_offsets, read_glb  # noqa: F401 (the package's API)


@dataclass
class ExportResult:
    asset: str
    rig: str
    written: str | None
    bytes: int
    smiles: list[str]
    sources: dict
    meshes: dict = field(default_factory=dict)  # prim -> {"vertices", "triangles", "targets", "mode"}
    animations: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def to_json(self) -> dict:
        return {"asset": self.asset, "rig": self.rig, "written": self.written, "bytes": self.bytes,
                "smiles": self.smiles, "sources": self.sources, "meshes": self.meshes,
                "animations": self.animations, "seconds": round(self.seconds, 3)}


def _frames(bake):
    from usdsmile.core import timing

    if bake is None:
        return None
    if isinstance(bake, str):
        return timing.parse_frames(bake)
    return timing.check_range(*bake, what="--bake")


def _check_output(out, suffix: str, face) -> Path:
    from usdsmile.usd.edit import check_output

    out = Path(out)
    if out.suffix.lower() != suffix:
        raise UsageError(f"the output must be a {suffix} file, got {out.name!r}", file=str(out))
    check_output(out, face)
    return out


def scene_of(face, *, smile=None, bake=None, fps: float = 24.0, rig=None, cache_dir=None, default_bake=None):
    """The :class:`usdsmile.export.gather.Scene` of ``face`` (its stage is only read).
    ``default_bake``: the clip's frames when ``bake`` is None and the rig has smiles."""
    from usdsmile.core import timing
    from usdsmile.export import gather
    from usdsmile.usd import usdio

    frames, fps = _frames(bake), timing.check_fps(fps)
    stage = usdio.open_stage(face)
    face_rig = usdio.read_rig(stage, rig).with_(file=str(face))
    if frames is None and default_bake is not None and gather.select_smiles(face_rig, smile):
        frames = default_bake
    return gather.gather(stage, face_rig, smile, bake=frames, fps=fps, cache_dir=cache_dir)


def _result(scene, written, size, t0) -> ExportResult:
    meshes = {p.prim: {"mode": p.mode, "vertices": int(len(p.positions)), "triangles": int(len(p.indices) // 3),
                       "targets": list(p.targets), "uvs": p.uvs is not None} for p in scene.parts}
    animations = list(scene.smiles) + ([scene.clip.name] if scene.clip is not None else [])
    return ExportResult(scene.asset, scene.rig, written, size, list(scene.smiles), dict(scene.sources), meshes,
                        animations, time.perf_counter() - t0)


def export(face: str | os.PathLike, out: str | os.PathLike, *, smile: str | None = None, bake=None,
           fps: float = 24.0, rig: str | None = None, cache_dir=None) -> ExportResult:
    """``usdsmile export``: write ``face``'s rig to the GLB ``out``. ``smile``: a type, ``all``
    (default) or a bake sequence; ``bake``: ``"A:B"`` or (A, B) frames of a baked clip."""
    from usdsmile.export import gltfio

    t0 = time.perf_counter()
    out = _check_output(out, ".glb", face)
    scene = scene_of(face, smile=smile, bake=bake, fps=fps, rig=rig, cache_dir=cache_dir)
    size = gltfio.write_glb(scene, out)
    return _result(scene, str(out), size, t0)


def write_html(face: str | os.PathLike, out: str | os.PathLike, *, smile: str | None = None, bake=None,
               fps: float = 24.0, rig: str | None = None, cache_dir=None) -> ExportResult:
    """``usdsmile inspect FACE --html OUT``: the self-contained page of ``face``'s export. Without
    ``bake``, the clip is the bake's default (frames 1:48) when the rig has smiles."""
    from usdsmile.core import atomic
    from usdsmile.export import gltfio, page

    t0 = time.perf_counter()
    out = _check_output(out, ".html", face)
    page.three_root()  # before any work: say at once if three.js is not vendored
    scene = scene_of(face, smile=smile, bake=bake, fps=fps, rig=rig, cache_dir=cache_dir, default_bake=(1, 48))
    chunks = gltfio.build(scene).save_to_bytes()
    glb = b"".join(chunks)
    status = (f"{scene.asset} ({scene.rig}): {len(scene.parts)} meshes, smiles "
              f"{', '.join(scene.smiles) or 'none'}")
    text = page.page(glb, title=f"usdsmile: {Path(str(face)).name}", status=status)
    atomic.write_text(out, text)
    return _result(scene, str(out), len(text.encode("utf-8")), t0)
