"""The held tool: F/T sensor plate + gripper + the task's piece, built as one PyBullet multibody.

Every mount (robotless or arm) builds the tool with :func:`build_tool`, so the wrench means the same thing
everywhere. Structure of the multibody::

    base  (link -1): sensor plate  -- the robotless sensor frame; mounts drive or attach this link
    link 0         : gripper       -- fixed joint with the F/T sensor enabled (the sensing face)
    link 1         : piece         -- fixed to the gripper; its link frame is the piece centre frame
    link 2..       : extra convex parts of the piece (e.g. a tapered tip), fixed to link 1, no mass

Frames: the sensor frame is the base link frame, origin at the sensing face (the joint to the gripper), z axis
pointing from the gripper towards the sensor (up when the tool points down at the fixture). PyBullet places a
multibody base at its centre of mass, so the base's inertial frame is shifted up by half the plate thickness
(:attr:`Tool.base_T_sensor` handles it).

The sensor reading of PyBullet's joint F/T sensor on link 0 is the wrench the base applies to the gripper subtree,
in link 0's inertial frame, torque about link 0's centre of mass (verified against known loads in
``tests/test_envs_physics.py``). :meth:`Tool.read_wrench` turns it into the external load on the payload
(gripper + piece), gravity compensated with the known payload mass and centre of mass, in the sensor frame with
the torque about the sensor origin.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rd2_envs.console import quiet_import
from rd2_envs.parts import Box, GripperSpec, PartSpec, box_inertia, hull_visual, shape_ids
from rd2_envs.spatial import FloatArray, quat_to_matrix, wrench_transform

pybullet = quiet_import("pybullet")

IDENTITY_Q = np.array([0.0, 0.0, 0.0, 1.0])
GRAVITY = np.array([0.0, 0.0, -9.81])


#: The F/T sensor plate: about 2 kg (the paper's tool model), 40 mm thick disc approximated by a box.
SENSOR_PLATE = PartSpec(boxes=(Box((0.04, 0.04, 0.02)),), mass=2.0, rgba=(0.2, 0.2, 0.2, 1.0))


@dataclass
class Tool:
    """A built tool in one client. Read the wrench with :meth:`read_wrench`; frames are documented in the module."""

    client: Any
    body: int
    piece_link: int
    #: pose of the sensor frame in the base's inertial frame (what PyBullet calls the base pose)
    base_T_sensor: tuple[FloatArray, FloatArray]
    #: pose of the piece centre frame in the sensor frame
    sensor_T_piece: tuple[FloatArray, FloatArray]
    #: link 0's inertial frame (where PyBullet reports the joint wrench) in the sensor frame
    sensor_T_gripper_com: tuple[FloatArray, FloatArray]
    payload_mass: float
    #: centre of mass of gripper + piece in the sensor frame
    payload_com: FloatArray
    total_mass: float
    sensor_joint: int = 0
    _X_reading: FloatArray = field(default_factory=lambda: np.eye(6))

    def __post_init__(self) -> None:
        p, q = self.sensor_T_gripper_com
        # cached: the joint reading is expressed at the gripper's centre of mass, a fixed frame of the tool
        self._X_reading = -wrench_transform(quat_to_matrix(q), p)
        self._com = tuple(float(c) for c in self.payload_com)
        # bound once: BulletClient builds a new partial on every attribute access
        cid = {"physicsClientId": self.client._client}
        self._joint_state = functools.partial(pybullet.getJointState, **cid)
        self._base_pose = functools.partial(pybullet.getBasePositionAndOrientation, **cid)

    def sensor_pose(self) -> tuple[FloatArray, FloatArray]:
        """World pose ``(p, R)`` of the sensor frame (rotation as a matrix)."""
        pos, quat = self.client.getBasePositionAndOrientation(self.body)
        R = quat_to_matrix(quat)
        return np.asarray(pos) + R @ self.base_T_sensor[0], R

    def gravity_wrench(self, R_world_sensor: FloatArray) -> FloatArray:
        """Wrench of the payload's weight, sensor frame, torque about the sensor origin."""
        f = self.payload_mass * (R_world_sensor.T @ GRAVITY)
        return np.concatenate([f, np.cross(self.payload_com, f)])

    def read_wrench(self) -> FloatArray:
        """External wrench on gripper + piece (N, Nm), gravity compensated, sensor frame, torque about its origin.

        Quasi-static: the payload's inertial forces are not removed (they are small at the commanded speeds).
        Called every physics substep, so the weight is computed with plain floats (equal to
        :meth:`gravity_wrench`, which is the readable version).
        """
        return self.wrench_from_reaction(self._joint_state(self.body, self.sensor_joint)[2])

    def wrench_from_reaction(self, reaction: Any) -> FloatArray:
        """:meth:`read_wrench` for a given raw joint reading (6,), e.g. the mean over a control step's substeps.

        The weight is compensated with the tool's current orientation.
        """
        x, y, z, w = self._base_pose(self.body)[1]
        # gravity (0, 0, -g) in the sensor frame is -g times the third row of R_world_sensor
        mg = -self.payload_mass * 9.81
        fx, fy, fz = mg * 2 * (x * z - y * w), mg * 2 * (y * z + x * w), mg * (1 - 2 * (x * x + y * y))
        cx, cy, cz = self._com
        weight = (fx, fy, fz, cy * fz - cz * fy, cz * fx - cx * fz, cx * fy - cy * fx)
        # equilibrium of the payload: reaction + weight + external = 0
        return self._X_reading @ np.asarray(reaction, dtype=np.float64) - np.array(weight)


