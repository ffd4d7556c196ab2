"""RD2 solves a task that no memoryless policy can: remember a cue shown only at the first step."""

import numpy as np
import pytest
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_rd2 import RD2
from sb3_rd2.envs import CueMemoryEnv

DELAY = 4  # the cue is 4 steps before the step that is rewarded


def success_rate(model, env, episodes=100):
    successes = []

    def record(locals_, _globals):
        if locals_["done"]:
            successes.append(locals_["info"].get("is_success", False))

    evaluate_policy(model, env, n_eval_episodes=episodes, callback=record)
    return float(np.mean(successes))


def test_a_memoryless_policy_cannot_solve_it_by_construction():
    env = CueMemoryEnv(delay=DELAY)
    last_observations, rates = {}, []
    for cue_seed in range(20):
        obs, _ = env.reset(seed=cue_seed)
        cue = obs[0]
        for _ in range(DELAY):
            obs, *_ = env.step(np.zeros(1))
        last_observations.setdefault(cue, obs)
        np.testing.assert_array_equal(obs, [0.0, 1.0])  # the rewarded step looks the same for both cues
    assert set(last_observations) == {-1.0, 1.0}
    # so a memoryless policy takes one action a on that step for both cues: at most one cue succeeds
    for action in np.linspace(-1, 1, 41):
        wins = []
        for cue_seed in range(40):
            env.reset(seed=cue_seed)
            for _ in range(DELAY):
                env.step(np.zeros(1))
            *_, info = env.step(np.array([action]))
            wins.append(info["is_success"])
        rates.append(np.mean(wins))
    assert max(rates) <= 0.75  # 1/2 in expectation; 40 episodes per action


@pytest.mark.slow
def test_rd2_solves_it_and_a_memoryless_learner_does_not():
    env = make_vec_env(CueMemoryEnv, n_envs=1, seed=0, env_kwargs=dict(delay=DELAY))
    model = RD2(
        "LSTMPolicy",
        env,
        learning_starts=200,
        batch_size=32,
        sequence_length=8,  # an episode (5 steps) is one padded window: the LSTM always sees the cue
        n_step=2,
        train_freq=4,
        gradient_steps=2,
        learning_rate=1e-3,
        policy_kwargs=dict(net_arch=[32], lstm_hidden_size=32),
        seed=0,
    )
    model.learn(2000)
    mean_reward, _ = evaluate_policy(model, env, n_eval_episodes=100)
    assert mean_reward > 0.9
    assert success_rate(model, env) >= 0.95

    # measurement: TD3 (no memory) with the same budget stays at chance
    td3 = TD3(
        "MlpPolicy", env, learning_starts=200, train_freq=4, gradient_steps=2, seed=0, policy_kwargs=dict(net_arch=[32, 32])
    )
    td3.learn(2000)
    assert success_rate(td3, env) <= 0.7
