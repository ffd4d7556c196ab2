"""Robot controllers as a force-guided assembly cell drives each arm, below the policy's control rate.

Every arm is modelled in three layers, each at its own rate:

1. **The cell** (:class:`rd2_envs.mounts.arm.ArmMount`) at the robot interface's rate: it adds its admittance loop
   on the F/T reading to the policy's twist at the piece, carries the twist to the flange and resolves it into
   joint rates (damped least squares), then sends them through the robot's real interface.
2. **The robot interface** (:class:`JointSetpoints`): the command reaches the robot ``latency_cycles`` interface
   cycles later; the robot turns it into a joint setpoint trajectory ``(q_d, qdot_d)`` within its acceleration
   limit.
3. **The joint servo** (:class:`JointServo`) at the physics rate: ``tau = K (q_d - q) + D (qdot_d - qdot) + g(q)``
   within the joint torque limits, ``g`` the gravity model of the arm (URDF masses) and of the payload the
   controller was told about. PyBullet's own joint motors are off: every joint torque is this law.

The numbers and their sources (:data:`CONTROLLERS` holds them):

- **Franka Panda** (libfranka, Cartesian velocity interface). Interface at **1 kHz**: libfranka's ``Robot::control``
  calls the motion callback every 1 ms and the robot executes the command in its next cycle (one cycle of latency)
  [Franka Control Interface documentation, "Robot and interface specifications"]. Under a Cartesian velocity
  motion generator the robot runs its internal **joint impedance** controller; its stiffness is the one libfranka's
  examples set with ``Robot::setJointImpedance``: **3000, 3000, 3000, 2500, 2500, 2000, 2000 Nm/rad**
  (``examples/examples_common.cpp``, ``setDefaultBehavior``); the damping is internal to the robot and not
  published, so it is set to critical on each joint's inertia. Joint torque limits **87 (joints 1-4) / 12 Nm
  (joints 5-7)** and speed limits 2.175 / 2.61 rad/s come from the URDF and match Franka's published limits.
  This joint impedance is the Panda's own compliance; the model adds none.
- **UR10 (CB3)**, RTDE ``speedj``. Interface at **125 Hz** (CB3; 500 Hz on e-Series) [Universal Robots, "Real-Time
  Data Exchange (RTDE) Guide"]; a ``speedj(qd, a, t)`` command takes effect in the next controller cycle and the
  controller ramps the joint speeds to ``qd`` with the leading joint's acceleration ``a``: **a = 1.4 rad/s^2**,
  URScript's default leading-axis joint acceleration (``movej``'s ``a``) [URScript Programming Language manual].
  ``a`` is the cell's to choose: at the 0.5 rad/s^2 of the manual's ``speedj`` example the ramp held back 93-96 %
  of the admittance loop's commands and the loop lagged (the scripted controller's lap-joint success fell from
  100 % to 34 %); at 1.4 it holds back a third to a half of them and the scripted controller assembles as with no
  ramp (benchmarks/RESULTS.md, "`rd2_envs` 0.9: the UR10's ramp at URScript's default acceleration"). Joint
  speed limits 2.09 (base, shoulder) / 3.14 rad/s and torques 330 / 330 / 150 / 56 / 56 / 56 Nm (URDF, datasheet).
- **KUKA KR 60-3**, RSI. Corrections every **4 ms** (``IPO_FAST``; 12 ms in ``IPO`` mode) [KUKA.RobotSensorInterface
  manual, "Sensor cycle"]; an axis correction (``AXISCORR``) reaches the interpolator **two cycles** later (the
  one to two cycles of the RSI documentation's timing diagram; the larger is the default). Speeds from the KR 60-3
  datasheet (URDF); torques are estimates (KUKA does not publish them).

Servo gains of UR and KUKA are not published. Both are stiff position-controlled robots; their joint servos are
modelled as critically damped position loops with a closed-loop bandwidth of ``bandwidth`` rad/s on each joint's
inertia at rest, tool included (URDF masses and inertias): ``K = I w^2``, ``D = 2 I w``. ``w = 150 rad/s`` gives
stiffnesses at the piece (``ArmMount.piece_stiffness``) of 16-54 N/mm on the UR10 and 110-1080 N/mm on the KR60
(8-23 N/mm on the Panda from its joint impedance), and stays inside the explicit servo's stable range at the
physics rate: ``w dt = 0.3`` at 500 Hz, 0.42 with the x2 gains condition, against a limit near 0.8.

Where the cell adds compliance: the cell's admittance loop on the F/T reading
(:class:`rd2_envs.mounts.arm.Admittance`), the way force-guided cells run stiff industrial arms (an RSI or RTDE
admittance loop on a wrist sensor). It is set to the training drive's compliance (the robotless mount's stiffness
and lead bound; its whole stiffness matrix where ``admittance_coupling``), so a policy meets the same contact
law; its damping is at least ``K`` times the per-arm ``admittance_time_constant`` and as much more as the arm's
stiffness and the interface's delay need.
"""

