"""A PBT member is built from the zoo entry exactly as ``rd2 train`` builds it: the same entry, envs and model."""

from __future__ import annotations

import pathlib

import numpy as np
import optuna
import pytest
import torch
import yaml
from sb3_contrib import RecurrentPPO
from stable_baselines3.common.vec_env import VecNormalize

from sb3_rd2.evaluation import NormalizedPolicy, load_policy
from sb3_rd2.pbt.population import PBTConfig, algorithm_kwargs, first_segment_attrs
from sb3_rd2.pbt.report import write_outputs
from sb3_rd2.pbt.space import SPACE_DEFAULTS, get_space, sample
from sb3_rd2.pbt.worker import member_spec, train_segment
from sb3_rd2.training import build_model, build_vec_env, default_config_path, prepare_run, read_zoo_config
from sb3_rd2.training.run_dir import checkpoint_files, load_model_checkpoint

ENV_ID = "rd2_envs/PegInHole-L1-v0"


def _wrappers(vec_env) -> list[type]:
    env, chain = vec_env.envs[0], []
    while env is not None:
        chain.append(type(env))
        env = getattr(env, "env", None)
    return chain


def test_a_pbt_member_is_the_rd2_train_run_of_its_entry(tmp_path: pathlib.Path) -> None:
    config = PBTConfig(algo="rd2", env_id=ENV_ID, population=2, budget=1000, checkpoint_dir=str(tmp_path))
    params = sample(get_space("rd2"), np.random.default_rng(0))
    member = member_spec(config, params)
    # what `rd2 train --algo rd2 --env ENV_ID --timesteps BUDGET --hyperparams ...` runs with the segment's values
    train = prepare_run(
        "rd2", ENV_ID, tmp_path / "run", hyperparams={**SPACE_DEFAULTS["rd2"], **algorithm_kwargs(params)},
        total_timesteps=member.total_timesteps,
    )  # fmt: skip
    assert member.hyperparams == train.hyperparams
    entry = read_zoo_config(default_config_path("rd2"), ENV_ID)
    for key in ("policy_kwargs", "buffer_size", "n_envs", "monitor_kwargs", "actor_learning_rate", "policy"):
        assert member.hyperparams[key] == entry[key], key  # the entry's, not PBT's own defaults

    envs = [build_vec_env(spec, spec.n_envs, seed=3, monitor_dir=None) for spec in (member, train)]
    try:
        assert _wrappers(envs[0]) == _wrappers(envs[1])
        assert envs[0].envs[0].info_keywords == envs[1].envs[0].info_keywords == ("is_success",)
        models = [build_model(spec, env, seed=3) for spec, env in zip((member, train), envs, strict=True)]
        assert models[0].buffer_size == 200_000 and models[0].n_envs == 2
        assert models[0].policy_kwargs["lstm_hidden_size"] == 64  # not Table I's 256 units
        for name in ("sequence_length", "n_step", "gradient_steps", "target_update_interval", "tau", "buffer_size"):
            assert getattr(models[0], name) == getattr(models[1], name), name
        first, second = (model.policy.state_dict() for model in models)
        assert first.keys() == second.keys()
        assert all(torch.equal(first[key], second[key]) for key in first)  # same architecture, same initial weights
    finally:
        for env in envs:
            env.close()


def test_a_segment_keeps_the_entrys_normalisation_and_wrappers(tmp_path: pathlib.Path) -> None:
    entry = {
        "policy": "MlpLstmPolicy", "n_envs": 2, "n_steps": 16, "batch_size": 16, "normalize": True,
        "env_wrapper": [{"gymnasium.wrappers.TimeLimit": {"max_episode_steps": 20}}],
        "policy_kwargs": "dict(lstm_hidden_size=8, net_arch=[8])",
    }  # fmt: skip
    zoo_file = tmp_path / "ppo_lstm.yml"
    zoo_file.write_text(yaml.safe_dump({"Pendulum-v1": entry}))
    config = PBTConfig(algo="ppo_lstm", env_id="Pendulum-v1", population=2, budget=64, checkpoint_dir=str(tmp_path),
                       config=str(zoo_file), ready_every=1, iteration_steps=32, eval_episodes=1, device="cpu")  # fmt: skip
    params = sample(get_space("ppo_lstm"), np.random.default_rng(0))
    result = train_segment(config, 0, first_segment_attrs(0), params)
    model_file, _ = checkpoint_files(pathlib.Path(result["checkpoint"]).parent)
    assert pathlib.Path(result["checkpoint"]) == model_file
    # 20-step episodes (the entry's wrapper): the evaluation's return is 20 rewards of at most 16.3 in size
    assert -20 * 16.3 <= result["mean_return"] <= 0 and result["member_steps_end"] == 32

    spec = member_spec(config, params)
    env = build_vec_env(spec, spec.n_envs, seed=0, monitor_dir=None)
    try:
        assert isinstance(env, VecNormalize)
        model = load_model_checkpoint(model_file, RecurrentPPO, env, device="cpu")
        assert model.n_envs == 2 and model.n_steps == 16 and model.policy.lstm_actor.hidden_size == 8
        assert env.obs_rms.count > 1  # the segment's normalisation statistics were saved and loaded with the model
    finally:
        env.close()

    # the population's best model keeps them beside it, where `rd2 evaluate` looks
    trial = optuna.trial.create_trial(value=0.0, user_attrs={**first_segment_attrs(0), **result})
    paths = write_outputs(config, [trial])
    assert paths["vec_normalize"] == paths["best_model"].parent / "vecnormalize.pkl"
    policy = load_policy(str(paths["best_model"]), env=None, algo="ppo_lstm")
    assert isinstance(policy, NormalizedPolicy) and policy.statistics.obs_rms.count == env.obs_rms.count


def test_the_soft_target_space_keeps_the_entrys_target_updates(tmp_path: pathlib.Path) -> None:
    entry = read_zoo_config(default_config_path("rd2"), ENV_ID)
    params = sample(get_space("rd2_soft_targets"), np.random.default_rng(0))
    assert "target_update_interval" not in params
    options = dict(algo="rd2", env_id=ENV_ID, population=2, budget=1000, checkpoint_dir=str(tmp_path))
    soft = member_spec(PBTConfig(**options, space="rd2_soft_targets"), params)
    assert soft.hyperparams.get("tau") == entry.get("tau") and soft.hyperparams["n_step"] == params["n_step"]
    assert soft.hyperparams.get("target_update_interval") == entry.get("target_update_interval")
    hard = member_spec(PBTConfig(**options), params)
    assert hard.hyperparams["tau"] == 1.0  # the rd2 space copies the targets


def test_a_segments_schedules_run_over_the_members_whole_budget():
    from stable_baselines3 import DDPG

    from sb3_rd2.pbt.worker import member_progress_callback

    model = DDPG("MlpPolicy", "Pendulum-v1", learning_starts=10, batch_size=8, policy_kwargs=dict(net_arch=[8]))
    model.learn(50, callback=member_progress_callback(200), reset_num_timesteps=False)  # the first segment
    assert model._current_progress_remaining == pytest.approx(1 - 50 / 200, abs=0.02)
    model.learn(50, callback=member_progress_callback(200), reset_num_timesteps=False)  # the next one
    assert model._current_progress_remaining == pytest.approx(1 - 100 / 200, abs=0.02)
    model.learn(50, reset_num_timesteps=False)  # SB3 alone: the segment's end is the end of training
    assert model._current_progress_remaining == pytest.approx(0.0, abs=0.02)
