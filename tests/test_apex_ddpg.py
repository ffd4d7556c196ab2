"""ApeXDDPG: run, save/load, determinism, per-actor exploration, and the prioritised n-step buffer."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.utils import set_random_seed

import rd2_envs  # noqa: F401  (registers the env ids)
from sb3_rd2.apex_ddpg import ApeXDDPG, PrioritizedNStepReplayBuffer
from sb3_rd2.apex_ddpg.buffers import importance_weights
from sb3_rd2.common.exploration import PerActorGaussianNoise

SMALL = {"learning_starts": 50, "batch_size": 16, "buffer_size": 2_000, "policy_kwargs": {"net_arch": [16, 16]}}


def make_model(n_envs: int = 1, seed: int = 0, **kwargs) -> ApeXDDPG:
    env = make_vec_env("Pendulum-v1", n_envs=n_envs, seed=seed)
    return ApeXDDPG("MlpPolicy", env, seed=seed, **{**SMALL, **kwargs})


@pytest.mark.parametrize("n_envs", [1, 3])
def test_run(n_envs):
    model = make_model(n_envs=n_envs, n_step=3)
    model.learn(150)
    assert model.num_timesteps >= 150
    assert model.replay_buffer.n_stored() == model.num_timesteps
    values = model.logger.name_to_value
    assert np.isfinite(values["train/critic_loss"]) and np.isfinite(values["train/actor_loss"])
    assert 0 < values["train/is_weight_min"] <= 1


def test_per_actor_exploration_scales():
    model = make_model(n_envs=4, exploration_sigma=0.4, exploration_alpha=7.0)
    assert isinstance(model.action_noise, PerActorGaussianNoise)
    np.testing.assert_allclose(model.action_noise.scales, 0.4 ** (1 + 7.0 * np.arange(4) / 3))
    assert make_model(n_envs=2, exploration_sigma=0.0).action_noise is None


def test_save_load_same_actions_and_continue(tmp_path):
    model = make_model(n_envs=2)
    model.learn(120)
    observations = np.random.default_rng(0).uniform(-1, 1, size=(5, 3)).astype(np.float32)
    actions, _ = model.predict(observations, deterministic=True)
    model.save(tmp_path / "model.zip")
    model.save_replay_buffer(tmp_path / "buffer.pkl")

    loaded = ApeXDDPG.load(tmp_path / "model.zip", env=make_vec_env("Pendulum-v1", n_envs=2, seed=1))
    np.testing.assert_allclose(loaded.predict(observations, deterministic=True)[0], actions, atol=1e-6)
    assert loaded.n_step == model.n_step and loaded.is_beta == model.is_beta
    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    np.testing.assert_allclose(loaded.replay_buffer.tree.leaves(), model.replay_buffer.tree.leaves())
    assert loaded.replay_buffer.max_priority == model.replay_buffer.max_priority
    loaded.learn(60, reset_num_timesteps=False)
    assert loaded.num_timesteps == model.num_timesteps + 60


def test_determinism():
    def train_once() -> list[np.ndarray]:
        model = make_model(n_envs=2, seed=3)
        model.learn(150)
        return [parameter.detach().clone().numpy() for parameter in model.policy.parameters()]

    for first, second in zip(train_once(), train_once(), strict=True):
        np.testing.assert_array_equal(first, second)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"n_step": 0}, "n_step"),
        ({"priority_alpha": 1.5}, "priority_alpha"),
        ({"is_beta": -0.1}, "is_beta"),
        ({"batch_size": 0}, "batch_size"),
        ({"target_update_interval": 0}, "target_update_interval"),
        ({"exploration_sigma": -1.0}, "exploration_sigma"),
        ({"policy_delay": 0}, "policy_delay"),
        ({"target_policy_noise": -0.1}, "target_policy_noise"),
        ({"actor_learning_rate": 0.0}, "actor_learning_rate"),
        ({"action_l2_weight": -0.1}, "action_l2_weight"),
    ],
)
def test_bad_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ApeXDDPG("MlpPolicy", "Pendulum-v1", **kwargs)


def test_discrete_action_space_rejected():
    with pytest.raises(TypeError, match="Box"):
        ApeXDDPG("MlpPolicy", gym.make("CartPole-v1"))


def test_td3_options_give_td3s_update():
    """RD2's learner options on Ape-X: two critics, the actor every second update and at its own rate."""
    model = make_model(
        learning_starts=20, policy_delay=2, target_policy_noise=0.2, actor_learning_rate=1e-4,
        policy_kwargs={"net_arch": [16, 16], "n_critics": 2},
    )  # fmt: skip
    model.learn(20)
    assert len(model.critic.q_networks) == 2
    actor_before = [p.detach().clone() for p in model.actor.parameters()]
    critic_before = [p.detach().clone() for p in model.critic.parameters()]

    def moved(before, module):
        return any(not th.equal(a, b) for a, b in zip(before, module.parameters(), strict=True))

    model.train(1, 16)  # update 1: critics only
    assert moved(critic_before, model.critic) and not moved(actor_before, model.actor)
    model.train(1, 16)  # update 2: the actor too, at its own rate
    assert moved(actor_before, model.actor)
    assert model.actor.optimizer.param_groups[0]["lr"] == 1e-4 and model.critic.optimizer.param_groups[0]["lr"] == 1e-3


