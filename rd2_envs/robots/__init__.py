"""Robot models for the arm mounts: specs (URDF, flange, rest configuration, public kinematics) and kinematics.

``ROBOTS`` maps ``"panda"``, ``"ur10"``, ``"kr60"`` to their :class:`~rd2_envs.robots.specs.RobotSpec`. The UR10 and
KR 60-3 URDFs in ``urdf/`` were written from the public kinematics (UR10 standard DH; KR 60-3 joint origins), the
Panda is ``pybullet_data``'s without its hand. Importing this package does not import pybullet.
"""

from __future__ import annotations

from rd2_envs.robots.specs import ROBOTS, JointOrigin, RobotSpec, get_robot

__all__ = ["ROBOTS", "JointOrigin", "RobotSpec", "get_robot"]