from __future__ import annotations

import collections
import dataclasses

import numpy as np

from rd2_envs.spatial import FloatArray


@dataclasses.dataclass(frozen=True)
class ControllerSpec:
    """How one robot is driven (see the module docstring for the sources of every number).

    :param interface: name of the real interface the model follows.
    :param rate_hz: interface rate (Hz): how often the cell sends a command.
    :param latency_cycles: interface cycles between sending a command and the robot executing it.
    :param acceleration: the interface's joint acceleration limit (rad/s^2) on the setpoint, ``None`` for none.
    :param physics_hz: physics rate of the arm env (Hz); the servo runs every physics step. A multiple of the
        interface rate and of the env's 500 Hz.
    :param stiffness: joint stiffness (Nm/rad) per joint, ``None``: from ``bandwidth`` on the joint inertia.
    :param bandwidth: the servo's closed-loop bandwidth (rad/s) where ``stiffness`` is ``None``.
    :param admittance_time_constant: damping of the cell's admittance loop as a time constant (s):
        ``D = K tau`` per axis (see :class:`rd2_envs.mounts.arm.Admittance`).
    :param admittance_coupling: the loop yields to a contact wrench with the training drive's whole stiffness
        matrix (a torque moves the piece sideways, as on the drive) rather than its diagonal. On where a held press
        stays still with it: the Panda. Behind the UR10's 16 ms and the KR60's 12 ms loops the coupled yield
        chatters and creeps in a held press (benchmarks/RESULTS.md, "The cells yield as the drive does").
    """

    interface: str
    rate_hz: float
    latency_cycles: int
    acceleration: float | None
    physics_hz: float
    stiffness: tuple[float, ...] | None = None
    bandwidth: float = 0.0
    admittance_time_constant: float = 0.05
    admittance_coupling: bool = False


#: the arms whose cell can mount the tool through a compliant wrist (``ArmMount(wrist_frequency=...)``): the Panda's
#: and the UR10's joint servos ring on their light last links once the tool's inertia is off the flange
WRIST_ROBOTS = ("kr60",)

CONTROLLERS: dict[str, ControllerSpec] = {
    "panda": ControllerSpec(
        interface="libfranka Cartesian velocity, internal joint impedance",
        rate_hz=1000.0,
        latency_cycles=1,
        acceleration=None,
        # the torque loop's rate; the joint impedance on the light last joint (0.005 kg m^2 with the peg tool) has
        # w dt = 0.6 there, inside the explicit servo's stable range (below 0.8 at critical damping)
        physics_hz=1000.0,
        stiffness=(3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0),
        admittance_time_constant=0.05,
        admittance_coupling=True,
    ),
    "ur10": ControllerSpec(
        interface="RTDE speedj (CB3)",
        rate_hz=125.0,
        latency_cycles=1,
        acceleration=1.4,
        physics_hz=500.0,
        bandwidth=150.0,
        admittance_time_constant=0.05,
    ),
    "kr60": ControllerSpec(
        interface="RSI AXISCORR (IPO_FAST)",
        rate_hz=250.0,
        latency_cycles=2,
        acceleration=None,
        physics_hz=500.0,
        bandwidth=150.0,
        admittance_time_constant=0.05,
    ),
}


