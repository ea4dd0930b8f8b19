"""What validation reports: findings per rule, results per asset and per run."""

from __future__ import annotations

from dataclasses import dataclass, field

from usdsmile.core.errors import where

SEVERITIES = ("error", "warning")
CATEGORIES = ("file", "schema", "geometry", "smile", "stage")

# --------------------------------------------------------------------------- findings


@dataclass(frozen=True)
class Finding:
    """One thing a rule found wrong with an asset."""

    rule: str
    severity: str  # "error" | "warning"
    file: str
    message: str
    prim: str | None = None
    attribute: str | None = None
    hint: str | None = None

    @property
    def location(self) -> str:
        return where(self.file, self.prim, self.attribute)

    def text(self) -> str:
        """``SEVERITY [rule] FILE:<prim>.attribute: message (fix: hint) (fails 'rule')``."""
        out = f"{self.severity} [{self.rule}] {self.location}: {self.message}"
        if self.hint:
            out += f" (fix: {self.hint})"
        return out

    def __str__(self) -> str:
        return f"{self.location}: {self.message} (fails '{self.rule}')"

    def to_json(self) -> dict:
        return {"rule": self.rule, "severity": self.severity, "prim": self.prim,
                "attribute": self.attribute, "message": self.message, "hint": self.hint}


@dataclass
class AssetResult:
    """The findings of one asset (file) and the rules that ran on it."""

    file: str
    findings: list[Finding] = field(default_factory=list)
    rules: tuple[str, ...] = ()
    readable: bool = True

    @property
    def errors(self) -> int:
        return sum(1 for f in self.findings if f.severity == "error")

    @property
    def warnings(self) -> int:
        return sum(1 for f in self.findings if f.severity == "warning")

    def passed(self, strict: bool = False) -> bool:
        return self.errors == 0 and (not strict or self.warnings == 0)


@dataclass
class Result:
    """A whole run: one :class:`AssetResult` per asset, in a stable (sorted) order."""

    assets: list[AssetResult]
    rules: tuple[str, ...]
    strict: bool = False

    @property
    def findings(self) -> list[Finding]:
        return [f for a in self.assets for f in a.findings]

    @property
    def errors(self) -> int:
        return sum(a.errors for a in self.assets)

    @property
    def warnings(self) -> int:
        return sum(a.warnings for a in self.assets)

    @property
    def failed(self) -> int:
        return sum(1 for a in self.assets if not a.passed(self.strict))

    @property
    def ok(self) -> bool:
        return self.failed == 0

    @property
    def exit_code(self) -> int:
        return 0 if self.ok else 1


