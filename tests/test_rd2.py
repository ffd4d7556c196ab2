"""RD2 in sb3-contrib's test style: run, multi-env, determinism, save/load, logging, bad input."""

import json
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from sb3_rd2 import RD2, RecurrentPrioritizedReplayBuffer
from sb3_rd2.envs import CueMemoryEnv

SMALL = dict(net_arch=[16], lstm_hidden_size=16)


def small_rd2(env, **kwargs):
    settings = dict(
        learning_starts=60,
        batch_size=4,
        sequence_length=8,
        n_step=3,
        train_freq=4,
        buffer_size=2000,
        policy_kwargs=SMALL,
        seed=0,
    )
    settings.update(kwargs)
    return RD2("LSTMPolicy", env, **settings)


@pytest.mark.slow
@pytest.mark.parametrize("vec_env_cls", [DummyVecEnv, SubprocVecEnv])
@pytest.mark.parametrize("n_envs", [1, 2])
def test_run(vec_env_cls, n_envs):
    env = make_vec_env("Pendulum-v1", n_envs=n_envs, seed=0, vec_env_cls=vec_env_cls)
    model = small_rd2(env)
    model.learn(300)
    assert model.num_timesteps >= 300
    assert model.replay_buffer.n_windows > 0
    assert model._n_updates > 0
    assert model.action_noise.scales.shape == (n_envs,)
    env.close()


def test_run_from_env_id_with_time_limit_truncation():
    # Pendulum episodes only end by the time limit: every stored episode end must be a time-out
    model = small_rd2("Pendulum-v1", learning_starts=10)
    model.learn(450)
    buffer = model.replay_buffer
    ends = buffer.dones[: buffer.pos, 0]
    assert ends.sum() == 2 and np.all(buffer.timeouts[: buffer.pos, 0][ends])


def test_same_seed_gives_same_actions():
    def run():
        model = small_rd2(make_vec_env("Pendulum-v1", n_envs=2, seed=3), seed=3)
        model.learn(200)
        obs = np.random.default_rng(0).uniform(-1, 1, (5, 2, 3)).astype(np.float32)
        state, actions = None, []
        for step in range(5):
            action, state = model.predict(obs[step], state=state, episode_start=np.array([step == 0] * 2))
            actions.append(action)
        return np.array(actions), model.replay_buffer.actions.copy()

    actions_a, stored_a = run()
    actions_b, stored_b = run()
    np.testing.assert_array_equal(actions_a, actions_b)
    np.testing.assert_array_equal(stored_a, stored_b)


def test_predict_threads_the_lstm_state():
    model = small_rd2("Pendulum-v1")
    obs = np.array([1.0, 0.0, 0.5], dtype=np.float32)
    first, state = model.predict(obs)  # a single observation: no batch axis in the action
    assert first.shape == (1,) and state[0].shape == (1, 1, 16)
    _, state2 = model.predict(obs, state=state, episode_start=np.array([False]))
    restart, _ = model.predict(obs, state=state2, episode_start=np.array([True]))
    assert not np.allclose(state[0], state2[0])  # the state moves on
    np.testing.assert_allclose(restart, first, rtol=1e-6)  # an episode start resets it
    mean, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=1)
    assert np.isfinite(mean)


def test_save_load_same_actions_and_continue_training(tmp_path):
    model = small_rd2(
        make_vec_env("Pendulum-v1", n_envs=2, seed=0), policy_kwargs={**SMALL, "head_net_arch": [8], "n_critics": 2}
    )
    model.learn(200)
    assert "_cached_critic_threads" in model.__dict__  # the twin critics trained on their threads
    model.save(tmp_path / "rd2.zip")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    with zipfile.ZipFile(tmp_path / "rd2.zip") as archive:  # no cache of the networks rides along in the data
        saved = json.loads(archive.read("data"))
    assert not [key for key in saved if key.startswith("_cached")]
    loaded = RD2.load(tmp_path / "rd2.zip", env=make_vec_env("Pendulum-v1", n_envs=2, seed=1))
    assert loaded.policy.head_net_arch == [8]
    shapes = {name: tensor.shape for name, tensor in model.policy.state_dict().items()}
    assert shapes == {name: tensor.shape for name, tensor in loaded.policy.state_dict().items()}
    obs = np.random.default_rng(1).uniform(-1, 1, (6, 2, 3)).astype(np.float32)
    state_a = state_b = None
    for step in range(6):
        start = np.array([step == 0] * 2)
        action_a, state_a = model.predict(obs[step], state=state_a, episode_start=start)
        action_b, state_b = loaded.predict(obs[step], state=state_b, episode_start=start)
        np.testing.assert_allclose(action_a, action_b, rtol=1e-6)
    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    assert isinstance(loaded.replay_buffer, RecurrentPrioritizedReplayBuffer)
    np.testing.assert_array_equal(loaded.replay_buffer.windows.tree.nodes, model.replay_buffer.windows.tree.nodes)
    updates = loaded._n_updates
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded._n_updates > updates and loaded.num_timesteps >= 300


