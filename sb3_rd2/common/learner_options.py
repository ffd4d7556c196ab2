"""The deterministic-policy-gradient learner options RD2 and Ape-X DDPG share, so that a comparison of the two
differs in memory and replay only.

DDPG's update is the default (one critic, the actor updated with every critic step, no target smoothing: the
paper's learner); TD3's (Fujimoto et al., 2018) is four options away: ``policy_kwargs=dict(n_critics=2)`` (the
targets take the smallest critic), ``policy_delay=2``, ``target_policy_noise=0.2`` and
``target_update_interval=2``: the targets move every ``target_update_interval`` updates whatever ``policy_delay``
is, where TD3 moves them with each actor update. ``actor_learning_rate`` gives the actor its own Adam rate.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import torch as th
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.common.utils import FloatSchedule, update_learning_rate

from sb3_rd2.common.validation import check_int, check_non_negative


def check_learner_options(
    actor_learning_rate: float | Schedule | None, policy_delay: int, target_policy_noise: float, target_noise_clip: float
) -> None:
    """Raise a ``ValueError`` naming the first option outside its allowed values."""
    check_int("policy_delay", policy_delay, meaning="critic updates per actor update")
    check_non_negative("target_policy_noise", target_policy_noise)
    check_non_negative("target_noise_clip", target_noise_clip)
    if isinstance(actor_learning_rate, bool) or (
        isinstance(actor_learning_rate, (int, float)) and not actor_learning_rate > 0
    ):
        raise ValueError(f"actor_learning_rate must be > 0, a schedule or None, got {actor_learning_rate!r}")


def smoothed_target_actions(actions: th.Tensor, noise_std: float, noise_clip: float) -> th.Tensor:
    """TD3's target policy smoothing: clipped Gaussian noise on the (normalised, [-1, 1]) target actions."""
    if noise_std <= 0:
        return actions
    noise = (th.randn_like(actions) * noise_std).clamp(-noise_clip, noise_clip)
    return (actions + noise).clamp(-1.0, 1.0)


def policy_gradient_loss(
    q: th.Tensor,
    actions: th.Tensor,
    action_l2_weight: float = 0.0,
    mean: Callable[[th.Tensor], th.Tensor] = th.mean,
    balance: bool = False,
) -> th.Tensor:
    """The deterministic policy gradient's loss ``-mean Q``, with the penalty of ``action_l2_weight``.

    With the penalty (or ``balance``, for a term the caller adds, such as RD2's cloning) the Q term is divided by
    its mean magnitude, TD3+BC's balance (Fujimoto & Gu, 2021), so that the weights mean the same whatever the
    scale of the returns: ``-Q / mean|Q| + c * mean ||a||^2``.

    :param q: the critic's values of the actor's actions, one per sample
    :param actions: the actor's (normalised) actions, the last axis the action's components
    :param action_l2_weight: c, the penalty's weight (0: none)
    :param mean: the reduction over samples (RD2's masks padded steps out)
    :param balance: divide the Q term by its mean magnitude even without the penalty
    """
    loss = -mean(q)
    if balance or action_l2_weight > 0:
        loss = loss / mean(q.abs()).detach().clamp_min(1e-6)
    if action_l2_weight > 0:
        loss = loss + action_l2_weight * mean(actions.pow(2).sum(dim=-1))
    return loss


class LearnerOptionsMixin:
    """``actor_learning_rate`` for an SB3 off-policy algorithm whose policy has ``actor`` and ``critic`` optimisers."""

    actor_learning_rate: float | Schedule | None
    actor: Any
    critic: Any
    logger: Any
    _current_progress_remaining: float

    if TYPE_CHECKING:  # SB3's BaseAlgorithm has it; a stub here would shadow it

        def _update_learning_rate(self, optimizers: Any) -> None: ...

    def _update_learning_rates(self) -> None:
        """Set the critic's (and, without ``actor_learning_rate``, the actor's) rate from SB3's schedule."""
        if self.actor_learning_rate is None:
            self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
            return
        self._update_learning_rate(self.critic.optimizer)
        actor_rate = FloatSchedule(self.actor_learning_rate)(self._current_progress_remaining)
        self.logger.record("train/actor_learning_rate", actor_rate)
        update_learning_rate(self.actor.optimizer, actor_rate)
