"""Put one face's smile on another: key points by the smile parameters, the whole mesh
by the shared deformation (:mod:`usdsmile.mesh.shapes`).

SRC's parameter set for a smile type is applied to DST's neutral key points; DST
may differ in proportions, topology, units, up-axis and placement, since the
parameters are unit-free numbers in each face's own frame. DST receives the set
(provenance "transferred"), its smiling key points, and a BlendShape of its mesh.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from usdsmile import __version__
from usdsmile.core import catalogue, params
from usdsmile.core.errors import AssetError, UsageError
from usdsmile.core.model import FaceRig, Provenance, SmileSet
from usdsmile.measure import now_iso
from usdsmile.mesh import shapes
from usdsmile.usd import basis, rigwrite, usdio
from usdsmile.usd import skel as skelio
from usdsmile.usd.edit import editing, same_file
from usdsmile.usd.attachments import AttachedShapes, jaw_motion


@dataclass
class TransferResult:
    source: str
    target: str
    written: str | None
    sets: list[SmileSet] = field(default_factory=list)
    shapes: dict[str, int] = field(default_factory=dict)  # smile -> moving points
    attached: dict[str, dict[str, int]] = field(default_factory=dict)  # smile -> attached mesh -> moving
    diff: list[str] = field(default_factory=list)
    source_rig: str = ""
    target_rig: str = ""
    dry_run: bool = False

    def to_json(self) -> dict:
        return {
            "source": self.source, "target": self.target, "written": self.written, "dry_run": self.dry_run,
            "source_rig": self.source_rig, "target_rig": self.target_rig,
            "smiles": [{"name": s.name, "mode": s.mode, "keypoints": len(s.labels),
                        "rotation": [float(x) for x in s.rotation],
                        "paper_fallbacks": list(s.paper_fallbacks),
                        "moving_points": self.shapes.get(s.name),
                        "attached_moving_points": self.attached.get(s.name, {})} for s in self.sets],
        }


def transfer_set(src: FaceRig, dst: FaceRig, name: str, *, mode: str | None = None,
                 common: bool = False, source_label: str | None = None) -> SmileSet:
    """The set ``name`` of ``src`` expressed on ``dst`` (pure: no USD)."""
    smile = src.smiles[name]
    labels = params.align(smile.labels, dst.labels, common=common)
    keep = [smile.labels.index(l) for l in labels]
    parameters, fallbacks, use_mode = smile.parameters[keep], smile.paper_fallbacks, smile.mode
    if mode and mode != smile.mode:  # re-measure on SRC in the asked mode
        src_smiling = shapes.smiling_positions(src, smile)
        m = params.measure(labels, src.neutral(labels), np.array([src_smiling[l] for l in labels]), mode=mode)
        parameters, fallbacks, use_mode = m.parameters, m.paper_fallbacks, mode
    fallbacks = tuple(f for f in fallbacks if f.rpartition(".")[0] in labels)
    if use_mode == "paper":  # DST's own near-zero coordinates fall back too
        parameters, fallbacks = params.with_target_fallbacks(labels, src.neutral(labels), parameters,
                                                             fallbacks, dst.neutral(labels))
    smiling = params.apply(labels, dst.neutral(labels), parameters, mode=use_mode, paper_fallbacks=fallbacks)
    src_where = source_label or f"{src.file}:{src.path}"
    return SmileSet(
        name=name, labels=labels, parameters=parameters, mode=use_mode, rotation=smile.rotation.copy(),
        rotation_order=smile.rotation_order, paper_fallbacks=fallbacks, smiling=smiling,
        provenance=Provenance("transferred", f"{src_where}:{name}", now_iso(), f"usdsmile {__version__}",
                              f"transferred in {use_mode} mode; originally {smile.provenance.method}"
                              + (f" from {smile.provenance.source}" if smile.provenance.source else "")),
    )


def _same(dst_path) -> UsageError:
    return UsageError("SRC and DST are the same file; a transfer needs two faces", file=str(dst_path),
                      hint="two characters of one stage: name them with --src-rig and --dst-rig")


def transfer(src_path: str | os.PathLike, dst_path: str | os.PathLike, smile: str, *,
             mode: str | None = None, out: str | os.PathLike | None = None, dry_run: bool = False,
             common: bool = False, mesh: bool = True, cache_dir=None, compact: bool = False,
             src_rig: str | None = None, dst_rig: str | None = None, library: bool = False) -> TransferResult:
    """``usdsmile transfer``: see the module doc. ``smile`` may be ``"all"`` (or a list of names).
    ``src_rig`` and ``dst_rig`` name the rigs in stages that have several (a shot); with both,
    SRC and DST may be one stage (from one character to another). ``library`` (or ``src_path``
    None): the smile comes from the smile library (:mod:`usdsmile.library`), not from SRC."""
    dst_path = Path(dst_path)
    if library or src_path is None:
        from usdsmile import library as smile_library

        if src_rig:
            raise UsageError("--src-rig names SRC's rig: the smile library has one")
        src, src_stage, src_label, one_stage = smile_library.rig(), None, smile_library.source_label(), False
    else:
        src_path = Path(src_path)
        one_stage = same_file(src_path, dst_path)
        if one_stage and not (src_rig and dst_rig):
            raise _same(dst_path)
        src_stage = usdio.open_stage(src_path)
        src = usdio.read_rig(src_stage, src_rig, flag="--src-rig")
        src_label = f"{src_path}:{src.path}"
        if not src.smiles:
            raise AssetError("has no smile sets to transfer", file=str(src_path), prim=src.path)
    where = {"file": str(src_path) if src_stage is not None else src.file, "prim": src.path}
    asked = [smile] if isinstance(smile, str) else list(smile)
    names = sorted(src.smiles) if asked == ["all"] else list(dict.fromkeys(
        catalogue.select(n, src.smiles, **where) for n in asked))
    result = TransferResult(str(src_path) if src_stage is not None else src_label, str(dst_path), None, source_rig=src.path,
                            dry_run=dry_run)
    with editing(dst_path, out, dry_run=dry_run, compact=compact, inputs=(src_stage,) if src_stage is not None else ()) as edit:
        dst = usdio.read_rig(edit.stage, dst_rig, editable=True, flag="--dst-rig")
        dst = dst.with_(file=str(dst_path))
        result.target_rig = dst.path
        if one_stage and dst.path == src.path:
            raise _same(dst_path)
        rig_prim = edit.stage.GetPrimAtPath(dst.path)
        face_basis = None
        if mesh:
            face_basis, _ = basis.asset_basis(edit.stage, dst, cache_dir=cache_dir)
            size = shapes.face_size(dst)
            attached = AttachedShapes(edit.stage, dst)
        for name in names:
            moved = transfer_set(src, dst, name, mode=mode, common=common, source_label=src_label)
            rigwrite.write_smile_set(rig_prim, moved)
            result.sets.append(moved)
            if mesh:
                offsets = shapes.mesh_offsets(dst, moved, face_basis)
                _, result.shapes[name] = skelio.write_blend_shape(edit.stage, dst.mesh, name, offsets, size)
                result.attached[name] = attached.write(name, offsets, size, jaw_motion(dst, moved, face_basis))
        if dry_run:
            result.diff = edit.diff()
    result.written = None if dry_run else str(edit.target)
    if face_basis is not None and edit.written and edit.in_place:
        basis.remember_basis(dst_path, dst, face_basis.key, cache_dir=cache_dir)  # the mesh is unchanged
    return result
