"""Assembly tasks (geometry, goal, distance, levels). ``TASKS`` maps the ``task`` kwarg to a Task class.

Each Task class carries every spelling of its name (``name``, ``id_name``, ``label``, ``title``); everything else
derives its tables from ``TASKS``.
"""

from __future__ import annotations

import math

from rd2_envs.tasks.base import DISTANCE_ANGLE_DEG, DISTANCE_LENGTH, Level, Task
from rd2_envs.tasks.lap_joint import LapJoint
from rd2_envs.tasks.peg_in_hole import PegInHole

TASKS: dict[str, type[Task]] = {"lap_joint": LapJoint, "peg_in_hole": PegInHole}


def level_table() -> str:
    """The initial-offset ranges of every task and level as a Markdown table (mm and degrees, task frame).

    Lateral and yaw offsets have a magnitude in the range and a random sign (or direction); the tilt is drawn in
    ``+-tilt``.
    """
    lines = [
        "| task | level | lateral offset (mm) | tilt x, y (deg) | yaw z (deg, either sign) |",
        "|---|---|---|---|---|",
    ]
    for name, cls in TASKS.items():
        for number, level in sorted(cls.levels.items()):
            lo, hi = (v * 1e3 for v in level.lateral)
            ylo, yhi = (math.degrees(v) for v in level.yaw)
            lateral = f"{lo:g}..{hi:g} " + ("in any direction" if level.radial else "in x and in y, either sign")
            cells = [name, str(number), lateral, f"+-{math.degrees(level.tilt):g}", f"{ylo:g}..{yhi:g}"]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def task_by_label(label: str) -> type[Task]:
    """The Task class whose command-line spelling is ``label`` (``"lap-joint"``, ``"peg-in-hole"``).

    :raises ValueError: naming the labels there are
    """
    for cls in TASKS.values():
        if cls.label == label:
            return cls
    raise ValueError(f"task must be one of {sorted(cls.label for cls in TASKS.values())}, got {label!r}")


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
    "task_by_label",
]