def test_load_with_new_replay_settings_builds_a_matching_buffer(tmp_path):
    model = small_rd2("Pendulum-v1")
    model.save(tmp_path / "rd2.zip")
    loaded = RD2.load(tmp_path / "rd2.zip", sequence_length=4, n_step=2, env=make_vec_env("Pendulum-v1"))
    assert (loaded.replay_buffer.sequence_length, loaded.replay_buffer.n_step) == (4, 2)
    three_actors = RD2.load(tmp_path / "rd2.zip", exploration_sigma=0.05, env=make_vec_env("Pendulum-v1", n_envs=3))
    three_actors.learn(10)
    np.testing.assert_allclose(three_actors.action_noise.scales, 0.05 ** (1 + 7.0 * np.arange(3) / 2))
    loaded.learn(120)
    assert loaded.replay_buffer.sample(2).mask.shape == (2, 4)


@pytest.mark.parametrize("critic_action_input", ["head", "lstm", "history"])
def test_every_critic_layout_trains_and_reloads(tmp_path, critic_action_input):
    model = small_rd2("Pendulum-v1", policy_kwargs={**SMALL, "critic_action_input": critic_action_input})
    model.learn(150)
    batch = model.replay_buffer.sample(2)
    obs, previous = batch.observations[:, :8], batch.previous_actions[:, :8]
    q_before, _ = model.critic(obs, th.zeros(2, 8, 1), previous_actions=previous)
    model.save(tmp_path / "rd2.zip")
    loaded = RD2.load(tmp_path / "rd2.zip")
    assert loaded.policy.critic_action_input == critic_action_input
    q_after, _ = loaded.critic(obs, th.zeros(2, 8, 1), previous_actions=previous)
    th.testing.assert_close(q_before, q_after)
    if critic_action_input == "history":  # the past actions reach Q
        q_other, _ = loaded.critic(obs, th.zeros(2, 8, 1), previous_actions=previous + 0.5)
        assert not th.allclose(q_other[:, 1:], q_after[:, 1:])
        with pytest.raises(ValueError, match="previous_actions"):
            loaded.critic(obs, th.zeros(2, 8, 1))
    with pytest.raises(ValueError, match="critic_action_input"):
        small_rd2("Pendulum-v1", policy_kwargs={**SMALL, "critic_action_input": "middle"})


@pytest.mark.parametrize("critic_action_input", ["lstm", "history"])
def test_critic_layer_norm_normalises_the_critics_hidden_layers_only(tmp_path, critic_action_input):
    kwargs = {**SMALL, "head_net_arch": [16], "n_critics": 2, "critic_action_input": critic_action_input}
    model = small_rd2("Pendulum-v1", policy_kwargs={**kwargs, "critic_layer_norm": True})
    plain = small_rd2("Pendulum-v1", policy_kwargs=kwargs)
    norms = [m for m in model.critic.modules() if isinstance(m, th.nn.LayerNorm)]
    assert len(norms) == 2 * 2  # encoder and head layer of each critic
    assert not any(isinstance(m, th.nn.LayerNorm) for m in [*model.actor.modules(), *plain.critic.modules()])
    model.learn(150)
    batch = model.replay_buffer.sample(2)
    obs, previous = batch.observations[:, :8], batch.previous_actions[:, :8]
    q_before, _ = model.critic(obs, th.zeros(2, 8, 1), previous_actions=previous)
    model.save(tmp_path / "rd2.zip")
    loaded = RD2.load(tmp_path / "rd2.zip")
    assert loaded.policy.critic_layer_norm
    th.testing.assert_close(q_before, loaded.critic(obs, th.zeros(2, 8, 1), previous_actions=previous)[0])


