"""The shipped zoo configs: an entry for every task id and PendulumNoVel-v1, every key known, every model builds."""

from __future__ import annotations

import gymnasium as gym
import pytest
import yaml

import rd2_envs
from sb3_rd2.algorithms import ALGORITHMS, get_algorithm
from sb3_rd2.training import (
    build_model,
    build_vec_env,
    check_hyperparams,
    default_config_path,
    eval_expression,
    prepare_run,
)

TASK_IDS = [f"rd2_envs/{name}-v0" for name in rd2_envs.TASKS] + [
    f"rd2_envs/{name}-L{level}-v0" for name in rd2_envs.TASKS for level in rd2_envs.LEVELS
]


def test_task_ids_are_the_registered_ones():
    assert set(TASK_IDS) == {env_id for env_id in gym.registry if env_id.startswith("rd2_envs/")}


@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_every_task_id_has_a_valid_entry(algo):
    entries = yaml.safe_load(default_config_path(algo).read_text())
    for env_id in [*TASK_IDS, "PendulumNoVel-v1"]:
        assert env_id in entries, f"{algo}.yml has no entry for {env_id}"
        check_hyperparams(algo, get_algorithm(algo), entries[env_id], f"{algo}.yml [{env_id}]")
        for key in ("policy_kwargs", "monitor_kwargs", "normalize"):
            if isinstance(entries[env_id].get(key), str):
                assert isinstance(eval_expression(entries[env_id][key]), dict)
    check_hyperparams(algo, get_algorithm(algo), entries["default"], f"{algo}.yml [default]")


@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_pendulum_entry_builds_a_model(algo, tmp_path):
    spec = prepare_run(algo, "PendulumNoVel-v1", tmp_path, total_timesteps=10)
    env = build_vec_env(spec, spec.n_envs, seed=0, monitor_dir=None)
    try:
        model = build_model(spec, env)
        assert isinstance(model, get_algorithm(algo)) and model.n_envs == spec.hyperparams.get("n_envs", 1)
    finally:
        env.close()
