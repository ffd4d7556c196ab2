"""The Task interface: geometry, goal, distance, success and difficulty levels of one assembly (no robot code).

All task quantities are in the **task frame**: the frame of the assembly (the static fixture), origin at the
fixture's reference point, z pointing away from the fixture (up in the default placement). The env places the
task frame in the world (``target_pose``); the Task never sees the mount.

Distance (the paper's ``|g - x|``): ``d = |p - p_goal| / 1 cm + angle / 10 deg``, i.e. 1 cm of position error
weighs as much as 10 degrees of orientation error (the authors' earlier code used ``|dp| + 0.05 * angle``).
Centimetres keep the per-step reward ``-d`` of order one: episodes start about 2-3 cm from the goal.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rd2_envs.spatial import FloatArray, quat_angle, rotvec_to_matrix
from rd2_envs.tool import GripperSpec, PartSpec, make_static_body

#: position error that counts as one unit of distance (m)
DISTANCE_LENGTH = 0.01
#: orientation error that counts as one unit of distance (deg)
DISTANCE_ANGLE_DEG = 10.0


@dataclass(frozen=True)
class Level:
    """Ranges of the uniform initial offset of the piece from the start pose, per axis of the task frame.

    :param linear: (x, y, z) in metres: x and y are drawn in ``[-x, x]``, ``[-y, y]``; z is extra height, drawn
        in ``[0, z]``, so that no start is closer to the fixture than the task's approach height.
    :param angular: (x, y, z) half ranges of the rotation vector components in radians.
    """

    linear: tuple[float, float, float]
    angular: tuple[float, float, float]

    @classmethod
    def mm_deg(cls, linear_mm: tuple[float, float, float], angular_deg: tuple[float, float, float]) -> Level:
        """A level from half ranges in millimetres and degrees (how the level tables are written)."""
        lin = tuple(float(v) * 1e-3 for v in linear_mm)
        ang = tuple(float(np.deg2rad(v)) for v in angular_deg)
        return cls((lin[0], lin[1], lin[2]), (ang[0], ang[1], ang[2]))

    def sample(self, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
        """Draw ``(linear_offset, rotation_vector)`` uniformly within the ranges."""
        lin = rng.uniform([-1.0, -1.0, 0.0], 1.0) * np.asarray(self.linear)
        ang = rng.uniform(-1.0, 1.0, 3) * np.asarray(self.angular)
        return lin, ang


class Task(abc.ABC):
    """One assembly: a static fixture, a moving piece held by a gripper, a goal pose of the piece centre.

    Subclasses set the class attributes; the methods are shared. The goal orientation is the task frame's.
    """

    #: registry name (``AssemblyEnv(task=name)``)
    name: str = "abstract"
    #: the gripper that holds this task's piece (frame at the sensing face)
    gripper: GripperSpec
    #: the moving piece (frame at its centre, axes aligned with the task frame at the goal)
    piece: PartSpec
    #: the static fixture (frame = task frame)
    fixture: PartSpec
    #: piece centre at the goal, task frame (m)
    goal_position: tuple[float, float, float]
    #: the start pose is the goal lifted by this much along task z (m): the piece just above the entry
    approach_height: float
    #: success when ``d <= eps`` (distance units, see the module docstring)
    eps: float
    #: level number -> initial offset ranges
    levels: dict[int, Level]
    #: nominal Coulomb friction coefficient of piece and fixture
    friction: float

    def build(self, client: Any, position: FloatArray, orientation: FloatArray) -> int:
        """Create the fixture in ``client`` with the task frame at world ``(position, orientation)``; return its id."""
        return make_static_body(client, self.fixture, position, orientation)

    def level(self, level: int) -> Level:
        """The offset ranges of ``level``; unknown levels raise a ``ValueError`` naming the known ones."""
        if level not in self.levels:
            raise ValueError(f"level must be one of {sorted(self.levels)} for task {self.name!r}, got {level!r}")
        return self.levels[level]

    def start_pose(self, linear_offset: FloatArray, angular_offset: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Piece-centre pose ``(p, R)`` in the task frame: the goal lifted by ``approach_height``, then offset."""
        p = np.asarray(self.goal_position, dtype=np.float64) + np.array([0.0, 0.0, self.approach_height])
        return p + np.asarray(linear_offset, dtype=np.float64), rotvec_to_matrix(angular_offset)

    def errors(self, p_task: FloatArray, q_task: FloatArray) -> tuple[float, float, float]:
        """``(d, position error in mm, orientation error in deg)`` of a piece pose given in the task frame."""
        dp = self._goal_offset(p_task)
        angle = math.degrees(quat_angle(q_task))
        return dp / DISTANCE_LENGTH + angle / DISTANCE_ANGLE_DEG, dp * 1e3, angle

    def _goal_offset(self, p_task: FloatArray) -> float:
        """``|p_task - goal|`` (m), in plain floats: it runs every control step."""
        x, y, z = (float(c) for c in p_task)
        gx, gy, gz = self.goal_position
        return math.sqrt((x - gx) ** 2 + (y - gy) ** 2 + (z - gz) ** 2)

    def is_lost(self, p_task: FloatArray) -> bool:
        """True when the piece is where no valid simulation puts it: far away, or through the fixture's floor.

        The goal is seated on a bottom face, so a piece centre more than 5 mm below the goal has tunnelled.
        """
        return self._goal_offset(p_task) > 0.15 or float(p_task[2]) - self.goal_position[2] < -5e-3