def test_actor_previous_action_reads_the_action_executed_and_reloads(tmp_path):
    policy_kwargs = {**SMALL, "actor_previous_action": True}
    model = small_rd2(make_vec_env("Pendulum-v1", n_envs=2, seed=0), policy_kwargs=policy_kwargs)
    assert model.actor.encoder[0].in_features == 3 + 1  # observation and previous action
    model.learn(200)
    # the state the actor reads next holds the action executed (exploration noise included), as the replay stores it
    previous = model._last_lstm_states[2]
    assert previous.shape == (1, 2, 1)
    last_row = (model.replay_buffer.pos - 1) % model.replay_buffer.buffer_size
    np.testing.assert_array_equal(previous[0], model.replay_buffer.actions[last_row])
    with th.no_grad():  # a larger output layer, so that the previous action visibly moves the action
        model.actor.head[-2].weight.normal_(0.0, 1.0)
    obs = np.array([[1.0, 0.0, 0.5]] * 2, dtype=np.float32)
    action, state = model.predict(obs, state=model.policy.initial_state(2), episode_start=np.array([True, True]))
    assert len(state) == 3 and np.allclose(state[2][0], model.policy.scale_action(action))
    pushed = (state[0], state[1], state[2] + 0.5)
    moved, _ = model.predict(obs, state=pushed, episode_start=np.array([False, False]))
    kept, _ = model.predict(obs, state=state, episode_start=np.array([False, False]))
    assert not np.allclose(moved, kept)  # the previous action reaches the actor
    restart, _ = model.predict(obs, state=pushed, episode_start=np.array([True, True]))
    np.testing.assert_allclose(restart, action, rtol=1e-6)  # an episode start zeroes it with the LSTM state
    with pytest.raises(ValueError, match="previous_action"):
        model.predict(obs, state=state[:2])
    with pytest.raises(ValueError, match="previous_actions"):
        model.actor(th.zeros(2, 4, 3))
    model.save(tmp_path / "rd2.zip")
    loaded = RD2.load(tmp_path / "rd2.zip", env=make_vec_env("Pendulum-v1", n_envs=2, seed=1))
    assert loaded.policy.actor_previous_action
    again, _ = loaded.predict(obs, state=pushed, episode_start=np.array([False, False]))
    np.testing.assert_allclose(again, moved, rtol=1e-6)
    mean, _ = evaluate_policy(loaded, loaded.get_env(), n_eval_episodes=1)  # the evaluation threads the state
    assert np.isfinite(mean)
    updates = loaded._n_updates
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded._n_updates > updates


def test_actor_observation_dims_hides_the_critic_state_from_the_actor(tmp_path):
    """An asymmetric actor-critic: the actor reads the leading features, the critics all of them; the deployed
    policy takes just the actor's features; the setting is saved, and a bad value names itself."""
    policy_kwargs = {**SMALL, "actor_observation_dims": 2, "n_critics": 2}
    model = small_rd2(make_vec_env("Pendulum-v1", n_envs=2, seed=0), policy_kwargs=policy_kwargs)
    assert model.actor.encoder[0].in_features == 2 and model.actor_target.encoder[0].in_features == 2
    assert all(critic.trunk.encoder[0].in_features == 3 + 1 for critic in model.critic.critics)  # observation, action
    model.learn(300)
    with th.no_grad():  # larger layers, so that every input visibly moves the outputs
        for parameter in [*model.actor.parameters(), *model.critic.parameters()]:
            parameter.normal_(0.0, 1.0)
    obs = np.array([[0.3, -0.7, 0.4], [0.9, 0.1, -0.5]], dtype=np.float32)
    hidden = obs.copy()
    hidden[:, 2] = [5.0, -5.0]
    action, _ = model.predict(obs, episode_start=np.array([True, True]))
    np.testing.assert_array_equal(model.predict(hidden, episode_start=np.array([True, True]))[0], action)
    np.testing.assert_array_equal(model.predict(obs[:, :2], episode_start=np.array([True, True]))[0], action)
    seen = th.as_tensor(obs)[:, None].repeat(1, 4, 1)
    q_seen = model.critic(seen, th.zeros(2, 4, 1))[0]
    q_hidden = model.critic(th.as_tensor(hidden)[:, None].repeat(1, 4, 1), th.zeros(2, 4, 1))[0]
    assert not th.allclose(q_seen, q_hidden)  # the critics read the feature the actor does not
    model.save(tmp_path / "rd2.zip")
    loaded = RD2.load(tmp_path / "rd2.zip")
    assert loaded.policy.actor_observation_dims == 2 and loaded.policy.actor_observation_shape == (2,)
    np.testing.assert_allclose(loaded.predict(obs[:, :2], episode_start=np.array([True, True]))[0], action, rtol=1e-6)
    for bad in (0, 3, 1.5, True):
        with pytest.raises(ValueError, match=r"actor_observation_dims must be None or an int in \[1, 2\]"):
            small_rd2(make_vec_env("Pendulum-v1", n_envs=1, seed=0), policy_kwargs={**SMALL, "actor_observation_dims": bad})


