"""The poses a smile is measured between: a face's key points, from a rigged asset (evaluated
through the rig's bindings on its mesh, in the neutral rig's face frame) or from a key-point
file in face-frame coordinates (the paper's Table 4 layout holds both poses and the head
rotation). A face's own blend shapes give poses too (:mod:`usdsmile.rigshapes`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usdsmile.core import keypoints_io
from usdsmile.core.errors import InputError, UsageError
from usdsmile.core.frame import to_face
from usdsmile.core.model import FaceRig
from usdsmile.usd.usdio import USD_SUFFIXES


@dataclass(frozen=True)
class Pose:
    labels: tuple[str, ...]
    positions: np.ndarray  # (n, 3) face frame
    source: str
    rotation: np.ndarray | None = None
    rotation_order: str = "XYZ"
    smiling: np.ndarray | None = None  # Table 4 layout: the second pose


def is_usd(path: str | Path) -> bool:
    return Path(path).suffix.lower() in USD_SUFFIXES


def pose_from_table(path: str | Path) -> Pose:
    table = keypoints_io.read(path)
    if table.vertices and not table.positions:
        raise InputError("a pose needs positions, not vertex indices", file=str(path))
    labels = tuple(l for l in table.labels if l in table.positions)
    pos = np.array([table.positions[l] for l in labels])
    smiling = np.array([table.smiling[l] for l in labels]) if table.smiling else None
    return Pose(labels, pos, str(path), table.rotation, table.rotation_order, smiling)


def pose_from_asset(path: str | Path, reference: FaceRig | None = None, *,
                    rig_path: str | None = None) -> tuple[Pose, FaceRig]:
    """The key points of a rigged asset's mesh, in ``reference``'s face frame (default: its own);
    ``rig_path``: the rig, in a stage that has several (``--pose-rig``)."""
    from usdsmile.usd.rigchecks import check_rest_pose
    from usdsmile.usd.usdio import check_bindings, open_stage, read_mesh, read_rig

    stage = open_stage(path)
    rig = read_rig(stage, rig_path, flag="--pose-rig")
    mesh = read_mesh(stage, rig.mesh)
    check_bindings(rig, mesh)
    if reference is None:  # the neutral pose: its mesh is the rig's rest pose
        check_rest_pose(rig, mesh)
    return Pose(rig.labels, keypoints_on(rig, mesh.points, reference), str(path)), rig


def keypoints_on(rig: FaceRig, points: np.ndarray, reference: FaceRig | None = None) -> np.ndarray:
    """(n, 3) key points (``rig.labels``) on mesh ``points`` through the rig's bindings, in
    ``reference``'s face frame (default: the rig's); unbound ones (pupils on eye prims) at
    their stored neutral position."""
    ref = reference or rig
    local = []
    for label in rig.labels:
        kp = rig.keypoints[label]
        if kp.binding.on_mesh:
            local.append(kp.binding.position(points))
        else:
            local.append(np.asarray(kp.neutral) @ rig.frame[:3, :3] + rig.frame[3, :3])
    return to_face(np.array(local), ref.frame)


def load_poses(neutral: str | Path, smiling: str | Path | None, *,
               rig_path: str | None = None) -> tuple[Pose, Pose]:
    """The neutral and smiling poses (``rig_path``: the rig in rigged pose assets that have several)."""
    if is_usd(neutral):
        if smiling is None:
            raise UsageError("a rigged neutral asset needs a SMILING pose")
        n_pose, n_rig = pose_from_asset(neutral, rig_path=rig_path)
        s_pose = pose_from_asset(smiling, reference=n_rig, rig_path=rig_path)[0] if is_usd(smiling) \
            else pose_from_table(smiling)
        return n_pose, s_pose
    n_pose = pose_from_table(neutral)
    if smiling is None:
        if n_pose.smiling is None:
            raise UsageError(f"{neutral} holds one pose: give the SMILING pose too")
        return n_pose, Pose(n_pose.labels, n_pose.smiling, str(neutral), n_pose.rotation, n_pose.rotation_order)
    s_pose = pose_from_asset(smiling, rig_path=rig_path)[0] if is_usd(smiling) else pose_from_table(smiling)
    return n_pose, s_pose
