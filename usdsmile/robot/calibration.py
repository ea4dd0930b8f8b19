"""The calibration file: how a robot's actuators follow a face (YAML, schema in docs/robot.md).

Pure Python + PyYAML (the ``robot`` extra). Each actuator is one joint of the
``JointTrajectory``::

    position = home + s * gain * (sum_i c_i * channel_i(t) - sum_i c_i * channel_i(neutral))

with ``s = -1`` when ``reverse`` is true, clamped to ``[min, max]``; ``max_velocity`` and
``max_acceleration`` bound its rates (the export re-times what would exceed them). Channels are
those of :mod:`usdsmile.robot.channels` (``param.LB.y``, ``kp.K.y``, ``gaze.L.yaw``,
``head.pitch``). Every error is one line naming the file and the actuator.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from usdsmile.core.errors import InputError, MissingDependencyError

FORMAT = "usdsmile.calibration"
VERSIONS = (1,)
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,62}$")
_CHANNEL = re.compile(r"^(?:(kp|param)\.([A-Za-z0-9_]+)\.([xyz])|head\.(pitch|yaw|roll)|gaze\.([LR])\.(pitch|yaw))$")
REQUIRED = ("input", "gain", "home", "min", "max", "max_velocity", "max_acceleration")
OPTIONAL = ("reverse", "unit", "description")
TOP = ("format", "version", "name", "description", "actuators")


@dataclass(frozen=True)
class Actuator:
    name: str
    inputs: Mapping[str, float]  # channel -> coefficient
    gain: float
    home: float
    lo: float
    hi: float
    max_velocity: float
    max_acceleration: float
    reverse: bool = False
    unit: str = ""

    @property
    def sign(self) -> float:
        return -1.0 if self.reverse else 1.0

    @property
    def range(self) -> float:
        return self.hi - self.lo


@dataclass(frozen=True)
class Calibration:
    file: str
    name: str
    actuators: tuple[Actuator, ...]

    @property
    def joint_names(self) -> list[str]:
        return [a.name for a in self.actuators]

    def matrix(self, channels: Sequence[str]) -> np.ndarray:
        """(J, C): actuator positions = home + M @ (channels - channels at neutral)."""
        index = {c: i for i, c in enumerate(channels)}
        m = np.zeros((len(self.actuators), len(channels)))
        for j, a in enumerate(self.actuators):
            for ch, c in a.inputs.items():
                m[j, index[ch]] += a.sign * a.gain * c
        return m

    def check_channels(self, channels: Sequence[str], labels: Sequence[str]) -> None:
        """Every input names a channel this face has (a key point of its rig, an eye it has)."""
        have = set(channels)
        for a in self.actuators:
            for ch in a.inputs:
                if ch in have:
                    continue
                m = _CHANNEL.match(ch)
                at = _at(self.file, a.name, "input")
                if m and m.group(2) and m.group(2) not in labels:
                    raise InputError(f"unknown key point {m.group(2)!r} (the face has {', '.join(labels)})", **at)
                if m and m.group(5):
                    raise InputError(f"{ch}: the face has no eye bound to its {m.group(5)}H pupil", **at)
                raise InputError(f"unknown input {ch!r}", **at)

    def limits(self) -> dict[str, np.ndarray]:
        acts = self.actuators
        return {"home": np.array([a.home for a in acts]), "min": np.array([a.lo for a in acts]),
                "max": np.array([a.hi for a in acts]),
                "max_velocity": np.array([a.max_velocity for a in acts]),
                "max_acceleration": np.array([a.max_acceleration for a in acts])}


def _at(file, actuator: str | None = None, key: str | None = None) -> dict:
    """Where an error is: the file, and ``actuators.NAME.key`` in it."""
    attr = None if actuator is None else f"actuators.{actuator}" + (f".{key}" if key else "")
    return {"file": str(file), "attribute": attr}


def _number(file, name, spec, key, *, positive=False) -> float:
    value = spec.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{key} must be a finite number, got {value!r}", **_at(file, name, key))
    if positive and value <= 0:
        raise InputError(f"{key} must be > 0, got {value!r}", **_at(file, name, key))
    return float(value)


def parse(data, file: str) -> Calibration:
    """Validate a loaded YAML document (see the module doc and docs/robot.md)."""
    if not isinstance(data, dict):
        raise InputError("a calibration is a YAML mapping with 'actuators'", **_at(file))
    unknown = [k for k in data if k not in TOP]
    if unknown:
        raise InputError(f"unknown key {unknown[0]!r} (allowed: {', '.join(TOP)})", **_at(file))
    if data.get("format", FORMAT) != FORMAT:
        raise InputError(f"format must be {FORMAT!r}, got {data.get('format')!r}", **_at(file))
    if data.get("version", 1) not in VERSIONS:
        raise InputError(f"version {data.get('version')!r} is not one this usdsmile reads (1)", **_at(file))
    acts = data.get("actuators")
    if not isinstance(acts, dict) or not acts:
        raise InputError("'actuators' must be a non-empty mapping of actuator names", **_at(file))
    out = []
    for name, spec in acts.items():
        name = str(name)
        if not _NAME.match(name):
            raise InputError("a name must be letters, digits and _ (a ROS joint name), not starting "
                             "with a digit", **_at(file, name))
        out.append(_actuator(file, name, spec))
    return Calibration(str(file), str(data.get("name", Path(file).stem)), tuple(out))


def _actuator(file, name: str, spec) -> Actuator:
    if not isinstance(spec, dict):
        raise InputError(f"must be a mapping with {', '.join(REQUIRED)}", **_at(file, name))
    for key in spec:
        if key not in REQUIRED + OPTIONAL:
            raise InputError(f"unknown key {key!r} (allowed: {', '.join(REQUIRED + OPTIONAL)})",
                             **_at(file, name, str(key)))
    for key in REQUIRED:
        if key not in spec:
            raise InputError(f"missing {key!r}", **_at(file, name, key))
    inputs = spec["input"]
    if isinstance(inputs, str):
        inputs = {inputs: 1.0}
    if not isinstance(inputs, dict) or not inputs:
        raise InputError("input must be a channel name or a mapping channel: coefficient",
                         **_at(file, name, "input"))
    clean = {}
    for ch, c in inputs.items():
        if not isinstance(ch, str) or not _CHANNEL.match(ch):
            raise InputError(f"unknown input {ch!r} (kp.LABEL.x|y|z, param.LABEL.x|y|z, "
                             "head.pitch|yaw|roll, gaze.L|R.pitch|yaw)", **_at(file, name, "input"))
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c):
            raise InputError(f"coefficient of {ch} must be a finite number, got {c!r}",
                             **_at(file, name, "input"))
        clean[ch] = float(c)
    gain = _number(file, name, spec, "gain")
    if gain == 0:
        raise InputError("gain must not be 0 (the actuator would never move)", **_at(file, name, "gain"))
    lo, hi = _number(file, name, spec, "min"), _number(file, name, spec, "max")
    if lo > hi:
        raise InputError(f"min {lo:g} is greater than max {hi:g}", **_at(file, name, "min"))
    if lo == hi:
        raise InputError(f"zero range: min and max are both {lo:g}", **_at(file, name, "max"))
    home = _number(file, name, spec, "home")
    if not lo <= home <= hi:
        raise InputError(f"home {home:g} lies outside [{lo:g}, {hi:g}]", **_at(file, name, "home"))
    vmax = _number(file, name, spec, "max_velocity", positive=True)
    amax = _number(file, name, spec, "max_acceleration", positive=True)
    reverse = spec.get("reverse", False)
    if not isinstance(reverse, bool):
        raise InputError(f"reverse must be true or false, got {reverse!r}", **_at(file, name, "reverse"))
    return Actuator(name, clean, gain, home, lo, hi, vmax, amax, reverse, str(spec.get("unit", "")))


def load(path) -> Calibration:
    """Read and validate a calibration file: :class:`InputError` (one line) if anything is wrong."""
    try:
        import yaml
    except ImportError:
        raise MissingDependencyError("reading a calibration needs PyYAML",
                                     hint="pip install 'usdsmile[robot]'") from None
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("calibration file not found", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the calibration: {exc}", file=str(path)) from None
    try:
        data = yaml.load(text, Loader=_strict_loader(yaml))  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputError(f"not valid YAML{at}: {problem}", file=str(path)) from None
    return parse(data, str(path))


def _strict_loader(yaml):
    """PyYAML's SafeLoader, refusing a key given twice (PyYAML would keep the last silently:
    two actuators of one name would become one)."""

    class StrictLoader(yaml.SafeLoader):
        pass

    def mapping(loader, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = loader.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return loader.construct_mapping(node, deep)

    StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, mapping)
    return StrictLoader
