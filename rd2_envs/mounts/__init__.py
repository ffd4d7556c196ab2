"""Mounts: what holds the tool (robotless free-floating drive, or a robot arm). ``MOUNTS`` maps names to classes.

The arm mounts (``"panda"``, ``"ur10"``, ``"kr60"``) live in :mod:`rd2_envs.mounts.arm`; :func:`register_mount` adds
a mount of your own. :func:`make_mount` is what :class:`~rd2_envs.assembly_env.AssemblyEnv` calls with its
``robot`` kwarg. Importing this module imports pybullet (the drives step it).
"""

from __future__ import annotations

from typing import Any

from rd2_envs.mounts.arm import ARM_MOUNTS
from rd2_envs.mounts.base import Mount, Pose
from rd2_envs.mounts.robotless import RobotlessMount

#: name -> Mount subclass. ``None`` as a robot name means ``"robotless"``.
MOUNTS: dict[str, type[Mount]] = {"robotless": RobotlessMount, **ARM_MOUNTS}


def register_mount(name: str, cls: type[Mount]) -> None:
    """Add ``cls`` to :data:`MOUNTS` under ``name`` (re-registering the same class is a no-op).

    :raises ValueError: if ``name`` is taken by another class.
    """
    if MOUNTS.get(name, cls) is not cls:
        raise ValueError(f"mount name {name!r} is already registered to {MOUNTS[name].__name__}")
    MOUNTS[name] = cls


def make_mount(robot: str | None = None, **kwargs: Any) -> Mount:
    """Instantiate the mount named ``robot`` (``None`` -> ``"robotless"``).

    :param robot: a key of :data:`MOUNTS`.
    :param kwargs: forwarded to the mount's constructor.
    :raises ValueError: for an unknown name (the message lists the known ones).
    """
    name = "robotless" if robot is None else robot
    if not isinstance(name, str) or name not in MOUNTS:
        raise ValueError(f"robot must be None or one of {sorted(MOUNTS)}, got {robot!r}")
    return MOUNTS[name](**kwargs)


__all__ = ["MOUNTS", "Mount", "Pose", "RobotlessMount", "make_mount", "register_mount"]
