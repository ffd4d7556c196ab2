"""The units and rates every part of the environments shares: the control and physics rates, the action's speed
scale and the observation's force and torque scale. One module, so that the env, its mounts and the scripted
controller agree without importing each other.
"""

from __future__ import annotations

import math

#: policy rate (Hz): 25 Hz gives 0.8 mm per step at full speed, fine enough for a 2 mm / chamfer-sized search,
#: and keeps an episode (16 s) at 400 decisions
CONTROL_HZ = 25
#: physics substeps per control step: 500 Hz physics. Contact at 0 mm clearance is stable at 500 Hz with 20
#: solver iterations (tests/test_envs_physics.py); 1 kHz doubled the cost without changing the outcome.
SUBSTEPS = 20
PHYSICS_DT = 1.0 / (CONTROL_HZ * SUBSTEPS)
#: solver iterations per physics step (PyBullet default 50): 20 converged in the insertion probes, faster
SOLVER_ITERATIONS = 20
#: distance (m) beyond which Bullet drops a cached contact point; its default, 0.02, is sized for metre-scale scenes.
#: With it a lap-joint piece slid off the fixture's edge stayed held up by the edge's old contact points, and how long
#: depended on how the boxes' bounding boxes lay in the world (which Bullet also extends by this distance): turning
#: the whole assembly 2-45 degrees about the vertical took the scripted controller from 28 to 11-17 of 30 level-2
#: starts. At 1 mm (25 substeps of travel at full speed, half the lap joint's clearance) every yaw gives 20 of 20
#: (benchmarks/studies/world_yaw.py).
CONTACT_BREAKING_THRESHOLD = 0.001
#: maximum speed of the piece centre (m/s): 2 cm/s, the quasi-static range of force-guided assembly
MAX_LINEAR_SPEED = 0.02
#: maximum angular speed (rad/s): 5 deg/s, a level-5 tilt is undone in about a second
MAX_ANGULAR_SPEED = math.radians(5.0)
#: observation scale of the forces (N): the drive presses with up to about 65 N, sliding contacts read 1-20 N
FORCE_SCALE = 25.0
#: observation scale of the torques (Nm): forces at the piece act about 10 cm below the sensor
TORQUE_SCALE = 2.5
#: the scaled observation is clipped to +-OBS_LIMIT (a reading that large is a collision, not a measurement)
OBS_LIMIT = 10.0
#: contact force (N) at the sensor that stops the attempt: the rated force of a wrist F/T sensor of the class the
#: tasks assume (ATI Mini45: 580 N along z, 290 N sideways; the limit sits between), above which its reading is no
#: longer valid and a cell's protective stop ends the motion. Nominal insertions stay below 50 N robotless and
#: peak at about 200 N on the KR60; the limp KR60's 485 kg of links fall onto the piece with about 1 800 N.
CONTACT_FORCE_LIMIT = 500.0


__all__ = [
    "CONTACT_FORCE_LIMIT",
    "CONTROL_HZ",
    "FORCE_SCALE",
    "MAX_ANGULAR_SPEED",
    "MAX_LINEAR_SPEED",
    "OBS_LIMIT",
    "PHYSICS_DT",
    "SOLVER_ITERATIONS",
    "SUBSTEPS",
    "TORQUE_SCALE",
]
