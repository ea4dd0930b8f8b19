"""Key-point files: JSON and CSV, for ``author`` (bindings) and ``measure`` (poses).

JSON, any of::

    {"keypoints": {"LA": {"vertex": 336}, "LH": {"position": [x, y, z]}, "RH": {"vertex": null}}}
    {"keypoints": {"LA": 336, "LB": [x, y, z]}}
    {"LA": [x, y, z], ...}

optionally with ``"rotation": [rx, ry, rz]`` and ``"rotation_order": "XYZ"``.

CSV, with a header row (``#`` comments allowed), one of::

    label,vertex
    label,x,y,z
    label,X0,Y0,Z0,X1,Y1,Z1      (the paper's Table 4: neutral then smiling, and a
                                  ``Rotate`` row holding the head rotation)
"""

from __future__ import annotations

import csv
import io
import json
import math
import stat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from usdsmile.core.errors import InputError, KeyPointError
from usdsmile.core.model import ORIGIN, PAPER_LABELS, ROTATION_ORDERS

ROTATION_ROW = ("rotate", "rotation")
MAX_BYTES = 16 * 1024 * 1024


@dataclass(frozen=True)
class KeyPointTable:
    """What a key-point file says: vertices and/or positions, and maybe a second pose."""

    file: str
    vertices: dict[str, int | None] = field(default_factory=dict)  # None: unbound (pupils)
    positions: dict[str, np.ndarray] = field(default_factory=dict)
    smiling: dict[str, np.ndarray] = field(default_factory=dict)
    rotation: np.ndarray | None = None
    rotation_order: str = "XYZ"

    @property
    def labels(self) -> tuple[str, ...]:
        seen = list(self.vertices) + [l for l in self.positions if l not in self.vertices]
        return tuple([l for l in PAPER_LABELS if l in seen] + [l for l in seen if l not in PAPER_LABELS])


def _number(value, file, where) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise KeyPointError(f"{where}: {value!r} is not a number", file=file) from None
    if not math.isfinite(x):
        raise KeyPointError(f"{where}: {value!r} is not finite", file=file)
    if abs(x) > 1e12:
        raise KeyPointError(f"{where}: {value!r} is too large to be a coordinate", file=file)
    return x


def _vertex(value, file, where) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not (isinstance(value, int) or (isinstance(value, str) and value.strip().lstrip("-").isdigit())):
        raise KeyPointError(f"{where}: vertex {value!r} is not a whole number", file=file)
    v = int(value)
    if v < 0:
        raise KeyPointError(f"{where}: vertex {v} is negative", file=file)
    return v


def _point(values, file, where) -> np.ndarray:
    if not isinstance(values, (list, tuple)) or len(values) != 3:
        raise KeyPointError(f"{where}: a position needs three numbers [x, y, z], got {values!r}", file=file)
    return np.array([_number(v, file, where) for v in values], dtype=np.float64)


def _check_label(label, file, where, allow_custom: bool) -> str:
    if not isinstance(label, str) or not label.strip():
        raise KeyPointError(f"{where}: empty key-point label", file=file)
    label = label.strip()
    if label == ORIGIN:
        raise KeyPointError(f"{where}: O is not given, it is placed at the midpoint of LD and RD", file=file)
    if not allow_custom and label not in PAPER_LABELS:
        raise KeyPointError(f"{where}: unknown key point {label!r} (the paper's are {' '.join(PAPER_LABELS)})", file=file)
    if not label.isidentifier():
        raise KeyPointError(f"{where}: key-point label {label!r} is not an identifier", file=file)
    return label


def _read_text(path: Path) -> str:
    try:
        if not stat.S_ISREG(path.stat().st_mode) and not path.is_dir():
            raise InputError("is not a regular file (a FIFO, device or socket); key points are read "
                             "from regular files only", file=str(path))
        with open(path, "rb") as fh:  # counted while reading: st_size says nothing of /proc files
            data = fh.read(MAX_BYTES + 1)
        if len(data) > MAX_BYTES:
            raise InputError(f"key-point file is larger than {MAX_BYTES // (1024 * 1024)} MiB", file=str(path))
        return data.decode("utf-8-sig")
    except FileNotFoundError:
        raise InputError("no such file", file=str(path)) from None
    except IsADirectoryError:
        raise InputError("is a folder, not a key-point file", file=str(path)) from None
    except PermissionError:
        raise InputError("cannot read the file (permission denied)", file=str(path)) from None
    except UnicodeDecodeError:
        raise InputError("is not UTF-8 text", file=str(path)) from None
    except OSError as exc:
        raise InputError(f"cannot read the file: {exc.strerror or exc}", file=str(path)) from None


