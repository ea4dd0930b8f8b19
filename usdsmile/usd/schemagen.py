"""Regenerate (or check) ``schema/generatedSchema.usda`` and ``schema/plugInfo.json``.

``python -m usdsmile.usd.schemagen`` runs OpenUSD's ``usdGenSchema`` on
``schema/schema.usda`` and resolves the ``@PLUG_INFO_*@`` placeholders of the
generated ``plugInfo.json`` (Root and ResourcePath are the schema folder itself,
there is no library), so that ``schema/`` is a loadable plugin folder.
``--check`` regenerates into a temporary folder and fails on any difference.
usdGenSchema needs jinja2 (a test/dev dependency).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

GENERATED = ("generatedSchema.usda", "plugInfo.json")
PLACEHOLDERS = {
    "@PLUG_INFO_ROOT@": ".",
    "@PLUG_INFO_RESOURCE_PATH@": ".",
    "@PLUG_INFO_LIBRARY_PATH@": "",
}


def source_dir() -> Path:
    from usdsmile.usd.plugin import schema_path

    return schema_path()


def _resolve_placeholders(plug_info: Path) -> None:
    text = plug_info.read_text()
    for key, value in PLACEHOLDERS.items():
        text = text.replace(key, value)
    json.loads("\n".join(l for l in text.splitlines() if not l.lstrip().startswith("#")))
    plug_info.write_text(text)


def _first_sentence(doc: str) -> str:
    """usdGenSchema's brief of a doc: its first sentence (ending at ". " or ".\\n"), with its full stop."""
    import re

    text = re.split(r"\. |\.\n", doc, maxsplit=1)[0].strip()
    return text if text.endswith(".") else text + "."


def _restore_namespaced_briefs(source: Path, generated: Path) -> None:
    """Give the namespaced properties of multiple-apply API schemas (``provenance:created``) the
    userDocBrief usdGenSchema drops: it looks them up by their last name component only."""
    from pxr import Sdf

    src, gen = Sdf.Layer.FindOrOpen(str(source)), Sdf.Layer.FindOrOpen(str(generated))
    changed = False
    for cls in src.rootPrims:
        data = cls.customData
        if data.get("apiSchemaType") != "multipleApply":
            continue
        target = gen.GetPrimAtPath(f"/{cls.name}")
        for prop in cls.properties:
            if ":" not in prop.name or not prop.documentation:
                continue
            spec = target.properties.get(f"{data['propertyNamespacePrefix']}:__INSTANCE_NAME__:{prop.name}")
            if spec is not None and "userDocBrief" not in spec.customData:
                spec.customData = {**spec.customData, "userDocBrief": _first_sentence(prop.documentation)}
                changed = True
    if changed:
        gen.Save()


def generate(schema_dir: Path, out_dir: Path) -> list[Path]:
    """Run usdGenSchema on ``schema_dir/schema.usda`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        shutil.copy(schema_dir / "schema.usda", work / "schema.usda")
        proc = subprocess.run(
            [sys.executable, "-m", "pxr.Usd.usdGenSchema", "--quiet", "schema.usda", "."],
            cwd=work, capture_output=True, text=True,
        )
        if proc.returncode != 0 or not (work / "plugInfo.json").is_file():
            raise RuntimeError(f"usdGenSchema failed:\n{proc.stderr or proc.stdout}")
        _resolve_placeholders(work / "plugInfo.json")
        _restore_namespaced_briefs(work / "schema.usda", work / "generatedSchema.usda")
        written = []
        for name in GENERATED:
            shutil.copy(work / name, out_dir / name)
            written.append(out_dir / name)
    return written


def check(schema_dir: Path) -> list[str]:
    """Names of the committed generated files that differ from a fresh run."""
    with tempfile.TemporaryDirectory() as tmp:
        generate(schema_dir, Path(tmp))
        return [n for n in GENERATED
                if (Path(tmp) / n).read_text() != (schema_dir / n).read_text()]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m usdsmile.usd.schemagen", description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail if the committed files are stale")
    parser.add_argument("--schema-dir", type=Path, default=None)
    args = parser.parse_args(argv)
    schema_dir = args.schema_dir or source_dir()
    if args.check:
        stale = check(schema_dir)
        for name in stale:
            print(f"stale: {schema_dir / name} (run python -m usdsmile.usd.schemagen)", file=sys.stderr)
        return 1 if stale else 0
    for path in generate(schema_dir, schema_dir):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
