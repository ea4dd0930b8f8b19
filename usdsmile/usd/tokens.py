"""The usdSmile schema's names, in one table, and its fallbacks, read from the schema itself.

Every module that reads or writes the schema (the rig reader and writer, the validation
rules, the bake writer) takes the type, attribute and relationship names from here. The
fallback values are not restated in code: :func:`fallback` asks OpenUSD's schema registry
for the prim definition the schema plugin generated (``schema/generatedSchema.usda``).
"""

from __future__ import annotations

from functools import lru_cache

RIG_TYPE = "SmileRig"
KEYPOINT_TYPE = "SmileKeyPoint"
SET_API = "SmileSetAPI"
ATTACHMENT_TYPE = "SmileAttachment"
#: the multiple-apply SmileSetAPI's property namespace (``smileSet:<instance>:<name>``)
SET_PREFIX = "smileSet"


class Rig:
    """SmileRig's properties."""

    MESH = "mesh"  # rel
    PROFILE = "profile"
    TOPOLOGY = "topology"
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
    (``None`` if it declares none). ``schema`` is a type (SmileRig, SmileKeyPoint) or
    SmileSetAPI, whose ``name`` is given without the instance namespace."""
    from pxr import Usd

    import usdsmile.usd  # noqa: F401  (the plugin registers on import)

    registry = Usd.SchemaRegistry()
    if schema == SET_API:
        definition = registry.FindAppliedAPIPrimDefinition(schema)
        name = f"{SET_PREFIX}:__INSTANCE_NAME__:{name}"
    else:
        definition = registry.FindConcretePrimDefinition(schema)
    if definition is None:
        raise RuntimeError(f"usdsmile: the schema registry has no {schema} (is the plugin registered?)")
    return definition.GetAttributeFallbackValue(name)