def test_hard_target_updates():
    model = make_model(tau=1.0, target_update_interval=5, learning_starts=20)
    model.learn(24)  # 4 gradient steps: no copy yet
    assert not all(th.equal(a, b) for a, b in zip(model.actor.parameters(), model.actor_target.parameters(), strict=True))
    model.learn(1, reset_num_timesteps=False)  # the 5th step copies
    assert all(th.equal(a, b) for a, b in zip(model.actor.parameters(), model.actor_target.parameters(), strict=True))


@pytest.mark.parametrize("weight", [0.0, 0.5])
def test_action_l2_weight_pulls_the_actor_to_zero_where_the_critic_is_flat(tmp_path, weight):
    model = make_model(learning_starts=10_000, action_l2_weight=weight)
    model.learn(100)  # random actions into the replay, no update yet
    with th.no_grad():
        for q_network in model.critic.q_networks:  # a flat critic, kept flat: no action gradient in the Q term
            q_network[-1].weight.zero_()
            q_network[-1].bias.zero_()
        model.lr_schedule, model.actor_learning_rate = (lambda _: 0.0), 1e-2  # train() sets the rates from these
        model.actor.mu[-2].bias.fill_(1.0)  # an actor far from zero (its last layer before the tanh)
    observations = th.as_tensor(model.replay_buffer.observations[:50, 0])
    before = model.actor(observations).abs().mean().item()
    model.train(gradient_steps=20, batch_size=16)
    after = model.actor(observations).abs().mean().item()
    if weight == 0:
        assert after == pytest.approx(before, abs=1e-6)  # no action gradient, no penalty: the actor stays
    else:
        assert after < 0.8 * before  # the penalty alone moves it towards zero
    model.save(tmp_path / "apex.zip")
    assert ApeXDDPG.load(tmp_path / "apex.zip").action_l2_weight == weight


def test_actor_observation_dims_hides_the_critic_state_from_the_actor(tmp_path):
    """Ape-X's asymmetric actor-critic, as RD2's: the actor and its acting copy read the leading features, the
    critics all of them; the deployed policy takes the actor's features alone."""
    from sb3_rd2.common.actors.protocol import ActingNetwork, cpu_copy

    model = make_model(n_envs=2, policy_kwargs={"net_arch": [16, 16], "actor_observation_dims": 2, "n_critics": 2})
    assert model.actor.mu[0].in_features == 2 and model.actor_target.mu[0].in_features == 2
    assert all(critic[0].in_features == 3 + 1 for critic in model.critic.q_networks)  # observation, action
    model.learn(120)
    obs = np.array([[0.3, -0.7, 0.4], [0.9, 0.1, -0.5]], dtype=np.float32)
    hidden = obs.copy()
    hidden[:, 2] = [5.0, -5.0]
    action, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(model.predict(hidden, deterministic=True)[0], action)
    np.testing.assert_array_equal(model.predict(obs[:, :2], deterministic=True)[0], action)
    with th.no_grad():
        q_seen = model.critic(th.as_tensor(obs), th.zeros(2, 1))[0]
        q_hidden = model.critic(th.as_tensor(hidden), th.zeros(2, 1))[0]
    assert not th.allclose(q_seen, q_hidden)  # the critics read the feature the actor does not
    for use_numpy in (True, False):  # the async actors' copy: same actions from the full observation
        acting = ActingNetwork(cpu_copy(model.actor), False, use_numpy=use_numpy)
        assert (acting._layers is not None) == use_numpy
        np.testing.assert_allclose(acting.act(hidden, np.ones(2, bool)), model.policy.scale_action(action), rtol=1e-5)
    model.save(tmp_path / "apex.zip")
    loaded = ApeXDDPG.load(tmp_path / "apex.zip")
    assert loaded.policy.actor_observation_shape == (2,)
    np.testing.assert_allclose(loaded.predict(obs[:, :2], deterministic=True)[0], action, rtol=1e-6)
    for bad in (0, 3, 1.5, True):
        with pytest.raises(ValueError, match=r"actor_observation_dims must be None or an int in \[1, 2\]"):
            make_model(policy_kwargs={"net_arch": [16], "actor_observation_dims": bad})


