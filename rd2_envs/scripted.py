"""A scripted force-guided controller: tare, guarded approach, compliant spiral search, compliant insertion.

It reads only what a learned policy reads, the 6-D scaled F/T observation (plus its own past actions), so it is
a classical baseline for the same problem and shows that each level is solvable from force alone within the
horizon. It is what a robot integrator would write:

0. **Tare**: lift off the contact for a few steps and average the free-space readings: the sensor's offset for
   this episode (the env tares its sensor at reset, but not under ``sensor_tare=False``, the ``ft-bias``
   condition). Every later reading is tared and low-pass filtered (the additive sensor noise is the size of a
   light contact force).
1. **Approach**: move down at full speed until the contact force exceeds ``contact_force``.
2. **Search** (on the surface): hold ``press_force`` along -z with a force loop and comply with sideways
   forces and with torques about the piece: in tilt (within ``tilt_limit`` of the start, so that a piece half
   over the entry does not tip into it) and in yaw (``yaw_gain``: a member pressed against an edge turns into
   line with it, the yaw search). Where the contact's centre of pressure (from the torques) lies off the piece
   axis, slide towards the entry, on the side given by ``cop_sign`` (a property of the joint's geometry: a peg
   touches the surface on the side away from the hole; the lap member's legs touch the fixed member on the side
   it must move to); where it is centred, follow an Archimedean spiral (pitch ``spiral_pitch``, less than the
   capture width of the clearance or taper).
3. **Insert**: once the dead-reckoned depth has dropped ``drop_depth`` below the first contact (the piece
   found the entry), stop the spiral and push with ``insert_force`` while complying sideways and in tilt.
   If it stalls there (pressing with most of ``insert_force`` for ``stall_steps``), it has met the next
   obstacle (the lap joint engages in two stages: first across y, then across x): search again from there.

Usage::

    controller = ScriptedController.for_env(env)
    obs, info = env.reset(seed=0)
    controller.reset()
    while True:
        obs, reward, terminated, truncated, info = env.step(controller(obs))
        if terminated or truncated:
            break
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from rd2_envs.spatial import FloatArray
from rd2_envs.tasks import TASKS
from rd2_envs.units import CONTROL_HZ, FORCE_SCALE, MAX_ANGULAR_SPEED, MAX_LINEAR_SPEED, TORQUE_SCALE

TARE, APPROACH, SEARCH, INSERT = "tare", "approach", "search", "insert"

#: the keywords that reduce the controller to a force reflex: no search, no compliance, no tare; a guarded approach
#: and a force loop that holds ``press_force``, what an integrator writes before any search
#: (``ScriptedController(**FORCE_REFLEX)``, ``env.scripted_controller(**FORCE_REFLEX)``)
FORCE_REFLEX: dict[str, Any] = {"search": False, "lateral_gain": 0.0, "torque_gain": 0.0, "yaw_gain": 0.0, "tare_steps": 0}


@dataclass
class ScriptedController:
    """Admittance controller with a spiral search; all forces in N, lengths in m (see the module docstring).

    :param sensor_to_piece: position of the piece centre in the sensor frame (m): the controller complies with
        torques about the piece, not about the sensor (a property of the tool, known to a controller designer).
    :param contact_force: force (N) along z that marks the first contact.
    :param press_force: force (N) held on the surface while searching.
    :param insert_force: force (N) pushed with once the entry is found.
    :param force_gain: speed fraction per N of force error in the z force loop.
    :param lateral_gain: speed fraction per N of sideways force (moves away from what it touches).
    :param torque_gain: angular speed fraction per Nm of torque about the piece (turns to relieve it).
    :param spiral_pitch: radial growth of the spiral per turn (m).
    :param spiral_speed: speed (m/s) along the spiral.
    :param cop_sign: per lateral axis, +1 to move towards the centre of pressure, -1 to move away from it.
    :param cop_min: centre-of-pressure offset (m) from the piece axis that counts as a direction.
    :param cop_speed: sliding speed (m/s) towards the entry.
    :param drop_depth: dead-reckoned depth below the first contact (m) that means the entry is found.
    :param stall_steps: steps of pressing without progress after which an insertion searches again.
    :param tare_steps: steps of the tare at the start of an episode (half lifting off, half averaging); 0 skips
        the tare (the readings keep the sensor's offset).
    :param smoothing: weight of the newest reading in the low-pass filter (1 = no filter).
    :param tilt_limit: how far (rad) the controller tilts the piece from its start orientation while complying.
    :param yaw_gain: angular speed fraction per Nm of torque about the insertion axis (the yaw search).
    :param search: ``False`` leaves out the search (the centre-of-pressure slide and the spiral): with the
        compliance gains at 0 as well, what is left is the force reflex an integrator writes first, a guarded
        approach and a force loop that holds ``press_force`` (and ``insert_force`` once the piece drops), which
        assembles only where pressing does.
    """

    sensor_to_piece: tuple[float, float, float] = (0.0, 0.0, -0.09)
    contact_force: float = 3.0
    press_force: float = 15.0
    insert_force: float = 25.0
    force_gain: float = 0.05
    lateral_gain: float = 0.03
    torque_gain: float = 3.0
    spiral_pitch: float = 1.5e-3
    spiral_speed: float = 0.012
    cop_sign: tuple[float, float] = (-1.0, -1.0)
    cop_min: float = 3e-3
    cop_speed: float = 0.015
    drop_depth: float = 1.5e-3
    stall_steps: int = 5
    tare_steps: int = 6
    smoothing: float = 0.3
    tilt_limit: float = math.radians(2.0)
    yaw_gain: float = 3.0
    search: bool = True
    phase: str = field(default=TARE, init=False)
    _t: int = field(default=0, init=False)
    _offset: FloatArray = field(default_factory=lambda: np.zeros(6), init=False)
    _filtered: FloatArray | None = field(default=None, init=False)
    _z: float = field(default=0.0, init=False)
    _z_contact: float = field(default=0.0, init=False)
    _xy: FloatArray = field(default_factory=lambda: np.zeros(2), init=False)
    _rotation: FloatArray = field(default_factory=lambda: np.zeros(3), init=False)
    _theta: float = field(default=0.0, init=False)
    _stalled: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.tare_steps, int) or self.tare_steps < 0:
            raise ValueError(f"tare_steps must be an int >= 0, got {self.tare_steps!r}")
        self.reset()

    @classmethod
    def for_env(cls, env: Any, **kwargs: Any) -> ScriptedController:
        """A controller configured for the env's task and tool geometry (``env`` may be wrapped)."""
        unwrapped = env.unwrapped
        return cls.for_task(unwrapped.task.name, unwrapped.tool.sensor_T_piece[0], **kwargs)

    @classmethod
    def for_task(cls, task: str, sensor_to_piece: Any, **kwargs: Any) -> ScriptedController:
        """A controller for task ``task`` (a key of :data:`rd2_envs.tasks.TASKS`, whose ``cop_sign`` it takes) on a
        tool with the piece at ``sensor_to_piece`` (m)."""
        x, y, z = (float(v) for v in sensor_to_piece)
        if task not in TASKS:
            raise ValueError(f"task must be one of {sorted(TASKS)}, got {task!r}")
        kwargs.setdefault("cop_sign", TASKS[task].cop_sign)
        return cls(sensor_to_piece=(x, y, z), **kwargs)

    def reset(self) -> None:
        """Forget the episode (call at every ``env.reset``)."""
        self.phase = TARE if self.tare_steps > 0 else APPROACH
        self._t = 0
        self._offset = np.zeros(6)
        self._filtered = None
        self._z = self._z_contact = self._theta = 0.0
        self._xy = np.zeros(2)
        self._rotation = np.zeros(3)
        self._stalled = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The action (6,) in [-1, 1] for one scaled observation."""
        raw = np.asarray(obs, dtype=np.float64) * np.array([FORCE_SCALE] * 3 + [TORQUE_SCALE] * 3)
        action = np.zeros(6)
        if self.phase == TARE:
            return self._tare(raw)
        reading = raw - self._offset
        # first-order low-pass: the additive sensor noise (0.5 N) is the size of a light contact force
        self._filtered = reading if self._filtered is None else self._filtered + self.smoothing * (reading - self._filtered)
        f = self._filtered[:3]
        # torque about the piece centre: tau_p = tau_s - r x f, r = piece centre relative to the sensor
        tau = self._filtered[3:] - np.cross(np.asarray(self.sensor_to_piece), f)
        if self.phase == APPROACH:
            action[2] = -1.0
            if f[2] > self.contact_force:
                self.phase, self._z_contact = SEARCH, self._z
        else:
            target = self.press_force if self.phase == SEARCH else self.insert_force
            action[2] = float(np.clip(-self.force_gain * (target - f[2]), -1.0, 1.0))
            action[:2] = self.lateral_gain * f[:2]
            action[3:5] = self.torque_gain * tau[:2]
            action[5] = self.yaw_gain * tau[2]
            # comply in tilt only within tilt_limit of the start: a piece half over the entry would tip into it
            beyond = np.abs(self._rotation[:2]) >= self.tilt_limit
            away = np.sign(action[3:5]) == np.sign(self._rotation[:2])
            action[3:5][beyond & away] = 0.0
            if self.phase == SEARCH:
                if self.search:
                    action[:2] += self._search_step(f, tau)
                if self._z < self._z_contact - self.drop_depth:
                    self.phase, self._stalled = INSERT, 0
            else:
                self._stalled = self._stalled + 1 if f[2] > 0.8 * self.insert_force else 0
                if self._stalled >= self.stall_steps:
                    self._search_from_here()
        action = np.clip(action, -1.0, 1.0)
        self._dead_reckon(action)
        return action.astype(np.float32)

    def _tare(self, raw: FloatArray) -> np.ndarray:
        """Lift off the contact, then average the free-space readings: the sensor's offset for this episode."""
        self._t += 1
        action = np.zeros(6)
        lift_steps = self.tare_steps // 2
        if self._t <= lift_steps:
            action[2] = 0.5
        else:
            self._offset += raw / (self.tare_steps - lift_steps)
            if self._t >= self.tare_steps:
                self.phase = APPROACH
        self._dead_reckon(action)
        return action.astype(np.float32)

    def _search_from_here(self) -> None:
        self.phase, self._z_contact, self._theta, self._xy = SEARCH, self._z, 0.0, np.zeros(2)

    def _search_step(self, f: FloatArray, tau: FloatArray) -> FloatArray:
        """Speed fraction (2,): towards the entry if the centre of pressure tells where it is, else the spiral."""
        if f[2] > self.contact_force:
            # vertical load f_z at (x, y) about the piece centre: tau_x = y f_z, tau_y = -x f_z
            cop = np.array([-tau[1], tau[0]]) / f[2]
            if np.linalg.norm(cop) > self.cop_min:
                direction = np.asarray(self.cop_sign) * cop / np.linalg.norm(cop)
                self._theta = 0.0  # restart the spiral where the directed slide ends
                self._xy = np.zeros(2)
                return direction * (self.cop_speed / MAX_LINEAR_SPEED)
        return self._spiral_step()

    def _spiral_step(self) -> FloatArray:
        """Speed fraction (2,) that moves the dead-reckoned lateral position along the spiral."""
        dt = 1.0 / CONTROL_HZ
        radius = self.spiral_pitch * self._theta / (2.0 * math.pi)
        self._theta += self.spiral_speed * dt / max(radius, self.spiral_pitch / 2.0)
        radius = self.spiral_pitch * self._theta / (2.0 * math.pi)
        target = radius * np.array([math.cos(self._theta), math.sin(self._theta)])
        return np.clip((target - self._xy) / (dt * MAX_LINEAR_SPEED), -1.0, 1.0)

    def _dead_reckon(self, action: FloatArray) -> None:
        dt = 1.0 / CONTROL_HZ
        self._xy = self._xy + action[:2] * MAX_LINEAR_SPEED * dt
        self._z += float(action[2]) * MAX_LINEAR_SPEED * dt
        self._rotation = self._rotation + action[3:] * MAX_ANGULAR_SPEED * dt


class Controller(Protocol):
    """What :func:`run_episode` drives: reset at the episode start, then one action per observation."""

    def reset(self) -> None: ...

    def __call__(self, obs: np.ndarray) -> np.ndarray: ...


def run_episode(
    env: Any,
    controller: Controller,
    seed: int | None = None,
    options: dict | None = None,
    on_step: Callable[[int, np.ndarray, np.ndarray, dict], None] | None = None,
) -> dict:
    """Run one episode with ``controller``; return the last ``info`` plus ``steps`` and ``return``.

    The one episode loop of the package: evaluations, baselines, probes and rollout media all step through it.

    :param on_step: called after every step with the step's number (from 0), the action, the new observation and
        the step's ``info`` (traces, frames)
    """
    obs, info = env.reset(seed=seed, options=options)
    controller.reset()
    total, steps = 0.0, 0
    while True:
        action = controller(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        if on_step is not None:
            on_step(steps, action, obs, info)
        total += float(reward)
        steps += 1
        if terminated or truncated:
            return {**info, "steps": steps, "return": total}


__all__ = ["FORCE_REFLEX", "ScriptedController", "run_episode"]
