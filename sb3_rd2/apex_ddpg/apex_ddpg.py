"""Ape-X DDPG: DDPG with prioritised n-step replay and per-actor exploration (Horgan et al., 2018).

The paper's baseline: RD2 without the LSTM and without sequence replay. Its learner takes RD2's options
(:mod:`sb3_rd2.common.learner_options`: DDPG's update by default, TD3's by option, the actor's own rate), so that
a comparison with RD2 at the same options isolates memory and sequence replay. The actors are the envs of a VecEnv
(``SubprocVecEnv`` for parallel ones), each exploring with its own Gaussian noise scale
(:func:`~sb3_rd2.common.exploration.actor_noise_scales`); the learner samples transitions in proportion to
``|delta| ** priority_alpha``, corrects with importance weights and writes the new ``|delta|`` back. Sum tree,
n-step returns and the exploration schedule are the ones RD2 uses (:mod:`sb3_rd2.common`).
"""

from __future__ import annotations

from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.td3.policies import CnnPolicy, TD3Policy
from stable_baselines3.td3.td3 import TD3

from sb3_rd2.apex_ddpg.buffers import PrioritizedNStepReplayBuffer
from sb3_rd2.apex_ddpg.policies import ApeXPolicy
from sb3_rd2.common.actors.learner import AsyncActorsMixin, check_actor_settings
from sb3_rd2.common.asymmetric import check_critic_state
from sb3_rd2.common.exploration import ApeXExplorationMixin
from sb3_rd2.common.learner_options import (
    LearnerOptionsMixin,
    check_learner_options,
    policy_gradient_loss,
    smoothed_target_actions,
)
from sb3_rd2.common.validation import check_fraction, check_int, check_non_negative

SelfApeXDDPG = TypeVar("SelfApeXDDPG", bound="ApeXDDPG")


