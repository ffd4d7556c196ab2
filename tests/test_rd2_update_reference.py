"""RD2's gradient step gives the same networks, optimiser states, losses and TD errors as the reference step
below (the update as first written: both critics unrolled for the actor loss, SB3's polyak_update, a .item()
per loss)."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.utils import polyak_update

from sb3_rd2 import RD2


def reference_update(model: RD2, batch) -> tuple[float, float | None, np.ndarray]:
    m = batch.mask.shape[1]
    observations = batch.observations[:, :m]
    previous_actions = batch.previous_actions[:, :m]
    n_valid = batch.mask.sum()
    with th.no_grad():
        next_actions, _ = model.actor_target(batch.observations)
        if model.target_policy_noise > 0:
            noise = (th.randn_like(next_actions) * model.target_policy_noise).clamp(
                -model.target_noise_clip, model.target_noise_clip
            )
            next_actions = (next_actions + noise).clamp(-1.0, 1.0)
        next_q, _ = model.critic_target(batch.observations, next_actions, previous_actions=batch.previous_actions)
        next_q = next_q.min(dim=-1).values
        bootstrap_q = next_q.gather(1, batch.bootstrap_index)
        target_q = batch.returns + batch.discounts * bootstrap_q
    q, _ = model.critic(observations, batch.actions, previous_actions=previous_actions)
    td_all = target_q[..., None] - q
    critic_loss = (batch.weights[..., None] * td_all.pow(2)).sum() / n_valid
    model.critic.optimizer.zero_grad()
    critic_loss.backward()
    model.critic.optimizer.step()
    td_errors = td_all[..., 0]
    actor_loss = None
    if (model._n_updates + 1) % model.policy_delay == 0:
        actions_pi, _ = model.actor(observations)
        q_pi, _ = model.critic(observations, actions_pi, previous_actions=previous_actions)
        actor_loss = -(q_pi[..., 0] * batch.mask).sum() / n_valid
        model.actor.optimizer.zero_grad()
        actor_loss.backward()
        model.actor.optimizer.step()
    model._n_updates += 1
    if model._n_updates % model.target_update_interval == 0:
        polyak_update(model.critic.parameters(), model.critic_target.parameters(), model.tau)
        polyak_update(model.actor.parameters(), model.actor_target.parameters(), model.tau)
    return critic_loss.item(), None if actor_loss is None else actor_loss.item(), td_errors.detach().cpu().numpy()


def filled_model(**kwargs) -> RD2:
    model = RD2(
        "LSTMPolicy", make_vec_env("Pendulum-v1", n_envs=2, seed=0), learning_starts=10**9, batch_size=6,
        sequence_length=8, n_step=3, buffer_size=2000, seed=0, **kwargs,
    )  # fmt: skip
    model.learn(300)  # random actions fill the buffer; no training
    return model


def state(model: RD2) -> dict[str, th.Tensor]:
    tensors = {f"policy.{k}": v for k, v in model.policy.state_dict().items()}
    for name, optimizer in (("actor", model.actor.optimizer), ("critic", model.critic.optimizer)):
        for index, values in optimizer.state_dict()["state"].items():
            tensors.update({f"{name}.{index}.{k}": v for k, v in values.items() if isinstance(v, th.Tensor)})
    return tensors


@pytest.mark.parametrize(
    "settings",
    [
        dict(policy_kwargs=dict(net_arch=[16], lstm_hidden_size=16)),  # the paper's DDPG learner
        dict(  # TD3's, as the zoo configs
            policy_delay=2,
            target_policy_noise=0.2,
            policy_kwargs=dict(net_arch=[16], lstm_hidden_size=16, head_net_arch=[16], n_critics=2),
        ),
        dict(policy_kwargs=dict(net_arch=[16], lstm_hidden_size=16, n_critics=2, critic_action_input="history")),
        dict(  # the critics on one thread
            parallel_critics=False,
            policy_delay=2,
            policy_kwargs=dict(net_arch=[16], lstm_hidden_size=16, head_net_arch=[16], n_critics=2),
        ),
        dict(  # three critics on two threads
            target_policy_noise=0.2,
            policy_kwargs=dict(net_arch=[16], lstm_hidden_size=16, n_critics=3),
        ),
    ],
)
def test_updates_equal_the_reference_update(settings):
    new, old = filled_model(**settings), filled_model(**settings)
    new.train(0, 6)  # sets what train() sets up before its updates: the multi-tensor Adam step
    assert all(group["foreach"] for group in new.critic.optimizer.param_groups)
    for optimizer in (old.actor.optimizer, old.critic.optimizer):
        assert all(group["foreach"] is None for group in optimizer.param_groups)  # torch's per-tensor step on CPU
    assert all(th.equal(a, b) for a, b in zip(state(new).values(), state(old).values(), strict=True))
    for step in range(4):
        batch = new.replay_buffer.sample(6, beta=0.4)
        th.manual_seed(step)
        critic_loss, actor_loss, td_errors = new._update(batch)
        th.manual_seed(step)
        critic_ref, actor_ref, td_ref = reference_update(old, batch)
        assert critic_loss.item() == critic_ref
        assert (actor_loss is None) == (actor_ref is None) and (actor_loss is None or actor_loss.item() == actor_ref)
        np.testing.assert_array_equal(td_errors, td_ref)
        new_state, old_state = state(new), state(old)
        assert new_state.keys() == old_state.keys()
        for key, value in new_state.items():
            assert th.equal(value, old_state[key]), f"{key} differs after update {step}"