def build_tool(client: Any, gripper: GripperSpec, piece: PartSpec, sensor_pose: tuple[FloatArray, FloatArray]) -> Tool:
    """Create the tool multibody in ``client`` with its sensor frame at ``sensor_pose`` (world ``(p, q)``).

    :param client: the env's ``BulletClient``.
    :param gripper: the gripper (frame at the sensing face) and where it holds the piece centre.
    :param piece: the piece, frame at its centre; hulls become extra massless links.
    :param sensor_pose: world pose of the sensor frame.
    :return: the built :class:`Tool`, its F/T sensor enabled.
    """
    plate_half = SENSOR_PLATE.boxes[0].half_extents[2]
    base_T_sensor = (np.array([0.0, 0.0, -plate_half]), IDENTITY_Q.copy())
    plate_col, plate_vis = shape_ids(client, SENSOR_PLATE)
    grip_col, grip_vis = shape_ids(client, gripper.part)
    piece_col, piece_vis = shape_ids(client, piece)
    g_com = np.asarray(gripper.part.com, dtype=np.float64)
    p_com = np.asarray(piece.com, dtype=np.float64)
    piece_pos = np.asarray(gripper.piece_pos, dtype=np.float64)
    # createMultiBody places each link frame relative to its parent's link frame (URDF joint origins)
    masses = [gripper.part.mass, piece.mass]
    cols, vis = [grip_col, piece_col], [grip_vis, piece_vis]
    positions = [list(base_T_sensor[0]), list(piece_pos)]
    inertial = [list(g_com), list(p_com)]
    for hull in piece.hulls if piece.boxes else piece.hulls[1:]:
        cols.append(client.createCollisionShape(client.GEOM_MESH, vertices=[list(v) for v in hull.vertices]))
        vis.append(hull_visual(client, hull, piece.rgba))
        masses.append(0.0)
        positions.append([0.0, 0.0, 0.0])
        inertial.append([0.0, 0.0, 0.0])
    n = len(masses)
    p, q = sensor_pose
    R = quat_to_matrix(q)
    body = client.createMultiBody(
        baseMass=SENSOR_PLATE.mass,
        baseCollisionShapeIndex=plate_col,
        baseVisualShapeIndex=plate_vis,
        basePosition=list(np.asarray(p) - R @ base_T_sensor[0]),
        baseOrientation=list(q),
        linkMasses=masses,
        linkCollisionShapeIndices=cols,
        linkVisualShapeIndices=vis,
        linkPositions=positions,
        linkOrientations=[list(IDENTITY_Q)] * n,
        linkInertialFramePositions=inertial,
        linkInertialFrameOrientations=[list(IDENTITY_Q)] * n,
        linkParentIndices=[0, 1] + [2] * (n - 2),
        linkJointTypes=[client.JOINT_FIXED] * n,
        linkJointAxis=[[0.0, 0.0, 1.0]] * n,
    )
    client.changeDynamics(body, 0, localInertiaDiagonal=list(box_inertia(gripper.part)))
    client.changeDynamics(body, 1, localInertiaDiagonal=list(box_inertia(piece)))
    for link in range(-1, n):
        client.changeDynamics(body, link, lateralFriction=piece.lateral_friction if link >= 1 else 0.5)
    client.enableJointForceTorqueSensor(body, 0, True)
    payload_mass = gripper.part.mass + piece.mass
    payload_com = (gripper.part.mass * g_com + piece.mass * (piece_pos + p_com)) / payload_mass
    return Tool(
        client=client,
        body=body,
        piece_link=1,
        base_T_sensor=base_T_sensor,
        sensor_T_piece=(piece_pos, IDENTITY_Q.copy()),
        sensor_T_gripper_com=(g_com, IDENTITY_Q.copy()),
        payload_mass=payload_mass,
        payload_com=payload_com,
        total_mass=payload_mass + SENSOR_PLATE.mass,
    )


__all__ = ["SENSOR_PLATE", "Tool", "build_tool"]
