"""Validation of the rig's anatomy: the jaw pivot."""

from __future__ import annotations

from typing import Iterator

import numpy as np

from usdsmile.core.model import PAPER_LABELS
from usdsmile.mesh import jaw
from usdsmile.validate.findings import Finding
from usdsmile.validate.rules.base import RigRule


class JawPivot(RigRule):
    name = "jaw-pivot"
    category = "geometry"
    description = "an authored jawPivot is a finite point behind the lips and below the eyes (no hinge inside out)"

    def check_rig(self, asset, rig) -> Iterator[Finding]:
        attr = rig.prim.GetAttribute("jawPivot")
        if not attr or not attr.HasAuthoredValue():
            return
        value = attr.Get()
        try:
            pivot = np.asarray(value, dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            yield self.finding(asset, "jaw pivot is not a 3-vector", prim=rig.path, attribute="jawPivot")
            return
        kp = {l: rig.get(l) for l in PAPER_LABELS if rig.get(l) is not None}
        why = jaw.pivot_problem(pivot, kp)
        if why:
            yield self.finding(asset, f"jaw pivot {why}", prim=rig.path, attribute="jawPivot",
                               hint="re-author the rig (usdsmile author fits it) or remove the attribute")
