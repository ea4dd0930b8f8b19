"""``usdsmile inspect FACE --html OUT.html``: one self-contained page around the glTF export.

The page holds everything it needs, so it opens from a mail attachment or a file share
with no network: three.js (the npm package vendored into ``web/node_modules`` at set-up
time by ``scripts/bootstrap.sh``; its ES modules inlined as ``data:`` URLs in an import
map, their relative imports rewritten to the map's names), the viewer
(``usdsmile/export/viewer.js``) and the GLB that :func:`usdsmile.export.export` writes, in
base64. The viewer's page API is documented in viewer.js and docs/export.md.
"""

from __future__ import annotations

import base64
import html
import json
import re
from pathlib import Path

from usdsmile.core.errors import MissingDependencyError

#: the three.js modules the viewer imports (bare names, as in viewer.js)
ENTRIES = {"three": "build/three.module.js",
           "three/addons/loaders/GLTFLoader.js": "examples/jsm/loaders/GLTFLoader.js",
           "three/addons/renderers/CSS2DRenderer.js": "examples/jsm/renderers/CSS2DRenderer.js"}
_IMPORT = re.compile(r"""^(\s*(?:import|export)\b[^;'"]*?\bfrom\s*|\s*import\s*)(['"])([^'"\n]+)\2""", re.M)
VIEW_SIZE = (520, 560)


def web_dir() -> Path:
    """``$USDSMILE_WEB_DIR``, else the checkout's ``web/`` (beside the package)."""
    from usdsmile.core import environment

    env = environment.get("USDSMILE_WEB_DIR")
    return Path(env) if env else Path(__file__).resolve().parents[2] / "web"


def three_root() -> Path:
    root = web_dir() / "node_modules" / "three"
    if not (root / ENTRIES["three"]).is_file():
        raise MissingDependencyError(f"three.js is not vendored in {root.parent} (the page inlines it): run "
                                     "scripts/bootstrap.sh, or `npm ci` in web/")
    return root


def _key(root: Path, file: Path) -> str:
    rel = file.relative_to(root).as_posix()
    return "three" if rel == ENTRIES["three"] else f"three/{rel}"


def _resolve(root: Path, importer: Path, spec: str) -> Path:
    if spec == "three":
        return root / ENTRIES["three"]
    if spec.startswith("three/addons/"):
        return root / "examples/jsm" / spec[len("three/addons/"):]
    if spec.startswith("."):
        return (importer.parent / spec).resolve()
    raise MissingDependencyError(f"{importer}: imports {spec!r}, which the page cannot inline")


def module_map(root: Path | None = None) -> dict[str, str]:
    """Bare module name -> source (imports rewritten to bare names) of every three.js module the
    viewer reaches from :data:`ENTRIES`."""
    root = (root or three_root()).resolve()
    todo = [root / rel for rel in ENTRIES.values()]
    out: dict[str, str] = {}
    while todo:
        file = todo.pop()
        key = _key(root, file)
        if key in out:
            continue
        text = file.read_text(encoding="utf-8")

        def rewrite(m, file=file):
            target = _resolve(root, file, m.group(3))
            todo.append(target)
            return f"{m.group(1)}{m.group(2)}{_key(root, target)}{m.group(2)}"

        out[key] = _IMPORT.sub(rewrite, text)
    for name, rel in ENTRIES.items():  # the viewer's names for its entries
        out.setdefault(name, out[_key(root, root / rel)])
    return out


def import_map(modules: dict[str, str]) -> str:
    imports = {k: "data:text/javascript;base64," + base64.b64encode(v.encode("utf-8")).decode("ascii")
               for k, v in modules.items()}
    return json.dumps({"imports": imports}, separators=(",", ":"))


_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; font: 14px system-ui, sans-serif; background: #16181c; color: #e8e8e8; }}
header {{ padding: 8px 12px; display: flex; flex-wrap: wrap; gap: 14px; align-items: center; }}
#sliders {{ display: flex; flex-wrap: wrap; gap: 12px; }}
.slider span {{ margin-right: 6px; }}
main {{ display: flex; gap: 8px; padding: 0 8px; }}
.view {{ position: relative; width: {w}px; height: {h}px; }}
.view canvas {{ display: block; }}
.view .caption {{ position: absolute; left: 8px; top: 6px; z-index: 2; opacity: .8; }}
.labels {{ position: absolute; left: 0; top: 0; pointer-events: none; }}
.label {{ font-size: 11px; color: #ffd0d0; text-shadow: 0 0 3px #000; }}
#status {{ padding: 4px 12px; opacity: .7; }}
</style>
<script type="importmap">{importmap}</script>
<script type="application/json" id="usdsmile-config">{config}</script>
<script type="application/octet-stream" id="usdsmile-glb">{glb}</script>
</head><body>
<header><strong>{title}</strong><span id="sliders"></span>
<label><input type="checkbox" id="toggle-marker" checked> key points</label>
<label><input type="checkbox" id="toggle-label" checked> labels</label>
<label><input type="checkbox" id="toggle-pose" checked> head turn</label>
<button id="play">play baked clip</button></header>
<main><div class="view" id="view-neutral"><span class="caption">neutral</span></div>
<div class="view" id="view-smiling"><span class="caption">smiling</span></div></main>
<div id="status">{status}</div>
<script type="module">{viewer}</script>
</body></html>
"""


def page(glb: bytes, *, title: str, status: str = "") -> str:
    """The HTML text of the page showing ``glb`` (bytes of a usdsmile export)."""
    viewer = (Path(__file__).with_name("viewer.js")).read_text(encoding="utf-8")
    w, h = VIEW_SIZE
    return _PAGE.format(title=html.escape(title), w=w, h=h, importmap=import_map(module_map()),
                        config=json.dumps({"width": w, "height": h}),
                        glb=base64.b64encode(glb).decode("ascii"), status=html.escape(status),
                        viewer=viewer.replace("</script", "<\\/script"))
