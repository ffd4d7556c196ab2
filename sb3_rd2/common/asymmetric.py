"""Asymmetric actor-critic (Pinto et al. 2018): the critics read simulator state that the actor must not.

``AssemblyEnv(critic_state=True)`` appends the piece's true pose error to the 6 F/T components; a policy with
``actor_observation_dims=6`` gives its actor the leading 6 features alone and its critics all of them, so that the
trained actor deploys on the F/T reading. RD2's :class:`~sb3_rd2.rd2.policies.LSTMPolicy` and Ape-X DDPG's
:class:`~sb3_rd2.apex_ddpg.policies.ApeXPolicy` share what is here: the check of the setting, the observation a
deployed policy is given, and the refusal of a critic-state env whose actor would read the state.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces


def check_actor_observation_dims(value: Any, observation_space: spaces.Space) -> int | None:
    """``actor_observation_dims`` as an int, or ``None`` (the actor reads everything).

    :raises ValueError: unless ``None`` or an int in ``[1, features - 1]``
    """
    features = int(np.prod(observation_space.shape or ()))
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value < features:
        raise ValueError(
            f"actor_observation_dims must be None or an int in [1, {features - 1}] (the observation has {features} "
            f"features), got {value!r}"
        )
    return int(value)


class AsymmetricObservationMixin:
    """For a policy with ``actor_observation_dims`` (``None`` or an int) and an ``observation_space``: the shape a
    deployed policy is given, and the padding that lets :meth:`predict` take it."""

    actor_observation_dims: int | None
    observation_space: spaces.Space

    @property
    def actor_observation_shape(self) -> tuple[int, ...]:
        """The observation shape the actor needs: what a deployed policy must be given."""
        if self.actor_observation_dims is None:
            return tuple(self.observation_space.shape or ())
        return (self.actor_observation_dims,)

    def actor_observation(self, observation: np.ndarray) -> np.ndarray:
        """The part of ``observation`` the actor reads: what a deployed policy, or a controller demonstrating to
        it, is given."""
        observation = np.asarray(observation)
        return observation if self.actor_observation_dims is None else observation[..., : self.actor_observation_dims]

    def full_observation(self, observation: np.ndarray) -> np.ndarray:
        """``observation``, zero-padded to the observation space where it holds only the actor's features (the
        padding is never read: the actor slices it off)."""
        observation = np.asarray(observation)
        full = int(np.prod(self.observation_space.shape or ()))
        if self.actor_observation_dims is None or observation.shape[-1:] != (self.actor_observation_dims,):
            return observation
        padding = np.zeros((*observation.shape[:-1], full - self.actor_observation_dims), dtype=observation.dtype)
        return np.concatenate([observation, padding], axis=-1)


def check_critic_state(env: Any, actor_observation_dims: int | None) -> None:
    """Refuse an env that appends simulator state for the critics (``critic_state=True``) when the actor would read
    it (``actor_observation_dims`` unset or beyond the F/T components): a policy that read it could not be deployed.

    :raises ValueError: naming the ``policy_kwargs`` that fix it
    """
    if env is None:
        return
    # has_attr first: a SubprocVecEnv worker asked for a missing attribute dies instead of raising
    has_attr = getattr(env, "has_attr", None)
    if has_attr is None or not has_attr("critic_state"):  # not an assembly env
        return
    from rd2_envs.assembly_env import SENSOR_DIMS

    if actor_observation_dims is not None and actor_observation_dims <= SENSOR_DIMS:
        return
    if any(env.get_attr("critic_state")):
        raise ValueError(
            "the env appends simulator state for the critics to its observations (critic_state=True): set "
            f"policy_kwargs=dict(actor_observation_dims={SENSOR_DIMS}) so that the actor reads the F/T reading alone"
        )
