"""The training entry (sb3_rd2.training) and ``rd2 train``: input checks, outputs, resume."""

from __future__ import annotations

import json

import pytest
import yaml

from sb3_rd2.cli import main
from sb3_rd2.training import prepare_run, read_evaluations, train

TINY_DDPG = {
    "policy": "MlpPolicy",
    "learning_starts": 50,
    "batch_size": 16,
    "noise_type": "normal",
    "noise_std": 0.1,
    "policy_kwargs": "dict(net_arch=[16, 16])",
}


def write_config(path, entries):
    path.write_text(yaml.safe_dump(entries))
    return path


@pytest.fixture
def ddpg_config(tmp_path):
    return write_config(tmp_path / "ddpg.yml", {"Pendulum-v1": TINY_DDPG})


def test_unknown_algorithm(tmp_path):
    with pytest.raises(ValueError, match=r"unknown algorithm 'sac2'.*known algorithms: apex_ddpg, ddpg, ppo_lstm, rd2"):
        prepare_run("sac2", "Pendulum-v1", tmp_path)


def test_unknown_env_id_suggests_close_ids(tmp_path, ddpg_config):
    with pytest.raises(ValueError, match=r"unknown env id 'Pendulum-v9'; did you mean .*Pendulum-v1"):
        prepare_run("ddpg", "Pendulum-v9", tmp_path, config=ddpg_config)


@pytest.mark.parametrize("content", [None, "Pendulum-v1: [unclosed", "- a list\n- not a mapping\n"])
def test_unreadable_config(tmp_path, content):
    path = tmp_path / "bad.yml"
    if content is not None:
        path.write_text(content)
    with pytest.raises(ValueError, match="zoo config"):
        prepare_run("ddpg", "Pendulum-v1", tmp_path, config=path)


def test_config_without_entry(tmp_path):
    config = write_config(tmp_path / "c.yml", {"CartPole-v1": TINY_DDPG})
    with pytest.raises(ValueError, match="no entry for 'Pendulum-v1' and no 'default' entry"):
        prepare_run("ddpg", "Pendulum-v1", tmp_path, config=config)


def test_unknown_config_keys_are_named(tmp_path):
    config = write_config(tmp_path / "c.yml", {"default": {**TINY_DDPG, "learning_rat": 1e-3, "n_stepz": 3}})
    with pytest.raises(
        ValueError, match=r"unknown hyperparameter\(s\) for ddpg: 'learning_rat' \(did you mean \['learning_rate'\]"
    ):
        prepare_run("ddpg", "Pendulum-v1", tmp_path, config=config)


@pytest.mark.parametrize(
    "values, message",
    [
        ({"policy_kwargs": "dict(net_arch=[64"}, "policy_kwargs .* is not a valid expression"),
        ({"env_wrapper": "gymnasium.wrappers.NoSuchWrapper"}, "env_wrapper: cannot import"),
        ({"noise_type": "pink"}, "noise_type must be one of normal, ornstein-uhlenbeck"),
        ({"callback": "sb3_rd2.demonstrations.NoSuchCallback"}, "callback: cannot import"),
        ({"callback": [["not", "a", "class"]]}, "callback entries must be a class path"),
    ],
)
def test_values_that_would_fail_later_fail_now(tmp_path, values, message):
    config = write_config(tmp_path / "c.yml", {"Pendulum-v1": {**TINY_DDPG, **values}})
    with pytest.raises(ValueError, match=message):
        prepare_run("ddpg", "Pendulum-v1", tmp_path, config=config)


def test_override_keys_are_checked_too(tmp_path, ddpg_config):
    with pytest.raises(ValueError, match="sequence_length"):
        prepare_run("ddpg", "Pendulum-v1", tmp_path, config=ddpg_config, hyperparams={"sequence_length": 16})


def test_cli_bad_input_is_one_error_line_and_exit_2(tmp_path, capsys, ddpg_config):
    run_dir = tmp_path / "run"
    code = main(["train", "--algo", "ddpg", "--env", "Nope-v0", "--config", str(ddpg_config), "--run-dir", str(run_dir)])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rd2 train: error: unknown env id 'Nope-v0'")
    assert not run_dir.exists()  # nothing was built


def test_train_writes_outputs_and_resumes(tmp_path, ddpg_config, capsys):
    run_dir = tmp_path / "run"
    argv = ["train", "--algo", "ddpg", "--env", "Pendulum-v1", "--config", str(ddpg_config), "--run-dir", str(run_dir)]
    argv += ["--eval-freq", "100", "--eval-episodes", "1", "--no-tensorboard", "-v", "0"]
    assert main([*argv, "--timesteps", "200"]) == 0
    assert "final evaluation" in capsys.readouterr().out
    first = read_evaluations(run_dir / "evaluations.csv")
    assert [row["timesteps"] for row in first] == [100, 200]
    assert json.loads((run_dir / "done.json").read_text())["timesteps"] == 200
    assert yaml.safe_load((run_dir / "hyperparams.yml").read_text())["learning_starts"] == 50
    assert (run_dir / "checkpoint" / "model.zip").exists() and (run_dir / "checkpoint" / "replay_buffer.pkl").exists()

    # An interrupted longer run: no done.json, no final model; the rerun continues from the 200-step checkpoint.
    (run_dir / "done.json").unlink()
    (run_dir / "model.zip").unlink()
    assert main([*argv, "--timesteps", "300"]) == 0
    rows = read_evaluations(run_dir / "evaluations.csv")
    assert [row["timesteps"] for row in rows] == [100, 200, 300]
    # the curve goes on; a restart from zero would have appended 100, 200, 300
    assert [row["mean_return"] for row in rows[:2]] == [row["mean_return"] for row in first]
    from stable_baselines3 import DDPG

    assert DDPG.load(run_dir / "model.zip").num_timesteps == 300

    # A finished run is not trained again.
    mtime = (run_dir / "model.zip").stat().st_mtime_ns
    assert main([*argv, "--timesteps", "300"]) == 0
    assert (run_dir / "model.zip").stat().st_mtime_ns == mtime


def test_recurrent_ppo_with_normalisation_resumes(tmp_path):
    config = write_config(
        tmp_path / "ppo_lstm.yml",
        {
            "Pendulum-v1": {
                "policy": "MlpLstmPolicy",
                "normalize": True,
                "n_envs": 2,
                "n_steps": 32,
                "batch_size": 32,
                "policy_kwargs": "dict(lstm_hidden_size=8, net_arch=[8])",
            }
        },
    )
    spec = prepare_run("ppo_lstm", "Pendulum-v1", tmp_path / "run", config=config, total_timesteps=128, eval_freq=64,
                       n_eval_episodes=1, tensorboard=False)  # fmt: skip
    train(spec)
    assert (tmp_path / "run" / "vecnormalize.pkl").exists()
    assert (tmp_path / "run" / "checkpoint" / "vecnormalize.pkl").exists()
    (tmp_path / "run" / "done.json").unlink()
    spec.total_timesteps = 192
    train(spec)
    assert [row["timesteps"] for row in read_evaluations(tmp_path / "run" / "evaluations.csv")] == [64, 128, 192]
