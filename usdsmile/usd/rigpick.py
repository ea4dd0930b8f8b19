"""Which SmileRig a command works on: the stage's only one, or the one ``--rig PATH`` names.

A shot with several characters (``/World/Hero`` and ``/World/Villain`` referenced, each a
``kind = "component"`` model with its own SmileRig) is a normal stage: every command that
reads a rig takes ``--rig PATH`` (transfer: ``--src-rig``/``--dst-rig``; measure's rigged
poses: ``--pose-rig``; inspect's ``--compare``: ``--compare-rig``), and without it refuses
such a stage with one line listing the rigs found and naming the flag. ``PATH`` is the
SmileRig prim, or any prim with exactly one SmileRig below it (the character's root).

A rig inside an instance (an instanceable reference) can be read but not edited: USD
authors no opinions on instance proxies, and the prototype's source is another file that
the command was not asked to write. Editing commands refuse it (:func:`instance_problem`),
naming the instance and the file the rig comes from.
"""

from __future__ import annotations

from usdsmile.core.errors import AssetError, UsageError
from usdsmile.usd.tokens import RIG_FAMILY
from usdsmile.usd.versions import is_rig


def check_prim_path(value: str, flag: str = "--rig", *, file: str | None = None) -> str:
    """``value`` if it is an absolute prim path, else a :class:`UsageError` naming ``flag``."""
    from pxr import Sdf

    if not (isinstance(value, str) and Sdf.Path.IsValidPathString(value)
            and Sdf.Path(value).IsAbsoluteRootOrPrimPath() and value != "/"):
        raise UsageError(f"{flag} {value!r} is not an absolute prim path (e.g. /Head/Face)", file=file)
    return value


def find_rigs(stage, below=None) -> list:
    """Every SmileRig prim of ``stage`` (through instance proxies), or those at/below ``below``."""
    from pxr import Usd

    if below is None:
        prims = stage.Traverse(Usd.TraverseInstanceProxies())
    else:
        root = stage.GetPrimAtPath(below)
        prims = Usd.PrimRange(root, Usd.TraverseInstanceProxies()) if root else ()
    return [p for p in prims if is_rig(p)]


def _listing(rigs: list) -> str:
    return ", ".join(str(r.GetPath()) for r in rigs)


def rigs_problem(rigs: list, file: str, flag: str = "--rig") -> AssetError | None:
    """Why an asset with these SmileRig prims has no one rig to work on (None: it has one)."""
    if not rigs:
        return AssetError(f"no {RIG_FAMILY} prim: the asset has no smile rig", file=file,
                          hint="usdsmile author adds one")
    if len(rigs) > 1:
        return AssetError(f"several {RIG_FAMILY} prims ({_listing(rigs)})", file=file,
                          hint=f"name one with {flag}")
    return None


def _instance_root(prim):
    while prim and not prim.IsInstance():
        prim = prim.GetParent()
    return prim


def _source_layer(prim) -> str | None:
    """The file (and prim) the strongest opinion of an instance proxy's prototype prim comes from."""
    try:
        stack = prim.GetPrimInPrototype().GetPrimStack()
    except Exception:  # noqa: BLE001 - no prototype (not an instance proxy)
        return None
    for spec in stack:
        layer = spec.layer
        if layer is not None and not layer.anonymous:
            return f"{layer.realPath or layer.identifier}:<{spec.path}>"
    return None


def instance_problem(prim, file: str, what: str = RIG_FAMILY) -> AssetError | None:
    """Why ``prim`` (the rig, or ``what`` else) cannot be edited: it sits inside an instance
    (None: it can)."""
    if not prim or not prim.IsInstanceProxy():
        return None
    root = _instance_root(prim)
    source = _source_layer(prim)
    where = f" on {root.GetPath()}" if root else ""
    return AssetError(f"the {what} is inside an instance (an instanceable reference): USD cannot "
                      "edit it there", file=file, prim=str(prim.GetPath()),
                      hint=f"set instanceable = false{where}, or run the command on the referenced asset"
                           + (f" ({source})" if source else ""))


def rig_prim(stage, rig_path: str | None = None, *, editable: bool = False, flag: str = "--rig"):
    """The SmileRig prim ``rig_path`` names (see module doc), or the stage's only one;
    ``editable``: one a command can edit (refuse a rig inside an instance)."""
    from usdsmile.usd.filenames import stage_file

    file = stage_file(stage)
    if rig_path:
        check_prim_path(rig_path, flag, file=file)
        prim = stage.GetPrimAtPath(rig_path)
        if not is_rig(prim):
            below = find_rigs(stage, rig_path) if prim else []
            if len(below) > 1:
                raise AssetError(f"several {RIG_FAMILY} prims below it ({_listing(below)})", file=file,
                                 prim=rig_path, hint=f"name one with {flag}")
            if not below:
                rigs = find_rigs(stage)
                raise AssetError(f"no {RIG_FAMILY} prim there", file=file, prim=rig_path,
                                 hint=f"the asset's rigs: {_listing(rigs)}" if rigs else
                                 "the asset has no smile rig; usdsmile author adds one")
            prim = below[0]
    else:
        rigs = find_rigs(stage)
        problem = rigs_problem(rigs, file, flag)
        if problem is not None:
            raise problem
        prim = rigs[0]
    if editable:
        problem = instance_problem(prim, file) or instance_problem(mesh_prim(prim), file, "Mesh")
        if problem is not None:
            raise problem
    return prim


def mesh_prim(rig):
    """The prim a SmileRig's ``mesh`` relationship targets (None if it names none)."""
    from usdsmile.usd.tokens import Rig

    rel = rig.GetRelationship(Rig.MESH)
    targets = rel.GetTargets() if rel else []
    return rig.GetStage().GetPrimAtPath(targets[0]) if targets else None
