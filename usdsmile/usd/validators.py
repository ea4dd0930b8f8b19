"""usdsmile's validation rules as OpenUSD validators (``pxr.UsdValidation``), keyword ``usdsmile``.

The same rule classes as ``usdsmile validate`` (:mod:`usdsmile.validate.runner`),
one stage validator per rule, named ``usdsmile.usd.validators:<rule>`` and
carrying the keyword ``usdsmile``, so that::

    from pxr import UsdValidation
    ctx = UsdValidation.ValidationContext(keywords=["usdsmile"])
    errors = ctx.Validate(stage)

runs them. Two ways they get registered (measured with usd-core 26.11):

* **Plugin-declared** (preferred): ``schema/validators/plugInfo.json`` declares a
  ``"Type": "python"`` plugin named ``usdsmile.usd.validators`` whose ``Info`` lists
  the validators (names, docs, keywords). When that folder is on
  ``PXR_PLUGINPATH_NAME`` (or registered with Plug, which ``import usdsmile.usd``
  does), the registry knows the validators' metadata without importing Python
  and imports this module the first time one of them is requested; importing
  it registers the task functions (``RegisterPluginStageValidator``).
  The folder must be registered *before* the validation registry is first
  built: the registry does not pick up plugins registered later.
* **Programmatic** (fallback): if this module is imported after the registry
  was built without our plugin, it registers the same validators with
  ``RegisterStageValidator(ValidatorMetadata(keywords=["usdsmile"]), task)``;
  they then run in this process only, and no other tool sees them.

``readable`` has no validator (the framework validates stages that opened).
A finding becomes a ``ValidationError`` whose name is its severity
(``error`` -> ``Error``, ``warning`` -> ``Warn``), whose site is the prim or
property it names (the pseudo-root for stage-level findings) and whose message
ends in ``(fails '<rule>')``.
"""

from __future__ import annotations

import json
from pathlib import Path

from usdsmile.validate.findings import Finding
from usdsmile.validate.rules import RULES
from usdsmile.validate.rules.base import Rule
from usdsmile.validate.rules.file import Readable
from usdsmile.validate.runner import validate_stage

PLUGIN_NAME = "usdsmile.usd.validators"
KEYWORD = "usdsmile"

#: The rules the framework runs (all but ``readable``).
FRAMEWORK_RULES: tuple[type[Rule], ...] = tuple(r for r in RULES if r is not Readable)


def validator_name(rule: type[Rule] | str) -> str:
    """``usdsmile.usd.validators:<rule name>``."""
    return f"{PLUGIN_NAME}:{rule if isinstance(rule, str) else rule.name}"


def plugin_path() -> Path:
    """The folder that holds the validators' ``plugInfo.json`` (put it on PXR_PLUGINPATH_NAME)."""
    from usdsmile.usd.plugin import schema_path

    return schema_path() / "validators"


def plug_info() -> dict:
    """What ``schema/validators/plugInfo.json`` must say (a test compares the file with it)."""
    validators: dict[str, object] = {"keywords": [KEYWORD]}
    for rule in FRAMEWORK_RULES:
        validators[rule.name] = {"doc": f"[{rule.severity}] {rule.description}"}
    return {"Plugins": [{"Info": {"Validators": validators}, "Name": PLUGIN_NAME, "Type": "python"}]}


def write_plug_info(path: Path | None = None) -> Path:
    path = path or plugin_path() / "plugInfo.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(plug_info(), indent=4) + "\n")
    return path


def register_plugin() -> bool:
    """Register the validators' plugin folder with Plug; True if the registry now declares them.

    Call it before anything builds ``UsdValidation.ValidationRegistry()``
    (``import usdsmile.usd`` does). Harmless if the folder is already on
    ``PXR_PLUGINPATH_NAME``.
    """
    import os

    from pxr import Plug

    registry = Plug.Registry()
    if registry.GetPluginWithName(PLUGIN_NAME) is None:
        folder = plugin_path()
        if not (folder / "plugInfo.json").is_file():
            return False
        registry.RegisterPlugins(os.fspath(folder))
    return registry.GetPluginWithName(PLUGIN_NAME) is not None


def _site(stage, finding: Finding):
    from pxr import Sdf, UsdValidation

    path = Sdf.Path.absoluteRootPath
    if finding.prim and Sdf.Path.IsValidPathString(finding.prim):
        path = Sdf.Path(finding.prim)
        if finding.attribute and Sdf.Path.IsValidNamespacedIdentifier(finding.attribute):
            path = path.AppendProperty(finding.attribute)
    return UsdValidation.ValidationErrorSite(stage, path)


def to_errors(stage, findings) -> list:
    """``UsdValidation.ValidationError`` for each finding."""
    from pxr import UsdValidation

    kinds = {"error": UsdValidation.ValidationErrorType.Error, "warning": UsdValidation.ValidationErrorType.Warn}
    out = []
    for f in findings:
        message = f.message + (f" (fix: {f.hint})" if f.hint else "") + f" (fails '{f.rule}')"
        out.append(UsdValidation.ValidationError(
            "Error" if f.severity == "error" else "Warn", kinds.get(f.severity, kinds["error"]),
            [_site(stage, f)], message))
    return out


def _task(rule: type[Rule]):
    def task(stage, time_range=None):
        return to_errors(stage, validate_stage(stage, (rule,)))

    task.__name__ = f"validate_{rule.name.replace('-', '_')}"
    task.__doc__ = rule.description
    return task


#: how each validator got registered in this process: "plugin", "programmatic" or "present"
REGISTERED: dict[str, str] = {}


def register_validators() -> dict[str, str]:
    """Register a stage validator per rule with the validation registry (idempotent)."""
    from pxr import UsdValidation

    registry = UsdValidation.ValidationRegistry()
    for rule in FRAMEWORK_RULES:
        name = validator_name(rule)
        if name in REGISTERED or registry.HasValidator(name):
            REGISTERED.setdefault(name, "present")
            continue
        if registry.GetValidatorMetadata(name) is not None:  # declared by our plugInfo.json
            registry.RegisterPluginStageValidator(name, _task(rule))
            REGISTERED[name] = "plugin"
        else:
            meta = UsdValidation.ValidatorMetadata(
                name=name, keywords=[KEYWORD], doc=f"[{rule.severity}] {rule.description}")
            registry.RegisterStageValidator(meta, _task(rule))
            REGISTERED[name] = "programmatic"
    return dict(REGISTERED)


register_validators()

__all__ = ["PLUGIN_NAME", "KEYWORD", "FRAMEWORK_RULES", "validator_name", "plugin_path", "plug_info",
           "register_plugin", "register_validators", "to_errors", "REGISTERED"]