def test_an_env_with_critic_state_needs_an_actor_that_does_not_read_it():
    env = gym.make("rd2_envs/PegInHole-L1-v0", critic_state=True, max_episode_steps=30)
    with pytest.raises(ValueError, match=r"critic_state=True.*actor_observation_dims=6"):
        ApeXDDPG("MlpPolicy", env, **SMALL)
    model = ApeXDDPG("MlpPolicy", env, **{**SMALL, "policy_kwargs": {"net_arch": [16], "actor_observation_dims": 6}})
    model.learn(60)
    plain, _ = gym.make("rd2_envs/PegInHole-L1-v0").reset(seed=0)
    assert model.predict(plain, deterministic=True)[0].shape == env.action_space.shape
    env.close()


# --- the buffer -------------------------------------------------------------------------------------------------


def filled_buffer(n_step: int, steps: int, buffer_size: int = 16, n_envs: int = 2, seed: int = 0):
    """A buffer fed with random rewards and episode ends (terminations and truncations); returns the history."""
    rng = np.random.default_rng(seed)
    space = spaces.Box(-np.inf, np.inf, (1,), np.float32)
    buffer = PrioritizedNStepReplayBuffer(buffer_size, space, space, device="cpu", n_envs=n_envs, n_step=n_step, gamma=0.9)
    history = []
    for step in range(steps):
        done = rng.random(n_envs) < 0.25
        truncated = done & (rng.random(n_envs) < 0.5)
        obs = np.full((n_envs, 1), step, np.float32)
        next_obs = obs + 0.5  # distinct from the next row's observation, as after an episode end
        reward = rng.normal(size=n_envs).astype(np.float32)
        infos = [{"TimeLimit.truncated": bool(t)} for t in truncated]
        buffer.add(obs, next_obs, np.zeros((n_envs, 1), np.float32), reward, done, infos)
        history.append((reward, done, truncated))
    return buffer, history


def reference_target(history, step: int, env: int, n_step: int, gamma: float = 0.9):
    """n-step return, discount and bootstrap step of the transition at ``step``, by brute force."""
    total, k = 0.0, 0
    for k in range(n_step):
        if step + k >= len(history):
            k -= 1
            break
        reward, done, truncated = history[step + k]
        total += gamma**k * reward[env]
        if done[env]:
            return total, 0.0 if not truncated[env] else gamma ** (k + 1), step + k
    return total, gamma ** (k + 1), step + k


@pytest.mark.parametrize("steps", [5, 8, 21])  # partly filled, exactly full, wrapped around
@pytest.mark.parametrize("n_step", [1, 3, 5])
def test_buffer_n_step_targets_match_brute_force(steps, n_step):
    buffer, history = filled_buffer(n_step, steps)
    samples = buffer.sample(200)
    oldest = max(0, steps - buffer.buffer_size)
    for i, slot in enumerate(samples.indices):
        position, env = divmod(int(slot), buffer.n_envs)
        step = oldest + (position - oldest) % buffer.buffer_size
        assert samples.observations[i, 0] == step
        expected_return, expected_discount, last_step = reference_target(history, step, env, n_step)
        assert samples.returns[i, 0].item() == pytest.approx(expected_return, abs=1e-5)
        assert samples.discounts[i, 0].item() == pytest.approx(expected_discount, abs=1e-6)
        assert samples.next_observations[i, 0] == last_step + 0.5


