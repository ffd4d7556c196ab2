"""The shipped zoo configs: an entry for every task id and PendulumNoVel-v1, every key known, every model builds."""

from __future__ import annotations

import gymnasium as gym
import pytest
import yaml

import rd2_envs
from rd2_envs.tasks import TASKS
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


def test_own_experience_has_every_compared_learner_and_only_demonstration_free_entries():
    folder = default_config_path("rd2").parent / "own_experience"
    assert {path.stem for path in folder.glob("*.yml")} == {"rd2", "apex_ddpg", "ppo_lstm"}
    for path in folder.glob("*.yml"):
        for env_id, entry in yaml.safe_load(path.read_text()).items():
            check_hyperparams(path.stem, get_algorithm(path.stem), entry, f"{path.name} [{env_id}]")
            assert "demonstration_bc_weight" not in entry and "Demonstration" not in str(entry.get("callback")), env_id
            assert "StartRangeCallback" in str(entry.get("callback")), env_id  # the same training starts


OWN_EXPERIENCE_ENV_IDS = [f"rd2_envs/{name}-L{level}-v0" for name in rd2_envs.TASKS for level in rd2_envs.LEVELS[1:]]


@pytest.mark.parametrize("algo", ["rd2", "apex_ddpg", "ppo_lstm"])
def test_own_experience_covers_levels_2_to_5_with_starts_out_to_the_level_edge(algo):
    """Every discriminative level has an entry; its training starts reach the level's far edge and nearer ones."""
    entries = yaml.safe_load((default_config_path(algo).parent / "own_experience" / f"{algo}.yml").read_text())
    assert sorted(entries) == sorted(OWN_EXPERIENCE_ENV_IDS)
    for env_id, entry in entries.items():
        registered = gym.spec(env_id).kwargs
        near, far = (1e3 * bound for bound in TASKS[registered["task"]].levels[registered["level"]].lateral)
        ((low, high),) = (kwargs["lateral_mm"] for callback in entry["callback"] for kwargs in callback.values())
        assert high == pytest.approx(far) and low < near, env_id


@pytest.mark.parametrize("env_id", OWN_EXPERIENCE_ENV_IDS)
@pytest.mark.parametrize("algo", ["rd2", "apex_ddpg"])
def test_own_experience_entries_build_the_asymmetric_recipe(algo, env_id, tmp_path):
    """``zoo_configs/own_experience`` (no demonstrations): the critics read the pose, the actor the F/T sensor."""
    from stable_baselines3.common.vec_env import VecNormalize

    config = default_config_path(algo).parent / "own_experience" / f"{algo}.yml"
    spec = prepare_run(algo, env_id, tmp_path, config=config, total_timesteps=10)
    env = build_vec_env(spec, spec.n_envs, seed=0, monitor_dir=None)
    try:
        model = build_model(spec, env)
        assert isinstance(env, VecNormalize) and env.observation_space.shape[0] > 6  # F/T plus the critic state
        assert model.policy.actor_observation_shape == (6,) and model.action_l2_weight == 0.1
    finally:
        env.close()


#: each measured own-experience entry and the committed run that measured it
MEASURED_OWN_EXPERIENCE = {
    "rd2_envs/PegInHole-L2-v0": "ablation_peginhole_l2_v04_cs_l2_normobs_200k",
    "rd2_envs/PegInHole-L3-v0": "ablation_peginhole_l3_v04_cs_l2_normobs_800k",
    "rd2_envs/LapJoint-L2-v0": "ablation_lapjoint_l2_v04_cs_l2_normobs_250k",
    "rd2_envs/LapJoint-L4-v0": "lapjoint_l4_from_l2_400k",  # continued from the L2 runs (rd2 train -i)
    "rd2_envs/LapJoint-L5-v0": "lapjoint_l5_from_l4",  # continued from the L4 continuation
}


@pytest.mark.parametrize("env_id", sorted(MEASURED_OWN_EXPERIENCE))
def test_own_experience_rd2_entries_are_the_measured_runs(env_id):
    """The config is what RESULTS.md measured: the committed run's values, but for the budget and buffer size."""
    import pathlib

    folder = default_config_path("rd2").parent
    entry = yaml.safe_load((folder / "own_experience" / "rd2.yml").read_text())[env_id]
    results = pathlib.Path(__file__).parents[1] / "benchmarks" / "results" / MEASURED_OWN_EXPERIENCE[env_id]
    measured = yaml.safe_load((results / "rd2_hyperparams.yml").read_text())
    assert measured.pop("demonstration_bc_weight") == 0.0

    def comparable(values: dict) -> dict:
        values = {key: value for key, value in values.items() if key not in ("n_timesteps", "buffer_size")}
        for key in ("policy_kwargs", "normalize", "monitor_kwargs"):
            values[key] = eval_expression(values[key])
        return values

    assert comparable(entry) == comparable(measured)
    assert entry["buffer_size"] >= entry["n_timesteps"]  # the buffer holds the whole run, as the measured 10^6 did