def test_an_env_with_critic_state_needs_an_actor_that_does_not_read_it(tmp_path):
    """The simulator's pose error reaches the critics only; the trained actor runs on the plain F/T env."""
    from sb3_rd2.evaluation import load_policy

    env = gym.make("rd2_envs/PegInHole-L1-v0", critic_state=True, max_episode_steps=30)
    with pytest.raises(ValueError, match=r"critic_state=True.*actor_observation_dims=6"):
        small_rd2(env)
    with pytest.raises(ValueError, match=r"critic_state=True.*actor_observation_dims=6"):  # an actor reading the pose
        small_rd2(env, policy_kwargs={**SMALL, "actor_observation_dims": 9})
    model = small_rd2(env, policy_kwargs={**SMALL, "actor_observation_dims": 6})
    model.learn(80)
    model.save(tmp_path / "asymmetric.zip")
    plain = gym.make("rd2_envs/PegInHole-L1-v0", max_episode_steps=30)
    policy = load_policy(str(tmp_path / "asymmetric.zip"), plain)
    obs, _ = plain.reset(seed=0)
    full, _ = env.reset(seed=0)
    np.testing.assert_array_equal(full[:6], obs)
    np.testing.assert_allclose(policy.predict(obs[None])[0], model.predict(full[None])[0], rtol=1e-6)
    with pytest.raises(ValueError, match="shape"):  # neither the actor's features nor the whole observation
        load_policy(str(tmp_path / "asymmetric.zip"), gym.make("Pendulum-v1"))
    env.close()
    plain.close()


def test_burn_in_starts_each_window_from_its_episode_past(tmp_path):
    policy_kwargs = {**SMALL, "actor_previous_action": True, "critic_action_input": "history", "n_critics": 2}
    model = small_rd2(make_vec_env("Pendulum-v1", n_envs=2, seed=0), policy_kwargs=policy_kwargs, burn_in=12)
    model.learn(400)
    live = np.flatnonzero(model.replay_buffer.windows.first >= 0)  # every window: some start their episode
    batch = model.replay_buffer._get_windows(live, beta=0.4, vec_env=None)
    prefix = batch.burn_in
    lengths = prefix.lengths.tolist()
    assert max(lengths) == 12 and min(lengths) == 0 and 8 in lengths  # deep in an episode, at and near its start
    states = model._start_states(batch)
    with th.no_grad():
        for b, length in enumerate(lengths):
            steps = slice(b, b + 1), slice(0, length)
            obs, actions, previous = prefix.observations[steps], prefix.actions[steps], prefix.previous_actions[steps]
            # each network's state is its own unroll over the steps before the window (zeros where there are none)
            for network, state in ((model.actor, states.actor), (model.actor_target, states.actor_target)):
                expected = network(obs, previous_actions=previous)[1] if length else (th.zeros(1, 1, 16),) * 2
                th.testing.assert_close(state[0][:, b : b + 1], expected[0])
                th.testing.assert_close(state[1][:, b : b + 1], expected[1])
            for index, critic in enumerate(model.critic.critics):
                expected = critic(obs, actions, previous_actions=previous)[1] if length else (th.zeros(1, 1, 16),) * 2
                th.testing.assert_close(states.of_critic(index)[0][:, b : b + 1], expected[0])
    # the update reads them: the same batch without its burn-in gives other TD errors
    twin = RD2.load(_saved(model, tmp_path / "twin.zip"), env=model.get_env())
    _, _, td_burned = model._update(batch)
    _, _, td_zero = twin._update(batch._replace(burn_in=None))
    assert not np.allclose(td_burned, td_zero)
    assert twin.burn_in == 12 and twin.replay_buffer.burn_in == 12
    twin.learn(100, reset_num_timesteps=False)  # resumes with it
    with pytest.raises(ValueError, match="burn_in must be an integer >= 0"):
        small_rd2("Pendulum-v1", burn_in=-4)