def test_new_transitions_get_the_largest_priority():
    buffer, _ = filled_buffer(3, 6)
    buffer.update_priorities(np.array([0, 1]), np.array([5.0, 0.1]))
    assert buffer.max_priority == pytest.approx(5.0, rel=1e-5)
    buffer.add(np.zeros((2, 1)), np.zeros((2, 1)), np.zeros((2, 1)), np.zeros(2), np.zeros(2, bool), [{}, {}])
    newest = 6 * buffer.n_envs + np.arange(2)
    np.testing.assert_allclose(buffer.tree[newest], buffer.max_priority**buffer.priority_alpha)


def test_sampling_follows_priorities_and_weights_correct_it():
    buffer, _ = filled_buffer(1, 8, buffer_size=8, n_envs=1)
    errors = np.arange(1, 9, dtype=np.float64)
    buffer.update_priorities(np.arange(8), errors)
    set_random_seed(0)  # the buffer draws from the global state that SB3 seeds
    samples = buffer.sample(40_000, beta=0.4)
    expected = (errors + buffer.priority_epsilon) ** 0.6
    expected /= expected.sum()
    observed = np.bincount(samples.indices, minlength=8) / samples.indices.size
    np.testing.assert_allclose(observed, expected, atol=0.01)
    # the rarest transition gets the largest weight, normalised to 1; weights follow (N P(i))^-beta
    weights = samples.weights.numpy().reshape(-1)
    assert weights[samples.indices == 0].max() == pytest.approx(1.0)
    ratio = weights[samples.indices == 7][0] / weights[samples.indices == 0][0]
    assert ratio == pytest.approx((expected[7] / expected[0]) ** -0.4, rel=1e-5)


def test_importance_weights():
    weights = importance_weights(np.array([0.5, 0.25, 0.25]), n_stored=4, beta=1.0)
    np.testing.assert_allclose(weights, [0.5, 1.0, 1.0])
    np.testing.assert_allclose(importance_weights(np.array([0.1, 0.9]), 2, beta=0.0), [1.0, 1.0])


def test_critic_layer_norm_normalises_the_critics_hidden_layers_only(tmp_path):
    """RD2's critic option on Ape-X's critics: a LayerNorm after each hidden layer, the actor as before, saved."""
    kwargs = {"net_arch": [16, 8], "n_critics": 2, "critic_layer_norm": True}
    model = make_model(n_envs=2, policy_kwargs=kwargs)
    for critics in (model.critic, model.critic_target):
        for q_net in critics.q_networks:
            norms = [module.normalized_shape for module in q_net if isinstance(module, th.nn.LayerNorm)]
            assert norms == [(16,), (8,)]
            assert q_net[0].in_features == 3 + 1 and q_net[-1].out_features == 1
    assert not any(isinstance(module, th.nn.LayerNorm) for module in model.actor.modules())
    plain = make_model(n_envs=2, policy_kwargs={"net_arch": [16, 8], "n_critics": 2})
    assert not any(isinstance(module, th.nn.LayerNorm) for module in plain.critic.modules())
    # the rebuilt networks are the ones the optimiser trains and the target copies
    critic_parameters = {id(p) for p in model.critic.parameters()}
    assert {id(p) for group in model.critic.optimizer.param_groups for p in group["params"]} == critic_parameters
    model.learn(120)
    for online, target in zip(model.critic.parameters(), model.critic_target.parameters(), strict=True):
        assert online.shape == target.shape
    obs = th.as_tensor(np.random.default_rng(0).uniform(-1, 1, (4, 3)), dtype=th.float32)
    action = th.zeros(4, 1)
    with th.no_grad():
        q_values = model.critic(obs, action)[0]
    model.save(tmp_path / "apex_ln.zip")
    loaded = ApeXDDPG.load(tmp_path / "apex_ln.zip")
    assert loaded.policy.critic_layer_norm
    with th.no_grad():
        np.testing.assert_allclose(loaded.critic(obs, action)[0].numpy(), q_values.numpy(), rtol=1e-6)
    with pytest.raises(ValueError, match="critic_layer_norm must be True or False"):
        make_model(policy_kwargs={"net_arch": [16], "critic_layer_norm": "yes"})