class ApeXDDPG(AsyncActorsMixin, ApeXExplorationMixin, LearnerOptionsMixin, TD3):
    """Ape-X DDPG: distributed-actor DDPG with transition-level prioritised replay and n-step returns.

    :param policy: the policy model (``MlpPolicy``: :class:`~sb3_rd2.apex_ddpg.policies.ApeXPolicy`, SB3's TD3
        policy, an actor and one critic by default, with ``policy_kwargs=dict(actor_observation_dims=6)`` an
        asymmetric actor-critic for ``AssemblyEnv(critic_state=True)``)
    :param env: the environment (a VecEnv with several envs gives several actors)
    :param learning_rate: learning rate of the critic, and of the actor unless ``actor_learning_rate`` is given
        (Adam), or a schedule
    :param actor_learning_rate: the actor's own learning rate (a constant or a schedule); ``None``: ``learning_rate``
    :param buffer_size: replay capacity in transitions (all actors together)
    :param learning_starts: transitions collected (uniformly random actions) before learning starts
    :param batch_size: transitions per gradient step
    :param tau: Polyak coefficient of the target update (1.0 with ``target_update_interval`` > 1: hard copies)
    :param gamma: discount factor
    :param train_freq: update the model every ``train_freq`` steps (or ``(n, "episode")``)
    :param gradient_steps: gradient steps per update (-1: as many as environment steps collected)
    :param target_update_interval: update the target networks every this many gradient steps
    :param policy_delay: update the actor every this many critic updates (TD3: 2; DDPG: 1)
    :param target_policy_noise: std of the Gaussian noise on the target policy's actions (TD3: 0.2; DDPG: 0)
    :param target_noise_clip: bound of that noise
    :param n_step: rewards per TD target (n-step return; the paper's PBT range is 3..8)
    :param priority_alpha: priority exponent of the sampling probabilities (0: uniform; Ape-X: 0.6)
    :param is_beta: importance-sampling exponent (the paper: 0.4)
    :param priority_epsilon: added to ``|delta|`` so that no transition gets probability zero
    :param exploration_sigma: noise scale of the most exploring actor, in the normalised action space
    :param exploration_alpha: how fast the scale falls across actors (Ape-X: 7; 0: all actors get sigma)
    :param exploration_noise_color: exponent beta of the noise's 1/f^beta spectrum (0 white, 1 pink), as in RD2
    :param action_l2_weight: weight c of a penalty on the actor's squared actions, as RD2's: the actor loss
        becomes ``-Q / mean|Q| + c * mean ||pi(s)||^2`` (:func:`~sb3_rd2.common.learner_options.policy_gradient_loss`);
        0 (default): none
    :param action_noise: explicit action noise; replaces the per-actor schedule when given
    :param actors: ``"sync"`` (SB3's loop) or ``"async"`` (Ape-X actors that step while the learner trains), as in
        :class:`~sb3_rd2.rd2.RD2`
    :param n_actors: actors in the asynchronous mode
    :param actor_backend: ``"process"`` or ``"ray"``
    :param actor_update_interval: learner updates between two publications of the actor's weights
    :param replay_ratio_cap: asynchronous mode: learner updates per env transition at most (``None``: the
        synchronous loop's ``gradient_steps / (train_freq * n_envs)``)
    :param replay_ratio_floor: asynchronous mode: below this many updates per transition the learner stops
        reading the actors' steps until it has caught up
    :param replay_buffer_kwargs: more keyword arguments of :class:`PrioritizedNStepReplayBuffer`
    :param policy_kwargs: keyword arguments of the policy (``net_arch``, ``n_critics``: 1, or 2 for TD3's clipped
        double Q, ...)
    :param tensorboard_log: TensorBoard log folder
    :param verbose: 0 no output, 1 info, 2 debug
    :param seed: seed of the random generators
    :param device: torch device
    :param _init_setup_model: build the networks at construction
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": ApeXPolicy,
        "CnnPolicy": CnnPolicy,
    }
    replay_buffer: PrioritizedNStepReplayBuffer  # type: ignore[assignment]

    def __init__(
        self,
        policy: str | type[TD3Policy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        actor_learning_rate: float | Schedule | None = None,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        target_update_interval: int = 1,
        policy_delay: int = 1,
        target_policy_noise: float = 0.0,
        target_noise_clip: float = 0.5,
        n_step: int = 5,
        priority_alpha: float = 0.6,
        is_beta: float = 0.4,
        priority_epsilon: float = 1e-6,
        exploration_sigma: float = 0.3,
        exploration_alpha: float = 7.0,
        exploration_noise_color: float = 0.0,
        action_l2_weight: float = 0.0,
        action_noise: ActionNoise | None = None,
        actors: str = "sync",
        n_actors: int = 2,
        actor_backend: str = "process",
        actor_update_interval: int = 100,
        replay_ratio_cap: float | None = None,
        replay_ratio_floor: float = 0.0,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        check_apex_parameters(n_step, priority_alpha, is_beta, batch_size, target_update_interval, exploration_sigma)
        check_non_negative("exploration_noise_color", exploration_noise_color)
        check_non_negative("action_l2_weight", action_l2_weight)
        check_spaces(env)
        check_learner_options(actor_learning_rate, policy_delay, target_policy_noise, target_noise_clip)
        check_actor_settings(actors, n_actors, actor_backend, actor_update_interval, replay_ratio_cap, replay_ratio_floor)
        buffer_kwargs = {"n_step": n_step, "gamma": gamma, "priority_alpha": priority_alpha}
        buffer_kwargs["priority_epsilon"] = priority_epsilon
        super().__init__(
            policy=policy,
            env=env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            action_noise=action_noise,
            replay_buffer_class=PrioritizedNStepReplayBuffer,
            replay_buffer_kwargs={**buffer_kwargs, **(replay_buffer_kwargs or {})},
            policy_kwargs=policy_kwargs,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            policy_delay=policy_delay,
            target_policy_noise=target_policy_noise,
            target_noise_clip=target_noise_clip,
            _init_setup_model=False,
        )
        self.policy_kwargs.setdefault("n_critics", 1)  # DDPG's single critic unless asked for TD3's two
        self.actor_learning_rate = actor_learning_rate
        self.target_update_interval = target_update_interval
        self.n_step = n_step
        self.priority_alpha = priority_alpha
        self.is_beta = is_beta
        self.priority_epsilon = priority_epsilon
        self.exploration_sigma = exploration_sigma
        self.exploration_alpha = exploration_alpha
        self.exploration_noise_color = exploration_noise_color
        self.action_l2_weight = action_l2_weight
        self._noise_from_settings = action_noise is None
        self._init_actors(actors, n_actors, actor_backend, actor_update_interval, replay_ratio_cap, replay_ratio_floor)
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        with self._n_envs_as_replay_columns():
            super()._setup_model()
        check_critic_state(self.env, getattr(self.policy, "actor_observation_dims", None))
        self._setup_exploration()

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """Sample by priority, take IS-weighted critic and policy-gradient steps, write priorities back."""
        self.policy.set_training_mode(True)
        self._update_learning_rates()
        actor_losses, critic_losses, td_means, weight_mins = [], [], [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env, beta=self.is_beta)

            with th.no_grad():
                next_actions = self.actor_target(data.next_observations)
                next_actions = smoothed_target_actions(next_actions, self.target_policy_noise, self.target_noise_clip)
                # one column per critic: clipped double Q when there are several
                next_q = th.cat(self.critic_target(data.next_observations, next_actions), dim=1).min(dim=1, keepdim=True)
                target_q = data.returns + data.discounts * next_q.values
            q_values = self.critic(data.observations, data.actions)
            td_all = [target_q - q for q in q_values]
            critic_loss = sum((data.weights * td.pow(2)).mean() for td in td_all)
            assert isinstance(critic_loss, th.Tensor)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            td_errors = td_all[0]  # the first critic's errors set the priorities

            if self._n_updates % self.policy_delay == 0:
                actions_pi = self.actor(data.observations)
                q_pi = self.critic.q1_forward(data.observations, actions_pi)[:, 0]
                actor_loss = policy_gradient_loss(q_pi, actions_pi, getattr(self, "action_l2_weight", 0.0))
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                actor_losses.append(actor_loss.item())

            if self._n_updates % self.target_update_interval == 0:
                self._update_targets()
            errors = td_errors.detach().abs().cpu().numpy().reshape(-1)
            self.replay_buffer.update_priorities(data.indices, errors)
            critic_losses.append(critic_loss.item())
            td_means.append(float(errors.mean()))
            weight_mins.append(float(data.weights.min()))

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        if actor_losses:
            self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/priority_mean", np.mean(td_means))
        self.logger.record("train/is_weight_min", np.min(weight_mins))

    def _update_targets(self) -> None:
        polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
        polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
        # Running statistics (batch norm) are copied, as in SB3's TD3 (GH issue #996).
        polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
        polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)

    def learn(
        self: SelfApeXDDPG,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "ApeXDDPG",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfApeXDDPG:
        if self.actors == "async":
            return self._learn_async(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _acting_module(self) -> tuple[th.nn.Module, bool]:
        return self.actor, False

    def _end_open_episodes(self) -> None:
        # n-step returns must not run from the last stored steps into the new episodes: end them as truncations
        buffer = self.replay_buffer
        if buffer.pos == 0 and not buffer.full:
            return
        last = (buffer.pos - 1) % buffer.buffer_size
        running = buffer.dones[last] == 0
        buffer.dones[last] = 1.0
        buffer.timeouts[last] = np.where(running, 1.0, buffer.timeouts[last])


def check_apex_parameters(
    n_step: int, priority_alpha: float, is_beta: float, batch_size: int, target_update_interval: int, sigma: float
) -> None:
    """Raise a ``ValueError`` naming the first parameter outside its allowed values."""
    check_int("n_step", n_step)
    check_int("batch_size", batch_size)
    check_int("target_update_interval", target_update_interval, meaning="gradient steps")
    check_fraction("priority_alpha", priority_alpha)
    check_fraction("is_beta", is_beta)
    check_non_negative("exploration_sigma", sigma)


def check_spaces(env: Any) -> None:
    """Raise a ``TypeError`` unless ``env`` (when already built) has a Box action and a non-Dict observation space."""
    action_space = getattr(env, "action_space", None)
    if action_space is not None and not isinstance(action_space, spaces.Box):
        raise TypeError(f"ApeXDDPG needs a Box (continuous) action space, got {type(action_space).__name__}")
    if isinstance(getattr(env, "observation_space", None), spaces.Dict):
        raise TypeError("ApeXDDPG needs a flat observation space, got Dict (flatten it with FlattenObservation)")