def _saved(model, path):
    model.save(path)
    return path


def test_actor_learning_rate_is_its_own_and_the_first_actions_are_small(tmp_path):
    model = small_rd2("Pendulum-v1", learning_rate=1e-3, actor_learning_rate=lambda progress: 1e-4 * (1 + progress) / 2)
    action, _ = model.predict(np.ones(3, dtype=np.float32))
    assert np.abs(action).max() < 0.05 * 2.0  # near zero (Pendulum's bound is 2): DDPG's small output layer
    model.learn(150)
    actor_rate = model.actor.optimizer.param_groups[0]["lr"]
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    assert 4e-5 < actor_rate < 1e-4  # the schedule, not the critic's rate
    model.save(tmp_path / "rd2.zip")
    assert RD2.load(tmp_path / "rd2.zip").actor_learning_rate(0.0) == pytest.approx(5e-5)


def test_td3_learner_twin_critics_delay_and_target_smoothing(tmp_path):
    policy_kwargs = {**SMALL, "n_critics": 2, "critic_action_input": "history"}
    model = small_rd2("Pendulum-v1", policy_kwargs=policy_kwargs, policy_delay=2, target_policy_noise=0.2)
    model.learn(150)
    batch = model.replay_buffer.sample(3)
    q, _ = model.critic(batch.observations[:, :8], batch.actions, previous_actions=batch.previous_actions[:, :8])
    assert q.shape == (3, 8, 2) and not th.allclose(q[..., 0], q[..., 1])  # two independent critics
    actor_before = [p.detach().clone() for p in model.actor.parameters()]
    critic_before = [p.detach().clone() for p in model.critic.parameters()]
    model._n_updates = 0  # the next update is the first of a pair: critics only
    model._update(model.replay_buffer.sample(4))
    assert all(th.equal(a, b) for a, b in zip(actor_before, model.actor.parameters(), strict=True))
    assert not all(th.equal(a, b) for a, b in zip(critic_before, model.critic.parameters(), strict=True))
    model._n_updates = 1
    model._update(model.replay_buffer.sample(4))
    assert not all(th.equal(a, b) for a, b in zip(actor_before, model.actor.parameters(), strict=True))
    model.save(tmp_path / "rd2.zip")
    loaded = RD2.load(tmp_path / "rd2.zip")
    assert loaded.policy.n_critics == 2 and loaded.policy_delay == 2 and loaded.target_policy_noise == 0.2
    with pytest.raises(ValueError, match="n_critics"):
        small_rd2("Pendulum-v1", policy_kwargs={**SMALL, "n_critics": 0})


@pytest.mark.parametrize("weight", [0.0, 0.5])
def test_action_l2_weight_pulls_the_actor_to_zero_where_the_critic_is_flat(tmp_path, weight):
    model = small_rd2("Pendulum-v1", learning_starts=10_000, action_l2_weight=weight)
    model.learn(200)  # random actions into the replay, no update yet
    with th.no_grad():
        # a flat critic: its output layer zeroed, so the Q term has no action gradient
        last = [m for m in model.critic.modules() if isinstance(m, th.nn.Linear)][-1]
        last.weight.zero_()
        last.bias.zero_()
        for group in model.critic.optimizer.param_groups:  # and kept flat: the critic's steps move nothing
            group["lr"] = 0.0
        for group in model.actor.optimizer.param_groups:
            group["lr"] = 1e-2
        # an actor far from zero: its output layer's bias at 1 (pre-tanh)
        out = [m for m in model.actor.modules() if isinstance(m, th.nn.Linear)][-1]
        out.bias.fill_(1.0)
    batch = model.replay_buffer.sample(4)
    observations = batch.observations[:, : batch.mask.shape[1]]
    before = model.actor(observations)[0].abs().mean().item()
    for _ in range(20):
        model._update(model.replay_buffer.sample(4))
    after = model.actor(observations)[0].abs().mean().item()
    if weight == 0:
        assert after == pytest.approx(before, abs=1e-6)  # no action gradient, no penalty: the actor stays
    else:
        assert after < 0.8 * before  # the penalty alone moves it towards zero
    model.save(tmp_path / "rd2.zip")
    assert RD2.load(tmp_path / "rd2.zip").action_l2_weight == weight


