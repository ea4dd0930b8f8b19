"""Every user-facing error message the code can raise, as templates (for docs/errors.md).

A template is the message's literal text with each f-string field written ``…``.
"""

from __future__ import annotations

import ast
from pathlib import Path

ERRORS = {"UsdSmileError": 1, "UsageError": 2, "InputError": 1, "AssetError": 1, "KeyPointError": 1,
          "DegenerateFaceError": 1, "SmileNameError": 1, "OutputError": 1,
          "MissingDependencyError": 1}
ROOT = Path(__file__).resolve().parent.parent


def _template(node) -> str | None:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        return "".join(v.value if isinstance(v, ast.Constant) else "…" for v in node.values)
    return None  # built from other messages


def raised_messages(package: Path = ROOT / "usdsmile") -> dict[str, set[tuple[str, str]]]:
    """template -> {(error class, module:line)}."""
    found: dict[str, set[tuple[str, str]]] = {}
    for path in sorted(package.rglob("*.py")):
        # every construction of an error class: raised at once, or returned/recorded
        # (usdio's tolerant reader records the errors its strict mode raises)
        for node in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(node, ast.Call) and node.args):
                continue
            func = node.func
            name = getattr(func, "id", None) or getattr(func, "attr", None)
            if name not in ERRORS:
                continue
            text = _template(node.args[0])
            if text is not None:
                where = f"{path.relative_to(ROOT)}:{node.lineno}"
                found.setdefault(" ".join(text.split()), set()).add((name, where))
    return found


def documented_messages(doc: Path = ROOT / "docs" / "errors.md") -> dict[str, tuple[str, str, str]]:
    """template -> (error column, cause, fix) from the tables of docs/errors.md."""
    rows = {}
    for line in doc.read_text().splitlines():
        if not line.startswith("| `"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        if len(cells) != 4:
            continue
        rows[cells[0].strip("`").replace("\\|", "|")] = tuple(cells[1:])
    return rows
