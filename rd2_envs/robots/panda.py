"""The Franka Panda arm from ``pybullet_data`` without its hand, so the task's own tool can be mounted at the flange."""

from __future__ import annotations

import os
import tempfile

_HAND_START = '<joint name="panda_hand_joint"'


def panda_source_urdf() -> str:
    """Path of ``pybullet_data/franka_panda/panda.urdf``."""
    import pybullet_data

    return os.path.join(pybullet_data.getDataPath(), "franka_panda", "panda.urdf")


def panda_arm_urdf() -> str:
    """Write (once per process) the Panda arm without hand and fingers; return its path.

    Links ``panda_link0`` .. ``panda_link8`` (the flange) are kept verbatim; mesh paths are made absolute so the
    file loads from anywhere. The flange stays where Franka puts it (0.107 m beyond joint 7).
    """
    cached = getattr(panda_arm_urdf, "_path", None)
    if cached is not None and os.path.exists(cached):
        return cached
    source = panda_source_urdf()
    with open(source, encoding="utf-8") as handle:
        text = handle.read()
    cut = text.index(_HAND_START)
    meshes = os.path.join(os.path.dirname(source), "meshes")
    arm = text[:cut].replace("package://meshes", meshes) + "</robot>\n"
    folder = tempfile.mkdtemp(prefix="rd2_panda_")
    path = os.path.join(folder, "panda_arm.urdf")
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(arm)
    panda_arm_urdf._path = path  # type: ignore[attr-defined]
    return path