def test_corrupt_checkpoint_is_a_clear_error(tmp_path):
    path = tmp_path / "broken.zip"
    path.write_bytes(b"PK\x03\x04 this is not a model")
    with pytest.raises(ValueError, match=r"broken\.zip"):
        RD2.load(path)


def test_logger_keys_success_rate_and_progress_bar(tmp_path):
    env = make_vec_env(CueMemoryEnv, n_envs=2, seed=0)
    model = small_rd2(env, learning_starts=20)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(200, log_interval=2, progress_bar=True)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    for key in ("train/critic_loss", "train/actor_loss", "train/priority_mean", "train/is_weight_min", "rollout/success_rate"):
        assert key in header


def test_tensorboard_log(tmp_path):
    model = small_rd2("Pendulum-v1", tensorboard_log=str(tmp_path))
    model.learn(150)
    assert list(tmp_path.glob("RD2_1/events.out.tfevents.*"))


def test_is_beta_annealing_stays_in_range():
    model = small_rd2("Pendulum-v1", is_beta=0.4, is_beta_final=1.0, train_freq=(1, "episode"), gradient_steps=2)
    assert model._current_is_beta() == pytest.approx(0.4)
    model.learn(250)  # whole episodes of 200: the run overshoots its budget
    assert model._current_is_beta() == pytest.approx(1.0)


def test_target_update_interval_copies_by_tau():
    model = small_rd2("Pendulum-v1", tau=1.0, target_update_interval=1000, learning_starts=60)
    model.learn(200)
    actor = np.concatenate([p.detach().numpy().ravel() for p in model.actor.parameters()])
    target = np.concatenate([p.detach().numpy().ravel() for p in model.actor_target.parameters()])
    assert model._n_updates < 1000 and not np.allclose(actor, target)  # no copy yet
    model.target_update_interval = 1
    model.train(1, model.batch_size)
    target = np.concatenate([p.detach().numpy().ravel() for p in model.actor_target.parameters()])
    actor = np.concatenate([p.detach().numpy().ravel() for p in model.actor.parameters()])
    np.testing.assert_allclose(actor, target)  # tau = 1: a hard copy


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"sequence_length": 7}, "sequence_length"),
        ({"sequence_length": 0}, "sequence_length"),
        ({"n_step": 0}, "n_step"),
        ({"n_step": 8, "sequence_length": 8}, "n_step"),
        ({"priority_eta": 1.1}, "priority_eta"),
        ({"priority_alpha": -0.5}, "priority_alpha"),
        ({"is_beta": 2.0}, "is_beta"),
        ({"batch_size": 0}, "batch_size"),
        ({"target_update_interval": 0}, "target_update_interval"),
        ({"actor_learning_rate": 0.0}, "actor_learning_rate"),
        ({"policy_delay": 0}, "policy_delay"),
        ({"target_policy_noise": -0.1}, "target_policy_noise"),
        ({"action_l2_weight": -0.1}, "action_l2_weight"),
    ],
)
def test_bad_parameters_fail_in_the_constructor(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RD2("LSTMPolicy", "Pendulum-v1", **kwargs)


@pytest.mark.parametrize("env_id", ["CartPole-v1", "FrozenLake-v1"])
def test_discrete_spaces_are_rejected(env_id):
    with pytest.raises(TypeError, match="Box"):
        RD2("LSTMPolicy", env_id)


def test_dict_observations_are_rejected():
    class DictObs(gym.Env):
        observation_space = gym.spaces.Dict({"a": gym.spaces.Box(-1, 1, (2,))})
        action_space = gym.spaces.Box(-1, 1, (1,))

    with pytest.raises(TypeError, match="Box observation"):
        RD2("LSTMPolicy", DictObs())
