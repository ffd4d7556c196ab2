"""add_demonstrations: controller episodes stored in the replay through the algorithm's own storing path."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from stable_baselines3 import DDPG
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

from sb3_rd2 import RD2
from sb3_rd2.demonstrations import add_demonstrations

TINY = dict(net_arch=[8], lstm_hidden_size=8)


class Swing:
    """A Pendulum controller in env units (torque in [-2, 2]) that records what it was shown."""

    def __init__(self) -> None:
        self.resets = 0
        self.seen: list[np.ndarray] = []

    def reset(self) -> None:
        self.resets += 1

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self.seen.append(np.array(obs))
        return np.array([2.0 * np.sign(obs[2]) if obs[2] != 0 else 1.5], dtype=np.float32)


def rd2(env, **kwargs) -> RD2:
    return RD2(
        "LSTMPolicy", env, sequence_length=8, n_step=2, buffer_size=2000, learning_starts=10, policy_kwargs=TINY, **kwargs
    )


def test_rd2_stores_the_demonstrated_episodes_and_learns_on() -> None:
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=0)  # 200-step episodes
    model = rd2(env)
    controllers = [Swing(), Swing()]
    summary = add_demonstrations(model, controllers, episodes=3, seed=1)
    buffer = model.replay_buffer
    assert model.num_timesteps == 0  # demonstrations are not part of the learning budget
    assert summary.steps == 2 * 400  # two envs in step: the 3rd and 4th episode end together at step 400
    assert len(summary.returns) == 3 and all(r < 0 for r in summary.returns)
    assert buffer.stored_transitions() == 800
    # the stored actions are the controllers' torques in the policy's [-1, 1] units (Pendulum: [-2, 2])
    for i, controller in enumerate(controllers):
        torques = np.array([Swing()(obs)[0] for obs in controller.seen])
        np.testing.assert_allclose(buffer.actions[:400, i, 0], torques / 2.0, atol=1e-6)
        np.testing.assert_allclose(buffer.observations[:400, i], np.array(controller.seen), atol=1e-6)
    assert all(c.resets >= 2 for c in controllers)
    # every stored transition is covered by a released window, and learning continues from a fresh reset
    batch = buffer.sample(4, beta=0.4)
    assert batch.observations.shape[0] == 4
    model.learn(50)
    assert 50 <= model.num_timesteps < 50 + 2 * model.train_freq.frequency


def test_action_noise_perturbs_the_stored_actions_within_bounds() -> None:
    env = make_vec_env("Pendulum-v1", n_envs=1, seed=0)
    clean, noisy = rd2(env), rd2(make_vec_env("Pendulum-v1", n_envs=1, seed=0))
    add_demonstrations(clean, [Swing()], episodes=1, seed=3)
    add_demonstrations(noisy, [Swing()], episodes=1, action_noise=0.3, seed=3)
    a, b = clean.replay_buffer.actions[:200].ravel(), noisy.replay_buffer.actions[:200].ravel()
    assert np.abs(b).max() <= 1.0
    assert 0.1 < np.std(b - a) < 0.5  # clipping at +-1 shrinks the 0.3 noise a little where the torque saturates


def test_plain_sb3_algorithm_and_vec_normalize() -> None:
    env = VecNormalize(make_vec_env("Pendulum-v1", n_envs=1, seed=0))
    model = DDPG("MlpPolicy", env, buffer_size=1000, learning_starts=10)
    controller = Swing()
    summary = add_demonstrations(model, [controller], episodes=1, seed=0)
    assert model.replay_buffer.size() == 200 == summary.steps
    # the controller saw the raw observation ([cos, sin, thdot], |cos| <= 1), and the buffer stores it raw
    seen = np.array(controller.seen)
    assert np.abs(seen[:, :2]).max() <= 1.0 + 1e-6
    np.testing.assert_allclose(model.replay_buffer.observations[:200, 0], seen[:200], atol=1e-5)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(demonstrators=[]), "one controller per env"),
        (dict(episodes=0), "episodes must be a positive int"),
        (dict(action_noise=-0.1), "action_noise must be"),
    ],
)
def test_bad_input(kwargs, message) -> None:
    model = rd2(make_vec_env("Pendulum-v1", n_envs=1, seed=0))
    arguments = {"demonstrators": [Swing()], "episodes": 1, **kwargs}
    with pytest.raises(ValueError, match=message):
        add_demonstrations(model, **arguments)


@pytest.mark.slow
def test_scripted_controller_demonstrates_the_lap_joint_through_subproc_actors() -> None:
    # "module:id" makes each actor process import rd2_envs, which registers the id
    env = make_vec_env("rd2_envs:rd2_envs/LapJoint-L1-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv)
    try:
        model = rd2(env)
        summary = add_demonstrations(model, env.env_method("scripted_controller"), episodes=2, seed=0)
        assert summary.success_rate == 1.0  # at L1 the force-guided controller inserts every time
        assert all(r > 0 for r in summary.returns)  # the success bonus outweighs the distance penalties
        rewards = model.replay_buffer.rewards[: summary.steps // 2].ravel()
        assert rewards.max() > 50  # the +100 success step is in the replay
    finally:
        env.close()


def test_a_controller_demonstrates_to_an_asymmetric_actor_on_what_the_actor_reads() -> None:
    # critic_state=True appends the true pose to the F/T reading; the scripted controller reads F/T only
    env = make_vec_env("rd2_envs:rd2_envs/LapJoint-L1-v0", n_envs=1, seed=0, env_kwargs=dict(critic_state=True))
    model = RD2(
        "LSTMPolicy", env, sequence_length=8, n_step=2, buffer_size=2000, learning_starts=10,
        policy_kwargs=dict(TINY, actor_observation_dims=6),
    )  # fmt: skip
    controllers = env.env_method("scripted_controller")
    seen: list[np.ndarray] = []

    def watched(obs: np.ndarray) -> np.ndarray:
        seen.append(np.array(obs))
        return controllers[0](obs)

    watched.reset = controllers[0].reset  # type: ignore[attr-defined]
    summary = add_demonstrations(model, [watched], episodes=1, seed=0)
    assert summary.success_rate == 1.0
    assert {o.shape for o in seen} == {(6,)}
    stored = model.replay_buffer.observations[: summary.steps, 0]
    assert stored.shape[-1] == 12  # the critics' state is stored beside it
    np.testing.assert_allclose(stored[:, :6], np.array(seen), atol=1e-6)


class Constant:
    """Demonstrates one fixed torque (env units)."""

    def __init__(self, torque: float) -> None:
        self.torque = torque

    def reset(self) -> None:
        pass

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.array([self.torque], dtype=np.float32)


def test_behaviour_cloning_pulls_the_actor_to_the_demonstrated_action(tmp_path) -> None:
    def trained(bc_weight: float) -> tuple[RD2, float]:
        env = make_vec_env("Pendulum-v1", n_envs=1, seed=0)
        model = rd2(env, demonstration_bc_weight=bc_weight, demonstration_q_filter=False, learning_rate=3e-3, seed=0)
        add_demonstrations(model, [Constant(1.5)], episodes=2, seed=0)  # 0.75 in the policy's units
        model.learn(800)
        observations = model.demonstration_buffer.observations[:200, 0]
        actions, _ = model.predict(observations, deterministic=True)  # 200 fresh states, one step each
        return model, float(np.abs(actions / 2.0 - 0.75).mean())

    model, gap = trained(50.0)
    _, gap_without = trained(0.0)
    assert gap < 0.25 and gap_without > 1.0  # without the term the actor ends at the other bound
    assert model.logger.name_to_value["train/bc_loss"] >= 0.0
    # the demonstrations survive save / load
    model.save(tmp_path / "m.zip")
    loaded = RD2.load(tmp_path / "m.zip")
    assert loaded.demonstration_buffer is not None
    assert loaded.demonstration_buffer.stored_transitions() == 400 and len(loaded.demonstration_steps) == 400
    np.testing.assert_array_equal(loaded.demonstration_buffer.actions[:400], model.demonstration_buffer.actions[:400])
    # saved once, as steps: the buffer is rebuilt at load, for the settings the model is loaded with
    with zipfile.ZipFile(tmp_path / "m.zip") as archive:
        assert "demonstration_buffer" not in json.loads(archive.read("data"))
    longer = RD2.load(tmp_path / "m.zip", sequence_length=12)
    assert longer.demonstration_buffer.sequence_length == 12 == longer.replay_buffer.sequence_length
    assert longer.demonstration_buffer.sample(4).mask.shape[1] == 12


def test_behaviour_cloning_reaches_an_actor_that_reads_the_previous_action() -> None:
    # the cloning term unrolls the actor over demonstrated windows with their own previous actions
    env = make_vec_env("Pendulum-v1", n_envs=1, seed=0)
    model = RD2(
        "LSTMPolicy", env, sequence_length=8, n_step=2, buffer_size=2000, learning_starts=10, seed=0,
        policy_kwargs={**TINY, "actor_previous_action": True}, demonstration_bc_weight=50.0, learning_rate=3e-3,
    )  # fmt: skip
    add_demonstrations(model, [Constant(1.5)], episodes=2, seed=0)
    model.learn(800)
    observations = model.demonstration_buffer.observations[:200, 0]
    state = model.policy.initial_state(200)
    state = (state[0], state[1], np.full((1, 200, 1), 0.75, dtype=np.float32))  # the demonstrations' own previous action
    actions, _ = model.predict(observations, state=state, episode_start=np.zeros(200, dtype=bool))
    assert float(np.abs(actions / 2.0 - 0.75).mean()) < 0.25


def test_demonstrations_accumulate_over_calls() -> None:
    model = rd2(make_vec_env("Pendulum-v1", n_envs=1, seed=0))
    add_demonstrations(model, [Constant(1.0)], episodes=1)
    add_demonstrations(model, [Constant(-1.0)], episodes=1)
    assert model.demonstration_buffer.stored_transitions() == 400
    assert set(np.unique(model.demonstration_buffer.actions[:400])) == {-0.5, 0.5}


def test_episodes_left_running_by_one_call_end_there_in_the_cloning_buffer_too() -> None:
    # episodes of 30 and 45 steps: the first call stops at step 30 with the second env's episode running
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = DummyVecEnv([lambda steps=steps: gym.make("Pendulum-v1", max_episode_steps=steps) for steps in (30, 45)])
    model = rd2(env, demonstration_bc_weight=0.1)
    add_demonstrations(model, [Constant(1.0), Constant(1.0)], episodes=1, seed=0)
    add_demonstrations(model, [Constant(1.0), Constant(1.0)], episodes=1, seed=1)
    replay, cloning = model.replay_buffer, model.demonstration_buffer
    np.testing.assert_array_equal(np.flatnonzero(replay.dones[: replay.pos, 1]), [29, 59])
    np.testing.assert_array_equal(np.flatnonzero(cloning.dones[:60, 1]), [29, 59])
    assert cloning.timeouts[29, 1]  # a truncation: its targets bootstrap


def test_demonstrations_after_learning_do_not_continue_its_running_episode() -> None:
    model = rd2(make_vec_env("Pendulum-v1", n_envs=1, seed=0))
    model.learn(25)  # stops 25 steps into a 200-step episode
    stored = model.replay_buffer.pos
    assert not model.replay_buffer.dones[:stored].any()
    add_demonstrations(model, [Constant(1.0)], episodes=1, seed=0)
    assert model.replay_buffer.dones[stored - 1, 0]  # the learning episode ends where learning stopped
    assert np.flatnonzero(model.replay_buffer.dones[:, 0]).tolist() == [stored - 1, stored + 199]


def test_bad_behaviour_cloning_settings() -> None:
    env = make_vec_env("Pendulum-v1", n_envs=1, seed=0)
    with pytest.raises(ValueError, match="demonstration_bc_weight"):
        rd2(env, demonstration_bc_weight=-1.0)
    with pytest.raises(ValueError, match="demonstration_batch_size"):
        rd2(env, demonstration_batch_size=0)


@pytest.mark.slow
def test_callback_demonstrates_once_per_model_and_rd2_train_takes_it_from_the_config(tmp_path) -> None:
    import yaml

    import rd2_envs  # noqa: F401
    from sb3_rd2.demonstrations import DemonstrationCallback
    from sb3_rd2.training import prepare_run, train

    env = make_vec_env("rd2_envs/LapJoint-L1-v0", n_envs=1, seed=0)
    model = rd2(env)
    callback = DemonstrationCallback(episodes=1, seed=0)
    model.learn(60, callback=callback)
    assert callback.summary is not None and callback.summary.success_rate == 1.0
    stored = len(model.demonstration_steps)
    assert stored == callback.summary.steps and model.num_timesteps >= 60
    model.learn(60, callback=DemonstrationCallback(episodes=1), reset_num_timesteps=False)
    assert len(model.demonstration_steps) == stored  # not demonstrated again
    env.close()

    entry = {
        "policy": "LSTMPolicy",
        "n_envs": 1,
        "learning_starts": 20,
        "sequence_length": 8,
        "n_step": 2,
        "demonstration_bc_weight": 0.4,
        "policy_kwargs": "dict(net_arch=[8], lstm_hidden_size=8)",
        "callback": [{"sb3_rd2.demonstrations.DemonstrationCallback": {"episodes": 1}}],
    }
    config = tmp_path / "rd2.yml"
    config.write_text(yaml.safe_dump({"rd2_envs/LapJoint-L1-v0": entry}))
    spec = prepare_run("rd2", "rd2_envs/LapJoint-L1-v0", tmp_path / "run", config=config, total_timesteps=80,
                       eval_freq=80, n_eval_episodes=1, tensorboard=False)  # fmt: skip
    trained = RD2.load(train(spec))
    assert len(trained.demonstration_steps) > 0 and trained.demonstration_bc_weight == 0.4


def test_callback_demonstrates_a_force_reflex_without_the_search() -> None:
    import rd2_envs  # noqa: F401
    from rd2_envs.scripted import FORCE_REFLEX
    from rd2_envs.units import FORCE_SCALE
    from sb3_rd2.demonstrations import DemonstrationCallback

    env = make_vec_env("rd2_envs/PegInHole-L2-v0", n_envs=1, seed=0, env_kwargs={"max_episode_steps": 80})
    model = rd2(env)
    callback = DemonstrationCallback(episodes=1, seed=0, controller_kwargs=FORCE_REFLEX)
    model.learn(10, callback=callback)
    obs, _next, actions = (np.concatenate([step[k] for step in model.demonstration_steps]) for k in range(3))
    assert callback.summary is not None and callback.summary.steps == 80
    assert not callback.summary.successes[0]  # 6-8 mm off: pressing alone does not assemble it
    # only the z speed moves: the force loop from the first step (no tare lifting off), and from the middle of
    # the episode on it holds press_force
    assert np.all(actions[:, [0, 1, 3, 4, 5]] == 0.0) and actions[0, 2] < 0
    with pytest.raises(ValueError, match="tare_steps"):
        env.env_method("scripted_controller", tare_steps=-1)
    assert abs(np.mean(obs[40:, 2]) * FORCE_SCALE - 15.0) < 3.0
    env.close()


def test_callback_takes_the_models_seed_when_it_has_none() -> None:
    from sb3_rd2.demonstrations import DemonstrationCallback

    stored = []
    for _ in range(2):
        env = make_vec_env("Pendulum-v1", n_envs=1)
        model = rd2(env, seed=3)
        callback = DemonstrationCallback(episodes=1, action_noise=0.5)
        callback.demonstrators = lambda: [Swing()]  # type: ignore[method-assign]
        model.learn(10, callback=callback)
        stored.append(np.concatenate([step[2] for step in model.demonstration_steps]))
    np.testing.assert_array_equal(stored[0], stored[1])  # same seed: the same noisy demonstrated actions
