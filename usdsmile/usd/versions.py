"""Which versions of the usdSmile schema a prim or a smile set is, and what differs between them.

OpenUSD's schema versioning (docs/schema-versions.md): a family's version 0 is the bare name
(``SmileRig``), version N is ``Family_N`` (``SmileRig_1``). The reader (:mod:`usdsmile.usd.usdio`)
reads every version up to :data:`usdsmile.usd.tokens.CURRENT` through these helpers and refuses a
newer one; :mod:`usdsmile.upgrade` migrates older ones.
"""

from __future__ import annotations

from usdsmile.core.errors import AssetError
from usdsmile.usd.tokens import (
    CURRENT,
    RIG_FAMILY,
    SCHEMA_TYPES,
    SET_FAMILY,
    family_version,
    identifier,
    readable,
    set_attr,
)
from usdsmile.usd.tokens import Rig as R
from usdsmile.usd.tokens import Set as S


def _fail(problems: list | None, error: Exception) -> None:
    """Strict reading (``problems`` None) raises ``error``; tolerant reading records it."""
    if problems is None:
        raise error
    problems.append(error)


def in_family(prim, family: str) -> bool:
    """Whether ``prim``'s type is any version of the usdSmile ``family`` (a newer one too, so that
    it is refused by name rather than missed)."""
    return family_version(str(prim.GetTypeName()))[0] == family


def is_rig(prim) -> bool:
    """A SmileRig of any version."""
    return bool(prim) and in_family(prim, RIG_FAMILY)


def version_problem(name: str, file: str, prim: str, attribute: str) -> AssetError | None:
    """Why the schema identifier ``name`` (a prim's typeName or an applied API schema) cannot be
    read: a version of its family newer than this usdsmile knows (None: it can)."""
    family, version = family_version(name)
    if readable(family, version):
        return None
    return AssetError(f"{name} is version {version} of the {family} schema, newer than this usdsmile reads "
                      f"(versions 0 to {CURRENT[family]})", file=file, prim=prim, attribute=attribute,
                      hint="install a newer usdsmile")


def schema_of(prim, family: str) -> str:
    """The identifier whose fallbacks apply to ``prim`` (its own version, else the current one)."""
    name = str(prim.GetTypeName())
    return name if name in SCHEMA_TYPES and family_version(name)[0] == family else identifier(family)


def binding_profile_name(schema: str) -> str:
    """The binding profile's attribute in this SmileRig version (version 0 called it ``topology``)."""
    return R.TOPOLOGY if family_version(schema)[1] == 0 else R.BINDING_PROFILE


def read_units_version(rig, name: str, schema: str, file: str, problems: list | None) -> int | None:
    """The set's ``unitsVersion``: required from SmileSetAPI_1 on, ``params.UNITS_VERSION_V0`` for a
    version-0 set (which recorded none); it must be one this usdsmile knows."""
    from usdsmile.core import params

    attr_name = set_attr(S.UNITS_VERSION, name)
    where = {"file": file, "prim": str(rig.GetPath()), "attribute": attr_name}
    attr = rig.GetAttribute(attr_name)
    if attr and attr.HasAuthoredValue():
        value = attr.Get()
        if not isinstance(value, int) or isinstance(value, bool):
            _fail(problems, AssetError(f"smile set {name}: unitsVersion is not an integer", **where))
            return None
    elif family_version(schema)[1] == 0:
        return params.UNITS_VERSION_V0
    else:
        _fail(problems, AssetError(f"smile set {name} records no unitsVersion (the version of the unit "
                                   "definitions its parameters were measured with)", **where,
                                   hint="re-measure or re-transfer the set"))
        return None
    if value not in params.UNITS_VERSIONS:
        _fail(problems, AssetError(f"smile set {name}: unit definitions version {value} is unknown to this "
                                   f"usdsmile (it knows {', '.join(map(str, params.UNITS_VERSIONS))})", **where,
                                   hint="install a newer usdsmile"))
        return None
    return value


def smile_set_schemas(rig) -> dict[str, str]:
    """Instance name -> the SmileSetAPI version applied for it (``{"knowing": "SmileSetAPI_1"}``)."""
    sets: dict[str, str] = {}
    for schema in rig.GetPrimTypeInfo().GetAppliedAPISchemas():  # authored, registered or not (a newer version)
        base, _, instance = str(schema).partition(":")
        if instance and family_version(base)[0] == SET_FAMILY:
            sets.setdefault(instance, base)
    return sets