class JointSetpoints:
    """The robot interface: joint-rate commands in, a joint setpoint trajectory ``(q_d, qdot_d)`` out.

    :param dof: number of joints.
    :param latency_cycles: commands are executed this many :meth:`tick` calls after they were sent (>= 0).
    :param period: interface period (s).
    :param acceleration: the largest change of the leading joint's setpoint rate per second (rad/s^2), or
        ``None``: a command's rates are taken at once (RSI corrections, Franka's motion generator).
    """

    def __init__(self, dof: int, latency_cycles: int, period: float, acceleration: float | None = None) -> None:
        if latency_cycles < 0:
            raise ValueError(f"latency_cycles must be >= 0, got {latency_cycles}")
        self.dof = dof
        self.latency_cycles = int(latency_cycles)
        self.period = float(period)
        self.acceleration = acceleration
        self.q_d = np.zeros(dof)
        self.qdot_d = np.zeros(dof)
        self._target = np.zeros(dof)
        self._queue: collections.deque[FloatArray] = collections.deque()

    def reset(self, q: FloatArray) -> None:
        """Hold still at ``q`` with nothing in flight."""
        self.q_d = np.array(q, dtype=np.float64)
        self.qdot_d = np.zeros(self.dof)
        self._target = np.zeros(self.dof)
        self._queue = collections.deque(np.zeros(self.dof) for _ in range(self.latency_cycles))

    def tick(self, rates: FloatArray) -> None:
        """One interface cycle: send ``rates``; the command sent ``latency_cycles`` ago becomes the target."""
        self._queue.append(np.asarray(rates, dtype=np.float64))
        self._target = self._queue.popleft()
        if self.acceleration is None:
            self.qdot_d = self._target
            return
        change = self._target - self.qdot_d
        largest = float(np.max(np.abs(change)))
        limit = self.acceleration * self.period
        self.qdot_d = self.qdot_d + (change * (limit / largest) if largest > limit else change)

    def advance(self, dt: float) -> None:
        """Integrate the setpoint over one physics step."""
        self.q_d = self.q_d + self.qdot_d * dt


class JointServo:
    """``tau = clip(K (q_d - q) + D (qdot_d - qdot) + bias, -limit, limit)`` per joint (see the module docstring).

    :param stiffness: K (Nm/rad) per joint.
    :param damping: D (Nm s/rad) per joint.
    :param torque_limit: the joints' torque limits (Nm), already scaled by the env's ``arm_torque_scale``.
    """

    def __init__(self, stiffness: FloatArray, damping: FloatArray, torque_limit: FloatArray) -> None:
        self.stiffness = np.asarray(stiffness, dtype=np.float64)
        self.damping = np.asarray(damping, dtype=np.float64)
        self.torque_limit = np.asarray(torque_limit, dtype=np.float64)
        #: gravity feedforward (Nm): the arm's and the modelled payload's, refreshed by the cell
        self.bias = np.zeros(len(self.stiffness))

    def torques(self, setpoints: JointSetpoints, q: FloatArray, qdot: FloatArray) -> FloatArray:
        """The joint torques for this physics step."""
        tau = self.stiffness * (setpoints.q_d - q) + self.damping * (setpoints.qdot_d - qdot) + self.bias
        return np.clip(tau, -self.torque_limit, self.torque_limit)


def servo_gains(spec: ControllerSpec, inertia: FloatArray, gain_scale: float = 1.0) -> tuple[FloatArray, FloatArray]:
    """Joint stiffness and damping of ``spec`` for joint inertias ``inertia`` (kg m^2), scaled by ``gain_scale``.

    The published stiffness (Panda) or ``I w^2`` (UR, KUKA); critical damping ``2 sqrt(K I)`` on each joint.
    """
    inertia = np.asarray(inertia, dtype=np.float64)
    if spec.stiffness is not None:
        stiffness = np.asarray(spec.stiffness, dtype=np.float64)
    else:
        stiffness = inertia * spec.bandwidth**2
    damping = 2.0 * np.sqrt(stiffness * inertia)
    return gain_scale * stiffness, gain_scale * damping


__all__ = ["CONTROLLERS", "WRIST_ROBOTS", "ControllerSpec", "JointServo", "JointSetpoints", "servo_gains"]
