"""Validation of the rig's anatomy: the jaw pivot."""

from __future__ import annotations

from typing import Iterator

from usdsmile.core.model import PAPER_LABELS
from usdsmile.mesh import jaw
from usdsmile.usd.tokens import Rig as R
from usdsmile.validate.findings import Finding
from usdsmile.validate.rules.base import RigRule


class JawPivot(RigRule):
    name = "jaw-pivot"
    category = "geometry"
    description = "an authored jawPivot is a finite point behind the lips and below the eyes (no hinge inside out)"

    def check_rig(self, asset, rig) -> Iterator[Finding]:
        for problem in rig.problems(R.JAW_PIVOT):
            yield self.finding(asset, f"jaw pivot {problem.message}", prim=rig.path, attribute=R.JAW_PIVOT)
        pivot = rig.model.jaw_pivot
        if pivot is None:
            return
        kp = {l: rig.get(l) for l in PAPER_LABELS if rig.get(l) is not None}
        why = jaw.pivot_problem(pivot, kp)
        if why:
            yield self.finding(asset, f"jaw pivot {why}", prim=rig.path, attribute=R.JAW_PIVOT,
                               hint="re-author the rig (usdsmile author fits it) or remove the attribute")
