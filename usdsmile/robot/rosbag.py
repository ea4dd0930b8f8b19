"""The rosbag2 file of a trajectory: one ``trajectory_msgs/msg/JointTrajectory`` message on
:data:`TOPIC`, written and read with the ``rosbags`` package (no ROS install; the ``robot`` extra).

A rosbag2 "file" is a folder (``metadata.yaml`` + an sqlite3 ``.db3``). It is written inside a
temporary folder beside the target (named as :mod:`usdsmile.core.atomic` names temporaries, so
a killed writer's leftover is recognised and swept by the next write) and renamed over it at
the end; an existing target is replaced only when it is itself a rosbag2 folder (it has a
``metadata.yaml``).
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from pathlib import Path

from usdsmile.core import atomic
from usdsmile.core.errors import MissingDependencyError, OutputError

TOPIC = "/usdsmile/joint_trajectory"
MSGTYPE = "trajectory_msgs/msg/JointTrajectory"
BAG_VERSION = 8  # rosbag2 metadata version (ROS 2 Jazzy reads 8 and 9)


def _rosbags():
    try:
        from rosbags.rosbag2 import Reader, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise MissingDependencyError("writing a rosbag2 file needs the rosbags package",
                                     hint="pip install 'usdsmile[robot]'") from None
    return Reader, Writer, get_typestore(Stores.ROS2_JAZZY)


def message(store, doc: dict):
    """The typed JointTrajectory of its JSON form (usdsmile.robot.trajectory.joint_trajectory)."""
    import numpy as np

    t = store.types
    point, dur = t["trajectory_msgs/msg/JointTrajectoryPoint"], t["builtin_interfaces/msg/Duration"]
    header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](**doc["header"]["stamp"]),
                                      frame_id=doc["header"]["frame_id"])
    points = [point(positions=np.asarray(p["positions"], dtype=np.float64),
                    velocities=np.asarray(p["velocities"], dtype=np.float64),
                    accelerations=np.asarray(p["accelerations"], dtype=np.float64),
                    effort=np.asarray(p["effort"], dtype=np.float64), time_from_start=dur(**p["time_from_start"]))
              for p in doc["points"]]
    return t[MSGTYPE](header=header, joint_names=list(doc["joint_names"]), points=points)


def check_available() -> None:
    """:class:`MissingDependencyError` now, before anything is done, if ``rosbags`` is missing
    (a dry run must not promise a bag the real run cannot write)."""
    _rosbags()


def check_target(path: Path, *, what: str = "output") -> None:
    if path.exists() and not (path.is_dir() and (path / "metadata.yaml").is_file()):
        raise OutputError("exists and is not a rosbag2 folder: not replacing it", file=str(path))
    if not path.parent.is_dir():
        raise OutputError(f"folder of the {what} does not exist", file=str(path))


def write(path, doc: dict) -> Path:
    """Write one JointTrajectory message (JSON form) as a rosbag2 folder at ``path``."""
    _, writer_cls, store = _rosbags()
    path = Path(path)
    check_target(path)
    atomic.remove_stale_temporaries(path)
    tmp = path.parent / f".{path.name}{atomic.TEMP_MARK}{os.getpid()}-{secrets.token_hex(4)}"
    try:
        tmp.mkdir()
        with writer_cls(tmp / path.name, version=BAG_VERSION) as writer:  # the .db3 is named after it
            conn = writer.add_connection(TOPIC, MSGTYPE, typestore=store)
            writer.write(conn, 0, store.serialize_cdr(message(store, doc), MSGTYPE))
        old = None
        with atomic.signals_held():  # a SIGTERM lands after the bag is in place and noted
            if path.exists():
                old = tmp.with_name(tmp.name + "-old")
                os.replace(path, old)
            os.replace(tmp / path.name, path)
            atomic.PUBLISHED.append(path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except OSError as exc:
        raise OutputError(f"could not write the rosbag2 folder: {exc.strerror or exc}", file=str(path)) from exc
    finally:
        with contextlib.suppress(OSError):
            if tmp.exists():
                shutil.rmtree(tmp)
    return path


def read(path) -> list[tuple[str, str, int, object]]:
    """(topic, msgtype, timestamp, message) of every message of a rosbag2 folder."""
    reader_cls, _, store = _rosbags()
    out = []
    with reader_cls(Path(path)) as reader:
        for conn, stamp, raw in reader.messages():
            out.append((conn.topic, conn.msgtype, stamp, store.deserialize_cdr(raw, conn.msgtype)))
    return out
