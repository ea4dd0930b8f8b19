"""Register the usdSmile codeless schema with OpenUSD's plugin registry."""

from __future__ import annotations

import os
from pathlib import Path

PLUGIN_NAME = "usdSmile"
from usdsmile.usd.tokens import SCHEMA_TYPES  # noqa: E402,F401 (every version of every family)
_registered = False


def schema_path() -> Path:
    """The folder that holds ``plugInfo.json`` and ``generatedSchema.usda``.

    Put it on ``PXR_PLUGINPATH_NAME`` so Maya, Houdini, usdview or usdchecker
    know the usdSmile types without importing usdsmile.
    """
    package = Path(__file__).resolve().parents[1]
    installed = package / "schema"  # wheel: package-dir maps schema/ into the package
    if (installed / "plugInfo.json").is_file():
        return installed
    return package.parent / "schema"  # source checkout


def register_schema_plugin() -> None:
    """Register the schema plugin once; raise ``RuntimeError`` if it did not take.

    Safe to call again, and safe when the same folder is already on
    ``PXR_PLUGINPATH_NAME`` (the registry then already knows the plugin).
    Importing :mod:`usdsmile.usd` calls it.
    """
    global _registered
    if _registered:
        return
    from pxr import Plug

    registry = Plug.Registry()
    if registry.GetPluginWithName(PLUGIN_NAME) is None:
        path = schema_path()
        if not (path / "plugInfo.json").is_file():
            raise RuntimeError(f"usdsmile: schema plugin missing: {path / 'plugInfo.json'}")
        registry.RegisterPlugins(os.fspath(path))
    # usdsmile validate's rules as OpenUSD validators (keyword "usdsmile"): declared, not imported,
    # before anything builds the validation registry (see usdsmile/usd/validators.py)
    validators = schema_path() / "validators"
    if (validators / "plugInfo.json").is_file() and registry.GetPluginWithName("usdsmile.usd.validators") is None:
        registry.RegisterPlugins(os.fspath(validators))
    plugin = registry.GetPluginWithName(PLUGIN_NAME)
    if plugin is None:
        raise RuntimeError(f"usdsmile: the {PLUGIN_NAME} schema plugin did not register from {schema_path()}")
    from pxr import Usd

    for name in SCHEMA_TYPES:
        if not Usd.SchemaRegistry.GetTypeFromSchemaTypeName(name):
            raise RuntimeError(
                f"usdsmile: schema type {name} is unknown after registering {PLUGIN_NAME}: OpenUSD's "
                "schema registry was built before usdsmile was imported. Import usdsmile.usd before opening "
                "any stage, or put the folder `usdsmile schema-path` prints on PXR_PLUGINPATH_NAME"
            )
    _registered = True
