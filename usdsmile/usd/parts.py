"""``usdsmile author`` on a multi-part face: find the other meshes, propose how each goes
with the skin, bind the pupils to eye prims (the maths: :mod:`usdsmile.mesh.attach`).
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.errors import AssetError, UsageError
from usdsmile.core.frame import to_face
from usdsmile.mesh import attach
from usdsmile.usd import attachments, spaces, usdio


def parse_attach(specs) -> dict[str, str]:
    """``["PATH=MODE", ...]`` -> {path: mode}; UsageError on a malformed one."""
    out = {}
    for spec in specs or ():
        path, sep, mode = str(spec).partition("=")
        path, mode = path.strip(), mode.strip()
        if not sep or not path.startswith("/") or mode not in attach.MODES:
            raise UsageError(f"--attach wants PATH=MODE with an absolute prim path and a mode of "
                             f"{', '.join(attach.MODES)}, got {spec!r}")
        out[path] = mode
    return out


def parse_eyes(text: str | None) -> tuple[str, str] | None:
    if text is None:
        return None
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 2 or not all(p.startswith("/") for p in parts) or parts[0] == parts[1]:
        raise UsageError(f"--eyes wants LEFT,RIGHT: two different absolute prim paths (the subject's "
                         f"left eye first), got {text!r}")
    return parts[0], parts[1]


def _skin_space(stage, skin_path: str, prim, cache) -> np.ndarray:
    """Points of every Mesh at or under ``prim``, in the skin mesh's local space (m, 3)."""
    from pxr import Usd, UsdGeom

    rows = []
    for p in Usd.PrimRange(prim):
        if p.IsA(UsdGeom.Mesh):
            pts = UsdGeom.Mesh(p).GetPointsAttr().Get()
            if pts is not None and len(pts):
                m = attachments.to_skin(stage, skin_path, str(p.GetPath()), cache)
                rows.append(np.asarray(pts, dtype=np.float64) @ m[:3, :3] + m[3, :3])
    return np.concatenate(rows) if rows else np.zeros((0, 3))


def _sphere_prim(stage, skin_path: str, prim, cache):
    """(centre, radius) in skin space of the first UsdGeom.Sphere at or under ``prim``, or (None, 0)."""
    from pxr import Usd, UsdGeom

    for p in Usd.PrimRange(prim):
        if p.IsA(UsdGeom.Sphere):
            m = attachments.to_skin(stage, skin_path, str(p.GetPath()), cache)
            r = float(UsdGeom.Sphere(p).GetRadiusAttr().Get() or 1.0)
            return m[3, :3], r * float(np.cbrt(abs(np.linalg.det(m[:3, :3]))))
    return None, 0.0


def eye_pupils(stage, skin_path: str, eyes: tuple[str, str], frame, table, *, file: str,
               fallback: dict) -> dict:
    """{LH: (left eye prim, mesh-local pupil), RH: ...} for ``--eyes LEFT,RIGHT``.

    A pupil the key-point file gives a position for stays there; otherwise it is the front of
    the eyeball (a Sphere under the eye prim, or the sphere fitted to its meshes) along the
    face's +Z, or, for an eye prim with neither, ``fallback[label]`` (mesh-local). The eye
    prim must be Xformable and, when it holds an eyeball mesh, have its origin at the
    eyeball's centre (the gaze turns it about that origin).
    """
    from pxr import UsdGeom

    cache = spaces.xform_cache()
    out = {}
    for label, path in zip(("LH", "RH"), eyes):
        prim = stage.GetPrimAtPath(path)
        if not prim:
            raise AssetError("no eye prim there", file=file, prim=path)
        if not prim.IsA(UsdGeom.Xformable):
            raise AssetError(f"the eye prim for {label} is a {prim.GetTypeName() or 'typeless prim'}, not "
                             "Xformable: nothing could turn it", file=file, prim=path, attribute="xformOpOrder")
        pts = _skin_space(stage, skin_path, prim, cache)
        origin = attachments.to_skin(stage, skin_path, path, cache)[3, :3]
        centre, radius = _sphere_prim(stage, skin_path, prim, cache)
        if centre is None and len(pts) >= 4:
            try:
                centre, radius = attach.sphere_centre(pts)
            except ValueError:
                centre = None
        if centre is not None and np.linalg.norm(origin - centre) > 0.1 * radius:
            raise AssetError(f"the eye prim's origin is {np.linalg.norm(origin - centre):.3g} from the centre "
                             "of its eyeball: the gaze would turn it about the wrong point", file=file,
                             prim=path, attribute="xformOpOrder", hint="put the eyeball under an Xform at its centre")
        # the front of the eyeball, else (an empty eye prim) where the pupil was: the lids' centre
        front = (centre + radius * np.asarray(frame, dtype=np.float64)[2, :3] if centre is not None
                 else np.asarray(fallback[label], dtype=np.float64))
        given = table.positions.get(label)
        out[label] = (path, np.asarray(given, dtype=np.float64) if given is not None else front)
    return out