def read(path: str | Path, *, allow_custom: bool = False) -> KeyPointTable:
    """Read a JSON or CSV key-point file (by suffix; content sniffed otherwise)."""
    path = Path(path)
    text = _read_text(path)
    suffix = path.suffix.lower()
    if suffix == ".json" or (suffix != ".csv" and text.lstrip().startswith("{")):
        return parse_json(text, file=str(path), allow_custom=allow_custom)
    return parse_csv(text, file=str(path), allow_custom=allow_custom)


def parse_json(text: str, *, file: str = "<json>", allow_custom: bool = False) -> KeyPointTable:
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        msg = getattr(exc, "msg", "too deeply nested")
        line = getattr(exc, "lineno", "?")
        raise KeyPointError(f"line {line}: not valid JSON ({msg})", file=file) from None
    if not isinstance(doc, dict):
        raise KeyPointError("the JSON document must be an object", file=file)
    entries = doc.get("keypoints", doc if "keypoints" not in doc else None)
    if not isinstance(entries, dict):
        raise KeyPointError("'keypoints' must be an object of label: vertex or position", file=file)
    vertices: dict[str, int | None] = {}
    positions: dict[str, np.ndarray] = {}
    for raw_label, value in entries.items():
        if raw_label in ("rotation", "rotation_order", "topology", "axes", "origin_O", "other_vertices") and entries is doc:
            continue
        where = f"keypoints.{raw_label}"
        label = _check_label(raw_label, file, where, allow_custom)
        if isinstance(value, dict):
            if "position" in value:
                positions[label] = _point(value["position"], file, where + ".position")
            elif "vertex" in value:
                vertices[label] = _vertex(value["vertex"], file, where + ".vertex")
            else:
                raise KeyPointError(f"{where}: needs 'vertex' or 'position'", file=file)
        elif isinstance(value, (list, tuple)):
            positions[label] = _point(value, file, where)
        else:
            vertices[label] = _vertex(value, file, where)
    rotation = None
    if "rotation" in doc:
        rotation = _point(doc["rotation"], file, "rotation")
    order = doc.get("rotation_order", "XYZ")
    if order not in ROTATION_ORDERS:
        raise KeyPointError(f"rotation_order {order!r} is not one of {', '.join(ROTATION_ORDERS)}", file=file)
    if not vertices and not positions:
        raise KeyPointError("no key points in the file", file=file)
    return KeyPointTable(file, vertices, positions, {}, rotation, order)


_LAYOUTS = {
    ("label", "vertex"): "vertex",
    ("label", "x", "y", "z"): "position",
    ("label", "x0", "y0", "z0", "x1", "y1", "z1"): "table4",
}


def parse_csv(text: str, *, file: str = "<csv>", allow_custom: bool = False) -> KeyPointTable:
    lines = [(n, l) for n, l in enumerate(text.splitlines(), 1) if l.strip() and not l.lstrip().startswith("#")]
    if not lines:
        raise KeyPointError("no key points in the file", file=file)
    try:
        rows = list(csv.reader(io.StringIO("\n".join(l for _, l in lines))))
    except csv.Error as exc:
        raise KeyPointError(f"not valid CSV ({exc})", file=file) from None
    numbers = [n for n, _ in lines]
    header = tuple(c.strip().lower() for c in rows[0])
    layout = _LAYOUTS.get(header)
    if layout is None:
        wanted = " or ".join(",".join(h) for h in _LAYOUTS)
        raise KeyPointError(f"line {numbers[0]}: columns {','.join(header)!r} are not {wanted}", file=file)
    vertices: dict[str, int | None] = {}
    positions: dict[str, np.ndarray] = {}
    smiling: dict[str, np.ndarray] = {}
    rotation = None
    seen: set[str] = set()
    for n, row in zip(numbers[1:], rows[1:]):
        where = f"line {n}"
        if len(row) != len(header):
            raise KeyPointError(f"{where}: {len(row)} columns, the header has {len(header)}", file=file)
        raw = row[0].strip()
        if raw.lower() in ROTATION_ROW:
            if layout != "table4":
                raise KeyPointError(f"{where}: a rotation row needs the Table 4 layout", file=file)
            neutral_rot = _point(row[1:4], file, where)
            if np.any(neutral_rot != 0):
                raise KeyPointError(f"{where}: the neutral face must have zero rotation", file=file)
            rotation = _point(row[4:7], file, where)
            continue
        label = _check_label(raw, file, where, allow_custom)
        if label in seen:
            raise KeyPointError(f"{where}: key point {label} is given twice", file=file)
        seen.add(label)
        if layout == "vertex":
            vertices[label] = _vertex(row[1].strip() or None, file, where)
        elif layout == "position":
            positions[label] = _point(row[1:4], file, where)
        else:
            positions[label] = _point(row[1:4], file, where)
            smiling[label] = _point(row[4:7], file, where)
    if not seen:
        raise KeyPointError("no key points in the file", file=file)
    return KeyPointTable(file, vertices, positions, smiling, rotation, "XYZ")
