"""The usdSmile schema's names, in one table, and its fallbacks, read from the schema itself.

Every module that reads or writes the schema (the rig reader and writer, the validation
rules, the bake writer) takes the type, attribute and relationship names from here. The
fallback values are not restated in code: :func:`fallback` asks OpenUSD's schema registry
for the prim definition the schema plugin generated (``schema/generatedSchema.usda``).

Versions, the OpenUSD way (docs/schema-versions.md): each schema is a *family* whose version
0 is the bare name (``SmileRig``) and whose version N > 0 is ``Family_N`` (``SmileRig_1``).
usdsmile writes :data:`CURRENT` and reads every version from 0 up to it.
"""

from __future__ import annotations

import re
from functools import lru_cache

RIG_FAMILY = "SmileRig"
KEYPOINT_FAMILY = "SmileKeyPoint"
SET_FAMILY = "SmileSetAPI"
ATTACHMENT_FAMILY = "SmileAttachment"
#: the version of each family usdsmile writes (and the newest it reads)
CURRENT = {RIG_FAMILY: 1, KEYPOINT_FAMILY: 1, SET_FAMILY: 1, ATTACHMENT_FAMILY: 0}
FAMILIES = tuple(CURRENT)


def identifier(family: str, version: int | None = None) -> str:
    """The schema identifier of ``family``'s ``version`` (default: the current one): OpenUSD's
    rule, version 0 is the bare family name and version N is ``Family_N``."""
    version = CURRENT[family] if version is None else version
    return family if version == 0 else f"{family}_{version}"


_VERSIONED = re.compile(r"^(?P<family>.+)_(?P<version>[1-9][0-9]*)$")


@lru_cache(maxsize=1024)
def family_version(name: str) -> tuple[str, int]:
    """``(family, version)`` of a schema identifier (``"SmileRig_1"`` -> ``("SmileRig", 1)``),
    parsed as ``UsdSchemaRegistry.ParseSchemaFamilyAndVersionFromIdentifier`` does, without pxr
    (cached: validation asks it of every prim's type, and there are few type names)."""
    m = _VERSIONED.match(name)
    return (m["family"], int(m["version"])) if m else (name, 0)


def usdsmile_version(name: str) -> tuple[str, int] | None:
    """``(family, version)`` if ``name`` is a version (known or not) of a usdSmile family, else None."""
    family, version = family_version(name)
    return (family, version) if family in CURRENT else None


def readable(family: str, version: int) -> bool:
    """Whether this usdsmile reads ``family``'s ``version`` (every version up to the current one)."""
    return 0 <= version <= CURRENT[family]


#: the current identifiers: what usdsmile writes
RIG_TYPE = identifier(RIG_FAMILY)
KEYPOINT_TYPE = identifier(KEYPOINT_FAMILY)
SET_API = identifier(SET_FAMILY)
ATTACHMENT_TYPE = identifier(ATTACHMENT_FAMILY)
#: every identifier this usdsmile reads (the schema plugin defines each)
SCHEMA_TYPES = tuple(identifier(f, v) for f in FAMILIES for v in range(CURRENT[f] + 1))
#: the multiple-apply SmileSetAPI's property namespace (``smileSet:<instance>:<name>``)
SET_PREFIX = "smileSet"


class Rig:
    """SmileRig's properties."""

    MESH = "mesh"  # rel
    PROFILE = "profile"
    BINDING_PROFILE = "bindingProfile"  # version 0: TOPOLOGY
    TOPOLOGY = "topology"  # version 0's name of bindingProfile (read, and renamed by upgrade)
    FACE_FRAME = "faceFrame"
    JAW_PIVOT = "jawPivot"  # the anatomy block (usdsmile.mesh.jaw)


class KeyPoint:
    """SmileKeyPoint's properties."""

    NEUTRAL = "neutralPosition"
    BINDING = "binding"
    VERTEX_INDICES = "vertexIndices"
    WEIGHTS = "weights"
    FACE_INDEX = "faceIndex"
    EYE = "eye"  # rel


class Set:
    """SmileSetAPI's properties (without the ``smileSet:<instance>:`` namespace)."""

    UNITS_VERSION = "unitsVersion"  # version 1 on; version 0 sets are read as params.UNITS_VERSION_V0
    MODE = "mode"
    KEY_POINTS = "keyPoints"
    PARAMETERS = "parameters"
    PAPER_FALLBACKS = "paperFallbacks"
    ROTATION = "rotation"
    ROTATION_ORDER = "rotationOrder"
    SMILING = "smilingPositions"
    METHOD = "provenance:method"
    SOURCE = "provenance:source"
    CREATED = "provenance:created"
    TOOL = "provenance:tool"
    NOTES = "provenance:notes"


def set_attr(name: str, instance: str) -> str:
    """``smileSet:<instance>:<name>``."""
    return f"{SET_PREFIX}:{instance}:{name}"


def set_namespace(instance: str) -> str:
    """``smileSet:<instance>:``, the prefix of every property of one set."""
    return f"{SET_PREFIX}:{instance}:"


@lru_cache(maxsize=None)
def fallback(schema: str, name: str):
    """The fallback value the registered schema declares for ``schema``'s attribute ``name``
    (``None`` if it declares none). ``schema`` is a type identifier (SmileRig_1, SmileKeyPoint,
    ...) or a SmileSetAPI version, whose ``name`` is given without the instance namespace."""
    from pxr import Usd

    import usdsmile.usd  # noqa: F401  (the plugin registers on import)

    registry = Usd.SchemaRegistry()
    if family_version(schema)[0] == SET_FAMILY:
        definition = registry.FindAppliedAPIPrimDefinition(schema)
        name = f"{SET_PREFIX}:__INSTANCE_NAME__:{name}"
    else:
        definition = registry.FindConcretePrimDefinition(schema)
    if definition is None:
        raise RuntimeError(f"usdsmile: the schema registry has no {schema} (is the plugin registered?)")
    return definition.GetAttributeFallbackValue(name)
