"""Rewriting a smile set replaces all of it: no stale smiling pose survives, in any layer."""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
from pxr import Sdf, Usd

from conftest import SAMPLES

from usdsmile.usd import rigwrite, usdio


def _rig_prim(stage):
    return next(p for p in stage.Traverse() if p.GetTypeName().startswith("SmileRig"))


def test_a_set_rewritten_without_its_smiling_pose_drops_the_old_one_here_and_below(tmp_path):
    base = tmp_path / "hero.usda"
    shutil.copy(SAMPLES / "hero.usda", base)
    stage = usdio.open_stage(base)
    rig = usdio.read_rig(stage)
    knowing = rig.smiles["knowing"]
    assert knowing.smiling is not None  # the sample stores its smiling pose
    changed = dataclasses.replace(knowing, parameters=knowing.parameters * 0.5, smiling=None)

    # over the asset, in a new layer (what transfer -o and measure -o write)
    over = Sdf.Layer.CreateNew(str(tmp_path / "over.usda"))
    over.subLayerPaths.append(str(base))
    top = Usd.Stage.Open(over)
    top.SetEditTarget(top.GetRootLayer())
    rigwrite.write_smile_set(_rig_prim(top), changed)
    top.GetRootLayer().Save()
    read = usdio.read_rig(usdio.open_stage(tmp_path / "over.usda")).smiles["knowing"]
    assert read.smiling is None
    np.testing.assert_array_equal(read.parameters, knowing.parameters * 0.5)

    # in place, in the asset's own layer
    rigwrite.write_smile_set(_rig_prim(stage), changed)
    stage.GetRootLayer().Save()
    assert usdio.read_rig(usdio.open_stage(base)).smiles["knowing"].smiling is None
