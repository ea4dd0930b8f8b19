"""The attached meshes of a face for ``usdsmile inspect``: read once, posed like the skin.

Surface-attached meshes follow the smiling skin through their bindings, eyes turn by their
pupil's gaze about their eye prim's origin, jaw meshes ride on the jaw's rigid motion (when
the smile opens it), rigid meshes keep their place (the head turn moves them with the skin),
static meshes stay. Points are in the skin mesh's local space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdsmile.core.frame import to_face, vectors_to_mesh
from usdsmile.mesh import attach
from usdsmile.mesh.attach import Attachment
from usdsmile.mesh.shapes import face_size

#: drawing colour per mode
COLOURS = {"surface": "#3a2a22", "eye": "#f4f1ea", "rigid": "#efe6cf", "jaw": "#efe6cf", "static": "#b9b9b9"}


def style(part: "Part") -> tuple[str, float]:
    """(colour, opacity): lashes dark, the films over the eye (occlusion, lacrimal fluid,
    blend) faint so the eye shows through, eyes and teeth opaque."""
    name = part.attachment.mesh.rpartition("/")[2].lower()
    if part.mode == "surface" and "lash" not in name and "brow" not in name:
        return "#d9c7bd", 0.25
    return COLOURS.get(part.mode, "#b9b9b9"), 1.0


@dataclass(frozen=True)
class Part:
    attachment: Attachment
    points: np.ndarray  # (m, 3) skin-local
    triangles: np.ndarray  # (t, 3)
    centre: np.ndarray | None = None  # eye: the eye prim's origin, skin-local

    @property
    def mode(self) -> str:
        return self.attachment.mode


def load_parts(stage, rig) -> list[Part]:
    """Every attached mesh of ``rig`` (none for a rig without attachments)."""
    from usdsmile.usd import attachments, spaces

    cache = spaces.xform_cache()
    out = []
    for att in attachments.read_attachments(stage, rig):
        mesh, pts = attachments.skin_space_points(stage, rig, att.mesh, cache=cache)
        centre = None
        if att.mode == "eye":
            eye = rig.keypoints[att.key_point].binding.eye if att.key_point in rig.keypoints else None
            if eye:
                centre = attachments.to_skin(stage, rig.mesh, eye, cache)[3, :3]
        out.append(Part(att, pts, mesh.triangles, centre))
    return out


def smiling(parts: list[Part], rig, smiling_keypoints: dict, skin_points, skin_triangles,
            skin_offsets, jaw=None, eyeballs=()) -> list[np.ndarray]:
    """Each part's points (skin-local) on the smiling face (head turn not applied); ``jaw``:
    the jaw's rigid motion (face frame, ``usdsmile.mesh.attach.jaw_transform``) or None;
    ``eyeballs`` (face frame) keep the surface-attached films off them, as transfer does."""
    out = []
    for part in parts:
        att = part.attachment
        if att.mode == "surface" and att.binding is not None:
            out.append(part.points + attach.surface_offsets(att.binding, skin_points, skin_offsets, eyeballs,
                                                            rig.frame, attach.ROOT_DISTANCE * face_size(rig)))
        elif att.mode == "jaw" and jaw is not None:
            off = attach.jaw_offsets(to_face(part.points, rig.frame), jaw, att.jaw_weights)
            out.append(part.points + vectors_to_mesh(off, rig.frame))
        elif att.mode == "eye" and part.centre is not None and att.key_point in smiling_keypoints:
            c = to_face(part.centre[None], rig.frame)[0]
            r_face = attach.gaze_rotation(c, rig.keypoints[att.key_point].neutral, smiling_keypoints[att.key_point])
            local = to_face(part.points, rig.frame)
            turned = attach.rotate_about(local, c, r_face)
            out.append(part.points + vectors_to_mesh(turned - local, rig.frame))
        else:
            out.append(part.points)
    return out
