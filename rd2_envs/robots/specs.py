"""Robot specifications: where each URDF comes from, its flange, its rest configuration and its public kinematics.

The kinematic tables here (UR10 standard DH, KR 60-3 joint origins, Panda joint origins) are the published numbers
the URDFs were written from; :func:`rd2_envs.robots.kinematics.table_forward_kinematics` evaluates them with numpy so
tests can check every URDF link frame against them. Joint limits, speeds and torques are read from the URDF at load
time (one place), so they are not repeated here.

Rest configurations put the flange pointing down at the task's start pose (the env places the robot base so that the
rest configuration holds the piece at the nominal start pose), elbow up and away from the three singularities
(wrist axes aligned, wrist centre on the first axis, arm stretched); :func:`rd2_envs.robots.kinematics.manipulability`
is checked at rest in the tests.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable

import numpy as np

URDF_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "urdf")


@dataclasses.dataclass(frozen=True)
class JointOrigin:
    """One row of a joint-origin table: the joint frame in its parent's frame at ``q = 0`` and its axis.

    :param xyz: translation (m) of the joint frame in the parent link frame.
    :param rpy: fixed roll-pitch-yaw (rad) of the joint frame in the parent link frame (URDF convention).
    :param axis: unit rotation axis in the joint frame (``None`` for a fixed joint).
    """

    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] | None = (0.0, 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    """Everything the arm mount needs to know about one robot.

    :param name: registry name (``AssemblyEnv(robot=name)``).
    :param title: human-readable name for tables.
    :param urdf: callable returning the path of the URDF to load (the Panda's is derived from ``pybullet_data``).
    :param flange_link: name of the flange link (tool mounting face, z out of the flange).
    :param rest: rest configuration (rad), one value per revolute joint, in URDF order.
    :param table: the published kinematics as joint-origin rows (revolute joints, then fixed joints to the flange).
    :param base_yaw: yaw (rad) of the robot base about the world z axis relative to the task frame: the robot stands
        on the side of the assembly that keeps its links clear of the fixture.
    :param notes: caveats of the model (e.g. placeholder inertias).
    :param inertia_from_file: load the URDF's link inertias (``URDF_USE_INERTIA_FROM_FILE``); ``False`` lets PyBullet
        estimate them from the collision shapes (for the Panda, whose URDF inertias are placeholders).
    """

    name: str
    title: str
    urdf: Callable[[], str]
    flange_link: str
    rest: tuple[float, ...]
    table: tuple[JointOrigin, ...]
    base_yaw: float = 0.0
    notes: str = ""
    inertia_from_file: bool = True

    @property
    def dof(self) -> int:
        """Number of revolute joints."""
        return len(self.rest)


def _file(name: str) -> Callable[[], str]:
    def path() -> str:
        return os.path.join(URDF_DIR, name)

    return path


def _dh_rows(d: list[float], a: list[float], alpha: list[float]) -> tuple[JointOrigin, ...]:
    """Standard DH -> joint-origin rows: joint ``i+1`` sits at ``Tz(d_i) Tx(a_i) Rx(alpha_i)`` of link ``i``."""
    rows = [JointOrigin((0.0, 0.0, 0.0))]
    for i in range(len(d)):
        rows.append(JointOrigin((a[i], 0.0, d[i]), (alpha[i], 0.0, 0.0), None if i == len(d) - 1 else (0.0, 0.0, 1.0)))
    return tuple(rows)


#: UR10 (CB3) standard DH parameters (Universal Robots' published table).
UR10_DH = {
    "d": [0.1273, 0.0, 0.0, 0.163941, 0.1157, 0.0922],
    "a": [0.0, -0.612, -0.5723, 0.0, 0.0, 0.0],
    "alpha": [math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0],
}

_DEG = math.pi / 180.0

#: KUKA KR 60-3 joint origins at the zero pose (all frames parallel to the base), axes A1..A6, flange +90 deg about y.
KR60_TABLE = (
    JointOrigin((0.0, 0.0, 0.0), axis=(0.0, 0.0, -1.0)),
    JointOrigin((0.35, 0.0, 0.815), axis=(0.0, 1.0, 0.0)),
    JointOrigin((0.85, 0.0, 0.0), axis=(0.0, 1.0, 0.0)),
    JointOrigin((0.465, 0.0, 0.145), axis=(-1.0, 0.0, 0.0)),
    JointOrigin((0.355, 0.0, 0.0), axis=(0.0, 1.0, 0.0)),
    JointOrigin((0.17, 0.0, 0.0), axis=(-1.0, 0.0, 0.0)),
    JointOrigin((0.0, 0.0, 0.0), (0.0, math.pi / 2, 0.0), axis=None),
)

#: Franka Panda joint origins (Franka's published modified-DH kinematics as in ``pybullet_data``'s panda.urdf);
#: the flange ``panda_link8`` is 0.107 m along joint 7's axis.
PANDA_TABLE = (
    JointOrigin((0.0, 0.0, 0.333)),
    JointOrigin((0.0, 0.0, 0.0), (-math.pi / 2, 0.0, 0.0)),
    JointOrigin((0.0, -0.316, 0.0), (math.pi / 2, 0.0, 0.0)),
    JointOrigin((0.0825, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)),
    JointOrigin((-0.0825, 0.384, 0.0), (-math.pi / 2, 0.0, 0.0)),
    JointOrigin((0.0, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)),
    JointOrigin((0.088, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)),
    JointOrigin((0.0, 0.0, 0.107), axis=None),
)


def _panda_urdf() -> str:
    from rd2_envs.robots.panda import panda_arm_urdf

    return panda_arm_urdf()


ROBOTS: dict[str, RobotSpec] = {
    "panda": RobotSpec(
        name="panda",
        title="Franka Panda",
        urdf=_panda_urdf,
        flange_link="panda_link8",
        # Franka's "ready" pose (0, -45, 0, -135, 0, 90, 45 deg): flange pointing down 0.31 m in front of the base,
        # 0.59 m up, elbow up, every joint at least 45 deg inside its range
        rest=(0.0, -0.25 * math.pi, 0.0, -0.75 * math.pi, 0.0, 0.5 * math.pi, 0.25 * math.pi),
        table=PANDA_TABLE,
        notes="pybullet_data's panda.urdf without its hand (the task's tool replaces it); its link inertias are "
        "placeholders (0.1 kg m^2), so PyBullet estimates them from the collision meshes.",
        inertia_from_file=False,
    ),
    "ur10": RobotSpec(
        name="ur10",
        title="UR10",
        urdf=_file("ur10.urdf"),
        flange_link="tool0",
        # (0, -108, 99, -81, -90, 0) deg: flange pointing down 0.49 m in front of and 0.16 m beside the base, 0.71 m
        # up; elbow up and bent 81 deg from stretched, wrist 2 at 90 deg (far from the wrist singularity at 0)
        rest=(0.0, -0.6 * math.pi, 0.55 * math.pi, -0.45 * math.pi, -0.5 * math.pi, 0.0),
        table=_dh_rows(UR10_DH["d"], UR10_DH["a"], UR10_DH["alpha"]),
        notes="simple cylinder geometry; masses from the UR10 datasheet, inertias of solid cylinders.",
    ),
    "kr60": RobotSpec(
        name="kr60",
        title="KUKA KR60",
        urdf=_file("kr60.urdf"),
        flange_link="tool0",
        # A1..A6 = (0, -75, 110, 0, 55, 0) deg: flange pointing down 1.33 m in front of the base, 1.11 m up; arm bent
        # (A3 110 deg), A5 55 deg away from the wrist singularity at A5 = 0
        rest=(0.0, -75 * _DEG, 110 * _DEG, 0.0, 55 * _DEG, 0.0),
        table=KR60_TABLE,
        notes="simple cylinder geometry; 665 kg split over the links by estimate; joint torques are estimates.",
    ),
}


def get_robot(name: str) -> RobotSpec:
    """The spec of robot ``name``.

    :raises ValueError: for an unknown name (the message lists the robots).
    """
    try:
        return ROBOTS[name]
    except KeyError:
        raise ValueError(f"robot must be one of {sorted(ROBOTS)}, got {name!r}") from None


def rest_array(spec: RobotSpec) -> np.ndarray:
    """The rest configuration as a float array."""
    return np.asarray(spec.rest, dtype=np.float64)
