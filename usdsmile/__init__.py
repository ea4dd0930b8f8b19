"""usdsmile: numerical, portable, checkable smiles for OpenUSD face assets.

Importing the package registers the usdSmile codeless schema with OpenUSD's
plugin registry (before anything builds the schema registry) and nothing
heavier: pyvista, VTK and OpenImageIO load only in the commands that draw.
"""

from __future__ import annotations

__version__ = "0.1.0"

from ._plugin import register_schema_plugin, schema_path  # noqa: E402

register_schema_plugin()

__all__ = ["__version__", "register_schema_plugin", "schema_path"]
