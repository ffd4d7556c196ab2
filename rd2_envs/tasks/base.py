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

from rd2_envs.parts import GripperSpec, PartSpec, make_static_body
from rd2_envs.spatial import FloatArray, quat_angle, rotvec_to_matrix

#: position error that counts as one unit of distance (m)
DISTANCE_LENGTH = 0.01
#: orientation error that counts as one unit of distance (deg)
DISTANCE_ANGLE_DEG = 10.0


def magnitude_range(name: str, value: Any, unit: str) -> tuple[float, float]:
    """``value`` as a finite ``(min, max)`` pair of magnitudes, ``0 <= min <= max``.

    :param name: the parameter's name, for the error
    :param unit: its unit, for the error
    :raises ValueError: naming ``name`` for anything else
    """
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        low = high = math.nan
    if not (math.isfinite(low) and math.isfinite(high) and 0.0 <= low <= high):
        raise ValueError(f"{name} must be (min, max) with 0 <= min <= max ({unit}), got {value!r}")
    return low, high


@dataclass(frozen=True)
class Level:
    """The distribution of the piece's initial offset from the start pose, in the task frame.

    Each lateral component (x, y) has a magnitude drawn uniformly in ``lateral`` and a random sign, so a level's
    starts surround the goal on every side: no constant motion reaches more than a quadrant of them. With
    ``radial``, ``lateral`` is instead the range of the offset's length, in a uniformly random direction (for a
    fit that is the same in every direction, where a diagonal push would reach a whole quadrant). The tilt
    components (about x, y) are drawn in ``[-tilt, tilt]``; the yaw (about z) has a magnitude in ``yaw`` and a
    random sign. Heights are not drawn: the env's guarded approach lowers the piece from the start pose until it
    touches the fixture (:meth:`rd2_envs.assembly_env.AssemblyEnv.reset`).

    :param lateral: ``(min, max)`` magnitude of the x and y offsets (m).
    :param tilt: half range of the rotation-vector components about x and y (rad).
    :param yaw: ``(min, max)`` magnitude of the rotation about z (rad).
    :param radial: whether ``lateral`` bounds the offset's length (direction uniform) rather than each component.
    """

    lateral: tuple[float, float]
    tilt: float
    yaw: tuple[float, float]
    radial: bool = False

    @classmethod
    def mm_deg(
        cls, lateral_mm: tuple[float, float], tilt_deg: float, yaw_deg: tuple[float, float], radial: bool = False
    ) -> Level:
        """A level from ranges in millimetres and degrees (how the level tables are written)."""
        lo, hi = (float(v) * 1e-3 for v in lateral_mm)
        ylo, yhi = (math.radians(float(v)) for v in yaw_deg)
        return cls((lo, hi), math.radians(float(tilt_deg)), (ylo, yhi), radial)

    def sample(self, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
        """Draw ``(linear_offset, rotation_vector)``: magnitudes uniform in their ranges, signs uniform."""
        signs = rng.choice((-1.0, 1.0), 3)
        magnitudes = rng.uniform(self.lateral[0], self.lateral[1], 2)
        if self.radial:
            direction = rng.uniform(0.0, 2.0 * math.pi)
            lateral = magnitudes[0] * np.array([math.cos(direction), math.sin(direction)])
        else:
            lateral = signs[:2] * magnitudes
        tilt = rng.uniform(-1.0, 1.0, 2) * self.tilt
        yaw = signs[2] * rng.uniform(self.yaw[0], self.yaw[1])
        return np.array([lateral[0], lateral[1], 0.0]), np.array([tilt[0], tilt[1], yaw])


@dataclass(frozen=True)
class SeatTolerance:
    """When a piece counts as assembled: seated on its seat, laterally within the fit, square to the fixture.

    :param depth: how far (m) above its seat the piece may still be (along the insertion axis).
    :param lateral: largest x and y error (m) of a seated piece: half the fit's clearance, plus the contact
        penetration Bullet allows.
    :param angle: largest orientation error (rad).
    """

    depth: float
    lateral: float
    angle: float


class Task(abc.ABC):
    """One assembly: a static fixture, a moving piece held by a gripper, a goal pose of the piece centre.

    Subclasses set the class attributes; the methods are shared. The goal orientation is the task frame's.
    """

    #: registry name (``AssemblyEnv(task=name)``)
    name: str = "abstract"
    #: the name in the registered env ids (``rd2_envs/<id_name>-L<level>-v0``)
    id_name: str = "Abstract"
    #: the spelling of the command line (``rd2 evaluate --task <label>``)
    label: str = "abstract"
    #: the name in tables and plots
    title: str = "Abstract"
    #: per lateral axis, which way the entry lies from the centre of pressure of a contact (-1: away from it), a
    #: property of the joint's geometry that a force-guided search uses (``ScriptedController.cop_sign``)
    cop_sign: tuple[float, float] = (-1.0, -1.0)
    #: the gripper that holds this task's piece (frame at the sensing face)
    gripper: GripperSpec
    #: the moving piece (frame at its centre, axes aligned with the task frame at the goal)
    piece: PartSpec
    #: the static fixture (frame = task frame)
    fixture: PartSpec
    #: piece centre at the goal, task frame (m)
    goal_position: tuple[float, float, float]
    #: the start pose is the goal lifted by this much along task z (m): clear of the fixture at every level's
    #: offset, a few millimetres above the first possible contact
    approach_height: float
    #: height (m) of the piece centre above the goal at which an aligned piece enters the fixture: the guarded
    #: approach stops here when it meets nothing on the way (a start within the fit's clearance)
    entry_height: float
    #: when the piece is assembled (:meth:`is_seated`); success, the bonus and termination mean seated
    seat: SeatTolerance
    #: the paper's threshold: ``d <= eps`` implies seated (``eps`` distance units are ``eps`` cm and ``10 eps`` deg)
    eps: float
    #: level number -> initial offset ranges
    levels: dict[int, Level]
    #: the Coulomb friction coefficient of the piece on the fixture (the contact's; the fixture's own is 1)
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

    def is_seated(self, p_task: FloatArray, q_task: FloatArray) -> bool:
        """Whether a piece at ``(p_task, q_task)`` (task frame) is assembled: within :attr:`seat` of its seat."""
        x, y, z = (float(c) for c in p_task)
        gx, gy, gz = self.goal_position
        return (
            z - gz <= self.seat.depth
            and abs(x - gx) <= self.seat.lateral
            and abs(y - gy) <= self.seat.lateral
            and quat_angle(q_task) <= self.seat.angle
        )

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

    def is_far(self, p_task: FloatArray) -> bool:
        """True when the piece centre is more than 15 cm from the goal: further than any control step moves it from
        the search region, so only a simulation failure puts it there."""
        return self._goal_offset(p_task) > 0.15

    def is_lost(self, p_task: FloatArray) -> bool:
        """True when the piece is where no valid simulation puts it: far away, or through the fixture's floor.

        The goal is seated on a bottom face, so a piece centre more than 5 mm below the goal has tunnelled.
        """
        return self.is_far(p_task) or float(p_task[2]) - self.goal_position[2] < -5e-3
