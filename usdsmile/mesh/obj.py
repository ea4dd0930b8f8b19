"""Reading Wavefront OBJ face meshes (positions and polygons; texture and normal indices ignored).
"""

from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np


class ObjMesh(NamedTuple):
    """A polygon mesh read from OBJ.

    points : (n, 3) float64
    face_vertex_counts : (f,) int64
    face_vertex_indices : (m,) int64, zero-based, m = face_vertex_counts.sum()
    uvs : (m, 2) float64 face-varying texture coordinates (one per face corner, USD
        ``faceVarying`` order), or None when the faces carry no ``vt`` reference.
    """

    points: np.ndarray
    face_vertex_counts: np.ndarray
    face_vertex_indices: np.ndarray
    uvs: np.ndarray | None


def _obj_index(token: str, count: int, path: str, lineno: int) -> int:
    """One-based (or negative, relative) OBJ index -> zero-based index."""
    try:
        value = int(token)
    except ValueError:
        raise ValueError(f"{path}:{lineno}: bad index {token!r}") from None
    if value > 0:
        index = value - 1
    elif value < 0:
        index = count + value
    else:
        raise ValueError(f"{path}:{lineno}: index 0 is not valid in OBJ (indices are 1-based)")
    if not 0 <= index < count:
        raise ValueError(f"{path}:{lineno}: index {token} out of range (have {count})")
    return index


def read_obj(path: str | os.PathLike[str]) -> ObjMesh:
    """Read the geometry of a Wavefront OBJ file (``v``, ``vt``, ``f``; the rest is ignored).

    Faces may use ``a``, ``a/b``, ``a/b/c`` and ``a//c`` corners and negative (relative)
    indices.  ``uvs`` is returned only when every face corner has a ``vt`` index.

    Raises ValueError naming the file and line on malformed input.
    """
    path = os.fspath(path)
    points: list[list[float]] = []
    texcoords: list[list[float]] = []
    counts: list[int] = []
    vidx: list[int] = []
    tidx: list[int] = []
    all_uv = True
    with open(path, "r", encoding="utf-8", errors="replace") as stream:
        for lineno, raw in enumerate(stream, start=1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            tag, *fields = line.split()
            if tag == "v":
                if len(fields) < 3:
                    raise ValueError(f"{path}:{lineno}: vertex needs 3 coordinates: {raw.strip()!r}")
                try:
                    xyz = [float(x) for x in fields[:3]]
                except ValueError:
                    raise ValueError(f"{path}:{lineno}: bad vertex {raw.strip()!r}") from None
                if not np.all(np.isfinite(xyz)):
                    raise ValueError(f"{path}:{lineno}: non-finite vertex {raw.strip()!r}")
                points.append(xyz)
            elif tag == "vt":
                if len(fields) < 2:
                    raise ValueError(f"{path}:{lineno}: texture coordinate needs 2 values")
                try:
                    texcoords.append([float(x) for x in fields[:2]])
                except ValueError:
                    raise ValueError(f"{path}:{lineno}: bad texture coordinate {raw.strip()!r}") from None
            elif tag == "f":
                if len(fields) < 3:
                    raise ValueError(f"{path}:{lineno}: face needs at least 3 corners")
                for corner in fields:
                    parts = corner.split("/")
                    if len(parts) > 3 or not parts[0]:
                        raise ValueError(f"{path}:{lineno}: bad face corner {corner!r}")
                    vidx.append(_obj_index(parts[0], len(points), path, lineno))
                    if len(parts) >= 2 and parts[1]:
                        tidx.append(_obj_index(parts[1], len(texcoords), path, lineno))
                    else:
                        all_uv = False
                        tidx.append(-1)
                counts.append(len(fields))
            # other statements (vn, o, g, s, usemtl, mtllib, l, ...) carry no geometry we use
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    fvc = np.asarray(counts, dtype=np.int64)
    fvi = np.asarray(vidx, dtype=np.int64)
    uvs = None
    if all_uv and len(tidx) and texcoords:
        uvs = np.asarray(texcoords, dtype=np.float64)[np.asarray(tidx, dtype=np.int64)]
    return ObjMesh(pts, fvc, fvi, uvs)
