"""Small test environments for recurrent agents (gymnasium ids registered on import).

- ``PendulumNoVel-v1``: Pendulum-v1 with the angular velocity masked to zero (rl-zoo's definition, so that
  figures compare with rl-zoo's RecurrentPPO), a partially observable task that needs memory to swing up.
- ``sb3_rd2/CueMemory-v0``: :class:`CueMemoryEnv`, a task no memoryless policy can solve.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class MaskVelocity(gym.ObservationWrapper):
    """Set the velocity entries of the observation to zero (shape unchanged).

    :param env: the environment
    :param velocity_indices: indices of the velocity entries in the observation
    """

    def __init__(self, env: gym.Env, velocity_indices: list[int]) -> None:
        super().__init__(env)
        self.mask = np.ones(env.observation_space.shape or (), dtype=np.float32)
        self.mask[velocity_indices] = 0.0

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return (observation * self.mask).astype(np.float32)


def make_pendulum_no_vel(render_mode: str | None = None, **kwargs: Any) -> gym.Env:
    """Pendulum-v1 (200-step time limit) whose observation is ``[cos(theta), sin(theta), 0]``."""
    return MaskVelocity(gym.make("Pendulum-v1", render_mode=render_mode, **kwargs), velocity_indices=[2])


class CueMemoryEnv(gym.Env):
    """Remember a cue: shown at the first step only, it decides the reward of the last step.

    Observation ``[cue, is_last]``: ``cue`` in {-1, +1} at ``t = 0`` and 0 afterwards; ``is_last`` is 1 on the
    final step. Actions in ``[-1, 1]``; the reward is 0 except on the final step, where it is
    ``1 - (a_0 - cue)^2`` (the first action entry) and the episode terminates. ``info["is_success"]`` is
    ``|a_0 - cue| < 0.5`` on the final step.

    A memoryless policy sees the same observation ``[0, 1]`` on the final step whatever the cue, so it takes the
    same action for both cues: its success rate is at most 1/2 and its expected final reward at most 0 (the
    best constant action is 0), against 1 for a policy that remembers.

    :param delay: steps between the cue and the final step (episode length ``delay + 1``)
    :param action_dim: size of the action (only the first entry matters)
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, delay: int = 3, action_dim: int = 1) -> None:
        if delay < 1:
            raise ValueError(f"delay must be >= 1, got {delay}")
        self.delay = delay
        self.observation_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (action_dim,), dtype=np.float32)
        self._t = 0
        self._cue = 1.0

    def _observation(self) -> np.ndarray:
        cue = self._cue if self._t == 0 else 0.0
        return np.array([cue, float(self._t == self.delay)], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._t = 0
        self._cue = float(self.np_random.choice([-1.0, 1.0]))
        return self._observation(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        last = self._t == self.delay
        info: dict[str, Any] = {}
        reward = 0.0
        if last:
            error = float(np.clip(action, -1.0, 1.0).reshape(-1)[0]) - self._cue
            reward = 1.0 - error**2
            info["is_success"] = abs(error) < 0.5
        self._t += 1
        return self._observation(), reward, last, False, info


def _register() -> None:
    registry = gym.envs.registry
    if "PendulumNoVel-v1" not in registry:  # rl_zoo3 registers the same task under this id
        gym.register("PendulumNoVel-v1", entry_point=make_pendulum_no_vel)
    if "sb3_rd2/CueMemory-v0" not in registry:
        gym.register("sb3_rd2/CueMemory-v0", entry_point="sb3_rd2.envs:CueMemoryEnv")


_register()
