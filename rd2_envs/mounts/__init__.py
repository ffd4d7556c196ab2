"""Mounts: what holds the tool (robotless free-floating drive, or a robot arm). ``MOUNTS`` maps names to classes.

Arm mounts live in :mod:`rd2_envs.mounts.arm` and register by name (``"panda"``, ``"ur10"``, ``"kr60"``) with
:func:`register_mount` when that module is imported; :func:`make_mount` imports it on the first request for a
name it does not know yet. :func:`make_mount` is what :class:`~rd2_envs.assembly_env.AssemblyEnv` calls with its
``robot`` kwarg. Importing this module does not import pybullet.
"""

from __future__ import annotations

import importlib
from typing import Any

from rd2_envs.mounts.base import Mount, Pose
from rd2_envs.mounts.robotless import RobotlessMount

#: name -> Mount subclass. ``None`` as a robot name means ``"robotless"``.
MOUNTS: dict[str, type[Mount]] = {"robotless": RobotlessMount}


#: modules that register more mounts when imported (looked up lazily so a missing optional module costs nothing)
PLUGIN_MODULES = ("rd2_envs.mounts.arm",)


def register_mount(name: str, cls: type[Mount]) -> None:
    """Add ``cls`` to :data:`MOUNTS` under ``name`` (re-registering the same class is a no-op).

    :raises ValueError: if ``name`` is taken by another class.
    """
    if MOUNTS.get(name, cls) is not cls:
        raise ValueError(f"mount name {name!r} is already registered to {MOUNTS[name].__name__}")
    MOUNTS[name] = cls


def _load_plugins() -> None:
    for module in PLUGIN_MODULES:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as error:
            if error.name != module:  # the module exists but one of its imports is missing: a real error
                raise


def make_mount(robot: str | None = None, **kwargs: Any) -> Mount:
    """Instantiate the mount named ``robot`` (``None`` -> ``"robotless"``).

    :param robot: a key of :data:`MOUNTS`.
    :param kwargs: forwarded to the mount's constructor.
    :raises ValueError: for an unknown name (the message lists the known ones).
    """
    name = "robotless" if robot is None else robot
    if isinstance(name, str) and name not in MOUNTS:
        _load_plugins()
    if not isinstance(name, str) or name not in MOUNTS:
        raise ValueError(f"robot must be None or one of {sorted(MOUNTS)}, got {robot!r}")
    return MOUNTS[name](**kwargs)


__all__ = ["MOUNTS", "Mount", "Pose", "RobotlessMount", "make_mount", "register_mount"]
