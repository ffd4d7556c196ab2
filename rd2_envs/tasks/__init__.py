"""Assembly tasks (geometry, goal, distance, levels). ``TASKS`` maps the ``task`` kwarg to a Task class."""

from __future__ import annotations

import numpy as np

from rd2_envs.tasks.base import DISTANCE_ANGLE_DEG, DISTANCE_LENGTH, Level, Task
from rd2_envs.tasks.lap_joint import LapJoint
from rd2_envs.tasks.peg_in_hole import PegInHole

TASKS: dict[str, type[Task]] = {"lap_joint": LapJoint, "peg_in_hole": PegInHole}


def level_table() -> str:
    """The initial-offset ranges of every task and level as a Markdown table (mm and degrees, task frame)."""
    lines = [
        "| task | level | x, y (mm) | extra height z (mm) | tilt x, y (deg) | yaw z (deg) |",
        "|---|---|---|---|---|---|",
    ]
    for name, cls in TASKS.items():
        for number, level in sorted(cls.levels.items()):
            lin = np.asarray(level.linear) * 1e3
            ang = np.degrees(level.angular)
            cells = [name, str(number), f"+-{lin[0]:g}, +-{lin[1]:g}", f"0..{lin[2]:g}", f"+-{ang[0]:g}, +-{ang[1]:g}"]
            lines.append("| " + " | ".join([*cells, f"+-{ang[2]:g}"]) + " |")
    return "\n".join(lines)


def make_task(name: str) -> Task:
    """Instantiate the task named ``name`` (a key of :data:`TASKS`); unknown names raise ``ValueError``."""
    if name not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}, got {name!r}")
    return TASKS[name]()


__all__ = [
    "DISTANCE_ANGLE_DEG",
    "DISTANCE_LENGTH",
    "TASKS",
    "LapJoint",
    "Level",
    "PegInHole",
    "Task",
    "level_table",
    "make_task",
]
