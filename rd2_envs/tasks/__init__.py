"""Assembly tasks (geometry, goal, distance, levels). ``TASKS`` maps the ``task`` kwarg to a Task class."""

from __future__ import annotations

from rd2_envs.tasks.base import DISTANCE_ANGLE_DEG, DISTANCE_LENGTH, Level, Task
from rd2_envs.tasks.lap_joint import LapJoint
from rd2_envs.tasks.peg_in_hole import PegInHole

TASKS: dict[str, type[Task]] = {"lap_joint": LapJoint, "peg_in_hole": PegInHole}


def make_task(name: str) -> Task:
    """Instantiate the task named ``name`` (a key of :data:`TASKS`); unknown names raise ``ValueError``."""
    if name not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}, got {name!r}")
    return TASKS[name]()


__all__ = ["DISTANCE_ANGLE_DEG", "DISTANCE_LENGTH", "TASKS", "LapJoint", "Level", "PegInHole", "Task", "make_task"]
