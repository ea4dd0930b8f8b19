"""The optional dependencies of the pictures (``pip install 'usdsmile[inspect]'``).

``pip install usdsmile`` is the light core (usd-core, numpy, scipy: author, measure,
transfer, validate, bake); drawing needs pyvista (VTK) and OpenImageIO, from the
``inspect`` extra. :func:`require_inspect` says so in one line before anything is drawn,
without importing either (finding them is enough).
"""

from __future__ import annotations

import importlib.util

from usdsmile.core.errors import MissingDependencyError

#: (module to import, distribution to install) that ``usdsmile inspect`` needs
INSPECT_MODULES: tuple[tuple[str, str], ...] = (("pyvista", "pyvista"), ("OpenImageIO", "OpenImageIO"))


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # ValueError: sys.modules[module] is None (blocked)
        return False


def missing_inspect() -> list[str]:
    """The distributions of the ``inspect`` extra that cannot be imported."""
    return [dist for module, dist in INSPECT_MODULES if not _installed(module)]


def require_inspect() -> None:
    """Raise :class:`MissingDependencyError` if pyvista or OpenImageIO is not installed."""
    missing = missing_inspect()
    if missing:
        raise MissingDependencyError(f"drawing needs {' and '.join(missing)}, which is not installed: "
                                     "pip install 'usdsmile[inspect]'")
