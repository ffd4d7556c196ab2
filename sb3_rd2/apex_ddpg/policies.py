"""Ape-X DDPG's policy: SB3's TD3 policy, with an optional asymmetric actor-critic (:mod:`sb3_rd2.common.asymmetric`)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.td3.policies import Actor, TD3Policy
from torch import nn

from sb3_rd2.common.asymmetric import AsymmetricObservationMixin, check_actor_observation_dims
from sb3_rd2.rd2.policies import mlp


class LeadingFeatures(BaseFeaturesExtractor):
    """The first ``observation_dims`` features of a flat observation.

    :param observation_space: the observation space (a Box)
    :param observation_dims: how many leading features to keep
    """

    def __init__(self, observation_space: spaces.Space, observation_dims: int) -> None:
        super().__init__(observation_space, observation_dims)
        self.observation_dims = observation_dims

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return th.flatten(observations, start_dim=1)[:, : self.observation_dims]


class ApeXPolicy(AsymmetricObservationMixin, TD3Policy):
    """SB3's TD3 policy (actor and ``n_critics`` critics on flattened observations).

    :param actor_observation_dims: the actor reads only the first this many observation features, the critics all
        of them (an asymmetric actor-critic; ``AssemblyEnv(critic_state=True)``); ``None`` (default): both read
        everything. :meth:`predict` then also takes observations of just these features, as deployed
    :param critic_layer_norm: LayerNorm in the critics' hidden layers, as RD2's ``critic_layer_norm`` (see
        :func:`sb3_rd2.rd2.policies.mlp`), so that a comparison with RD2 can hold the critics' normalisation equal;
        the actor is unchanged
    :param kwargs: :class:`~stable_baselines3.td3.policies.TD3Policy`'s (``net_arch``, ``n_critics``, ...)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        *args: Any,
        actor_observation_dims: int | None = None,
        critic_layer_norm: bool = False,
        **kwargs: Any,
    ) -> None:
        # set before TD3Policy.__init__, which builds the actor and the critics
        self.actor_observation_dims = check_actor_observation_dims(actor_observation_dims, observation_space)
        if not isinstance(critic_layer_norm, bool):
            raise ValueError(f"critic_layer_norm must be True or False, got {critic_layer_norm!r}")
        self.critic_layer_norm = critic_layer_norm
        if self.actor_observation_dims is not None and kwargs.get("share_features_extractor"):
            raise ValueError("actor_observation_dims needs share_features_extractor=False: the critics read more")
        super().__init__(observation_space, action_space, *args, **kwargs)

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> Actor:
        if self.actor_observation_dims is None:
            return super().make_actor(features_extractor)
        extractor = LeadingFeatures(self.observation_space, self.actor_observation_dims)
        actor = Actor(**self._update_features_extractor(self.actor_kwargs, extractor)).to(self.device)
        # the async actors' acting copy slices the observation itself (ActingNetwork reads this)
        actor.observation_dims = self.actor_observation_dims  # type: ignore[assignment]
        return actor

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> ContinuousCritic:
        critic = super().make_critic(features_extractor)
        if not self.critic_layer_norm:
            return critic
        # SB3's critic has no normalisation option: its Q-networks are rebuilt, on the inputs SB3 gave them
        linear = [module for module in critic.q_networks[0].modules() if isinstance(module, nn.Linear)]
        net_arch = [layer.out_features for layer in linear[:-1]]
        for idx in range(critic.n_critics):
            layers = mlp(linear[0].in_features, 1, net_arch, self.activation_fn, layer_norm=True)
            q_net = nn.Sequential(*layers).to(self.device)
            critic.add_module(f"qf{idx}", q_net)
            critic.q_networks[idx] = q_net
        return critic

    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's ``predict``; with ``actor_observation_dims`` the observation may hold the actor's features alone."""
        return super().predict(self.full_observation(observation), state, episode_start, deterministic)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(actor_observation_dims=self.actor_observation_dims, critic_layer_norm=self.critic_layer_norm)
        return data
