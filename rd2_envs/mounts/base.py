"""The Mount interface: how a twist commanded at the piece centre moves the held tool, and where the wrench is sensed.

A :class:`Mount` is the robot half of an :class:`~rd2_envs.assembly_env.AssemblyEnv` (the Task is the other half).
Every mount carries the *same* :class:`~rd2_envs.tool.Tool` (F/T sensor plate + gripper + the task's piece, one
PyBullet multibody whose base is the sensor plate), so the wrench has the same meaning on every mount.

Conventions (world frame unless stated; see :mod:`rd2_envs.spatial`):

- A pose is ``(p, q)``: position (3,) in metres, quaternion (4,) in PyBullet's ``(x, y, z, w)`` order.
- The **piece pose** is the pose of the piece centre frame (:attr:`rd2_envs.tool.Tool.sensor_T_piece` gives it in
  the sensor frame). Actions and goals refer to this frame; every mount must move it the same way.
- The **robotless sensor frame** is the frame of the tool's sensor plate (the tool's base link frame), origin at
  the sensing face (the joint between sensor plate and gripper). At the aligned pose its axes are parallel to the
  task frame (z pointing away from the fixture, i.e. up in the default assembly).
- The **wrench** ``h = (f, tau)`` (N, Nm) is the external load on the payload below the sensor (gripper + piece),
  excluding the payload's own weight (gravity compensated with the tool's known mass and centre of mass),
  expressed in the robotless sensor frame, torque about the sensor origin. Pressing the piece down onto a surface
  in the aligned pose therefore reads ``f_z > 0`` equal to the contact force.

The env drives a mount like this, once per control step (``n`` physics substeps of ``dt`` seconds)::

    mount.command(v, w)                 # twist of the piece centre, world frame, held for the whole step
    mount.advance(n, dt, client.stepSimulation), by default:
        for _ in range(n):
            mount.substep(dt)           # advance drive targets / joint velocity commands
            client.stepSimulation()
            mount.sense()               # accumulate one sensor sample
    h = mount.wrench()                  # mean of this control step's samples

Implementations: :class:`rd2_envs.mounts.robotless.RobotlessMount` (free-floating tool driven by an explicit
spring-damper at the piece centre). Arm mounts attach the tool's sensor plate to the robot flange and resolve the
twist into joint velocities; they register in :data:`rd2_envs.mounts.MOUNTS`.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from rd2_envs.spatial import FloatArray

if TYPE_CHECKING:
    from rd2_envs.tool import Tool

Pose = tuple[FloatArray, FloatArray]


class Mount(abc.ABC):
    """Abstract mount. Subclasses implement :meth:`build`, :meth:`reset`, :meth:`command`, :meth:`substep`.

    The base class owns the sensor sampling (:meth:`sense`, :meth:`wrench`) through the tool's sensing fixed joint,
    which is valid on every mount because the tool is the same; a mount that senses elsewhere (e.g. at a flange)
    overrides :meth:`sense` and returns its reading transformed into the robotless sensor frame with
    :func:`rd2_envs.spatial.transform_wrench` (the paper's Eq. 2).

    Attributes set by :meth:`build`: ``client`` (the env's own ``BulletClient``), ``tool`` (the built
    :class:`~rd2_envs.tool.Tool`).
    """

    #: registry name (``AssemblyEnv(robot=name)``)
    name: str = "abstract"

    def __init__(self, **kwargs: Any) -> None:
        if kwargs:
            raise TypeError(f"{type(self).__name__} got unexpected keyword arguments {sorted(kwargs)}")
        self.client: Any = None
        self.tool: Tool | None = None
        self._wrench_sum = np.zeros(6)
        self._samples = 0
        #: what the sensor reads beyond the true wrench (robotless sensor frame, N / Nm): the env sets it to the
        #: error of its latest reading (the offset its tare left, the noise), so that a cell closing a force loop on
        #: the sensor reads what the policy reads (:class:`~rd2_envs.mounts.arm.ArmMount`'s admittance)
        self.sensor_error = np.zeros(6)

    @abc.abstractmethod
    def build(self, client: Any, tool: Tool, piece_pose: Pose) -> None:
        """Create the mount's bodies in ``client`` and attach the (already built) ``tool``.

        :param client: the env's ``pybullet_utils.bullet_client.BulletClient`` (never the global pybullet).
        :param tool: the tool, built by :func:`rd2_envs.tool.build_tool` in the same client.
        :param piece_pose: initial pose ``(p, q)`` of the piece centre, world frame.
        """

    @abc.abstractmethod
    def reset(self, piece_pose: Pose) -> None:
        """Place the mount so that the piece centre is at ``piece_pose`` with zero velocities, then clear the sensor.

        Called by the env at every episode start, after the task has reset the fixture. Must not step the
        simulation with contacts pending unless it settles them (the env does not step before the first action).
        Implementations call :meth:`clear_samples`. The sensor model compensates the payload's weight from the
        known tool mass and centre of mass in every orientation; the sensor's offset is the env's to tare
        (``AssemblyEnv(sensor_tare=True)``).
        """

    @abc.abstractmethod
    def command(self, v: FloatArray, w: FloatArray) -> None:
        """Set the twist of the piece centre for the next control step.

        :param v: linear velocity (3,) of the piece centre, m/s, world frame.
        :param w: angular velocity (3,), rad/s, world frame.
        """

    @abc.abstractmethod
    def substep(self, dt: float) -> None:
        """Advance drive targets by one physics substep of ``dt`` seconds; called before every ``stepSimulation``."""

    def advance(self, substeps: int, dt: float, step: Callable[[], Any]) -> None:
        """One control step's physics: ``substeps`` times :meth:`substep`, ``step()`` (the client's
        ``stepSimulation``) and :meth:`sense`. A mount may override it with a faster loop that does the same."""
        for _ in range(substeps):
            self.substep(dt)
            step()
            self.sense()

    @abc.abstractmethod
    def piece_pose(self) -> Pose:
        """The current pose ``(p, q)`` of the piece centre, world frame (as simulated, not as commanded)."""

    # --- sensing (shared by all mounts) -------------------------------------------------------------------
    def sense(self) -> None:
        """Accumulate one gravity-compensated sample of the tool sensor; called after every ``stepSimulation``."""
        assert self.tool is not None, "build() first"
        self._wrench_sum += self.tool.read_wrench()
        self._samples += 1

    def wrench(self) -> FloatArray:
        """Mean wrench ``(fx, fy, fz, tx, ty, tz)`` (N, Nm) over the samples since the last call, robotless sensor frame.

        With no sample yet (just after reset) it is the instantaneous reading of the tool sensor's static model,
        i.e. zeros for a tool at rest out of contact.
        """
        if self._samples == 0:
            return np.zeros(6)
        mean = self._wrench_sum / self._samples
        self.clear_samples()
        return mean

    def clear_samples(self) -> None:
        """Drop the accumulated sensor samples (at reset)."""
        self._wrench_sum = np.zeros(6)
        self._samples = 0

    def close(self) -> None:
        """Release anything the mount holds beyond the env's client (the env disconnects the client itself)."""
        self.client = None
        self.tool = None
