"""The base classes of the validation rules: a stable name, a category, a severity.
"""

from __future__ import annotations

from typing import ClassVar, Iterator

from usdsmile.core.model import SmileSet
from usdsmile.validate.asset import Asset, RigFacts
from usdsmile.validate.findings import Finding


class Rule:
    """Base of every rule: a stable ``name``, a ``category``, a ``severity``, a ``description``."""

    name: ClassVar[str] = ""
    category: ClassVar[str] = ""
    severity: ClassVar[str] = "error"
    description: ClassVar[str] = ""

    def __init_subclass__(cls, name: str = "", category: str = "", severity: str = "",
                          description: str = "", **kw) -> None:
        """``class X(Rule, name=..., category=..., description=...)``: the rule's stable metadata."""
        super().__init_subclass__(**kw)
        for key, value in (("name", name), ("category", category), ("severity", severity),
                           ("description", description)):
            if value:
                setattr(cls, key, value)

    def check(self, asset: Asset) -> Iterator[Finding]:  # pragma: no cover - abstract
        raise NotImplementedError

    def finding(self, asset: Asset, message: str, *, prim: str | None = None,
                attribute: str | None = None, hint: str | None = None,
                severity: str | None = None) -> Finding:
        return Finding(self.name, severity or self.severity, asset.file, message, prim, attribute, hint)

    @classmethod
    def info(cls) -> dict:
        return {"name": cls.name, "category": cls.category, "severity": cls.severity,
                "description": cls.description}


class RigRule(Rule):
    def check(self, asset: Asset) -> Iterator[Finding]:
        for rig in asset.rigs:
            yield from self.check_rig(asset, rig)

    def check_rig(self, asset: Asset, rig: RigFacts) -> Iterator[Finding]:  # pragma: no cover
        raise NotImplementedError


class SetRule(Rule):
    def check(self, asset: Asset) -> Iterator[Finding]:
        for rig in asset.rigs:
            for s in rig.sets:
                yield from self.check_set(asset, rig, s)

    def check_set(self, asset: Asset, rig: RigFacts, s: SmileSet) -> Iterator[Finding]:  # pragma: no cover
        raise NotImplementedError