def candidate_meshes(stage, rig) -> list[str]:
    """Every Mesh of the skin's character -- its model root (nearest ``kind = "component"``
    ancestor: in a shot, never another character's meshes), else the asset's default prim or the
    skin's top prim -- but the skin."""
    from pxr import Sdf, Usd, UsdGeom

    skin = Sdf.Path(rig.mesh)
    default = stage.GetDefaultPrim()
    models = [stage.GetPrimAtPath(p) for p in reversed(skin.GetPrefixes()[:-1])]
    top = next((m for m in models if Usd.ModelAPI(m).GetKind() == "component"), None) or (
        default if default and skin.HasPrefix(default.GetPath()) else stage.GetPrimAtPath(skin.GetPrefixes()[0]))
    return [str(p.GetPath()) for p in Usd.PrimRange(top)
            if p.IsA(UsdGeom.Mesh) and p.GetPath() != skin and not p.GetPath().HasPrefix(Sdf.Path(rig.path or "/_"))]


def propose(stage, rig, overrides: dict[str, str], *, face_size: float) -> list[tuple[attach.Attachment, str]]:
    """``(attachment, why)`` for every candidate mesh and every ``--attach`` path, bound."""
    file = rig.file or usdio.stage_file(stage)
    cache = spaces.xform_cache()
    paths = candidate_meshes(stage, rig)
    for path in overrides:
        if path not in paths:
            prim = stage.GetPrimAtPath(path)
            if not prim:
                raise AssetError("no prim there (--attach)", file=file, prim=path)
            paths.append(path)
    skin = usdio.read_mesh(stage, rig.mesh)
    lip_y = float(np.mean([rig.keypoints[l].neutral[1] for l in ("J", "K")]))
    eye_of = {rig.keypoints[l].binding.eye: l for l in ("LH", "RH")
              if l in rig.keypoints and rig.keypoints[l].binding.kind == "eye"}
    out = []
    for path in paths:
        _, pts = attachments.skin_space_points(stage, rig, path, topology=False, cache=cache)
        owner = next((e for e in eye_of if path == e or path.startswith(e + "/")), None)
        if path in overrides:
            mode, why = overrides[path], "--attach"
            key_point = eye_of.get(owner, "") if mode == "eye" else ""
            if mode == "eye" and not key_point:
                key_point = "LH" if to_face(pts, rig.frame)[:, 0].mean() > 0 else "RH"
        elif owner is not None:
            mode, key_point, why = "eye", eye_of[owner], f"under the eye prim of {eye_of[owner]}"
        else:
            mode, key_point, why = attach.propose(path.rpartition("/")[2], to_face(pts, rig.frame),
                                                  eye_separation=face_size, lip_y=lip_y)
            if mode == "eye":  # an eyeball the pupils are not bound to cannot follow the gaze
                mode, key_point, why = "rigid", "", why + f", but {key_point} is not bound to it (--eyes)"
        att = attachments.bind(stage, rig, path, mode, key_point, skin=skin, face_size=face_size, cache=cache)
        out.append((att, why))
    return out


def write(stage, rig, rig_path: str, proposals) -> None:
    for att, _ in proposals:
        attachments.write_attachment(stage, rig_path, attachments.attachment_name(rig, att.mesh), att)
