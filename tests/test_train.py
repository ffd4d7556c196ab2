"""The training entry (sb3_rd2.training) and ``rd2 train``: input checks, outputs, resume."""

from __future__ import annotations

import json
import re

import pytest
import yaml

from sb3_rd2.cli import main
from sb3_rd2.training import RunDir, env_folder_name, prepare_run, read_evaluations, train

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
    run = RunDir(run_dir)
    argv = ["train", "--algo", "ddpg", "--env", "Pendulum-v1", "--config", str(ddpg_config), "--run-dir", str(run_dir)]
    argv += ["--eval-freq", "100", "--eval-episodes", "1", "--no-tensorboard", "-v", "0"]
    assert main([*argv, "--timesteps", "200"]) == 0
    assert "final evaluation" in capsys.readouterr().out
    # the documented layout
    assert {path.name for path in run_dir.iterdir()} == {
        "hyperparams.yml", "evaluations.csv", "checkpoint", "model.zip", "monitor", "done.json", "best"
    }  # fmt: skip
    first = read_evaluations(run.evaluations)
    # Pendulum has no is_success: the best model is the evaluation with the highest return
    best = max(first, key=lambda row: row["mean_return"])
    assert run.best_row()["timesteps"] == best["timesteps"] and run.best_row()["mean_return"] == best["mean_return"]
    assert [row["timesteps"] for row in first] == [100, 200]
    assert json.loads(run.done.read_text())["timesteps"] == 200
    assert yaml.safe_load(run.hyperparams.read_text())["learning_starts"] == 50
    assert {path.name for path in run.checkpoint.iterdir()} == {"model.zip", "replay_buffer.pkl", "monitor_rows.json"}
    (monitor,) = run.monitor.iterdir()
    assert len(monitor.read_text().splitlines()) == 3  # a comment, the header, one 200-step episode

    # An interrupted longer run: no done.json, no final model; the rerun continues from the 200-step checkpoint.
    # It had finished an episode after its checkpoint, which the resumed run plays again: that one goes.
    run.done.unlink()
    run.model.unlink()
    assert json.loads((run.checkpoint / "monitor_rows.json").read_text()) == {monitor.name: 1}
    with monitor.open("a") as file:
        file.write("-1234.5,200,9.9\n-99")  # and the kill cut its next line short
    assert main([*argv, "--timesteps", "400", "-v", "1"]) == 0
    assert f"resuming {run_dir} from its checkpoint at step 200" in capsys.readouterr().out
    rows = read_evaluations(run.evaluations)
    assert [row["timesteps"] for row in rows] == [100, 200, 300, 400]
    # the curve goes on; a restart from zero would have appended 100, 200, 300, 400
    assert [row["mean_return"] for row in rows[:2]] == [row["mean_return"] for row in first]
    lines = monitor.read_text().splitlines()
    assert len(lines) == 4 and "-1234.5,200,9.9" not in lines  # the resumed episode appended, the first kept
    assert all(len(line.split(",")) == 3 for line in lines[1:])
    from stable_baselines3 import DDPG

    assert DDPG.load(run.model).num_timesteps == 400
    best = max(rows, key=lambda row: row["mean_return"])
    assert run.best_row()["mean_return"] == best["mean_return"]
    assert DDPG.load(run.best_model).num_timesteps == run.best_row()["timesteps"] == best["timesteps"]

    # A finished run is not trained again.
    mtime = run.model.stat().st_mtime_ns
    assert main([*argv, "--timesteps", "400"]) == 0
    assert run.model.stat().st_mtime_ns == mtime


def test_the_best_model_is_the_highest_success_rate_then_return(tmp_path):
    from stable_baselines3 import DDPG

    run = RunDir(tmp_path / "run")
    model = DDPG("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8]))

    def row(step, success, mean_return):
        return {"timesteps": step, "mean_return": mean_return, "std_return": 0.0, "success_rate": success,
                "n_episodes": 10}  # fmt: skip

    kept = [run.save_if_best(model, row(*values)) for values in [
        (1, 0.2, -50.0), (2, 0.1, -10.0), (3, 0.2, -40.0), (4, 0.2, -40.0), (5, 0.5, -90.0)
    ]]  # fmt: skip
    # a lower rate loses to any return; a tie in rate goes to the higher return; an equal row keeps the earlier
    assert kept == [True, False, True, False, True]
    assert run.best_row()["timesteps"] == 5 and run.best_model.exists()
    assert not run.save_if_best(model, row(6, float("nan"), 0.0))  # no success information ranks lowest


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
                       n_eval_episodes=1)  # fmt: skip
    train(spec)
    run = RunDir(tmp_path / "run")
    assert run.vec_normalize.exists()
    assert (run.checkpoint / run.vec_normalize.name).exists()
    run.done.unlink()
    spec.total_timesteps = 192
    train(spec)
    assert [row["timesteps"] for row in run.read_evaluations()] == [64, 128, 192]
    # the resumed part is a TensorBoard run of its own, not a second series in the first run
    assert sorted(path.name for path in run.tensorboard.iterdir()) == ["resumed_at_128_0", "run_1"]

    # evaluation gives the final and the best model the observations they were trained on
    import pickle

    import gymnasium as gym
    import numpy as np
    from sb3_contrib import RecurrentPPO

    from sb3_rd2.evaluation import NormalizedPolicy, load_policy

    raw = np.array([[0.6, -0.8, 3.0]], dtype=np.float32)
    for model_file in (run.model, run.best_model):
        policy = load_policy(str(model_file), gym.make("Pendulum-v1"))
        assert isinstance(policy, NormalizedPolicy)
        with (model_file.parent / run.vec_normalize.name).open("rb") as file:
            statistics = pickle.load(file)
        normalized = statistics.normalize_obs(raw)
        assert not np.allclose(normalized, raw)
        expected, _ = RecurrentPPO.load(model_file).predict(normalized, episode_start=np.ones(1, bool), deterministic=True)
        np.testing.assert_allclose(policy.predict(raw, episode_start=np.ones(1, bool))[0], expected, rtol=1e-6)
    # a folder of several models (sb3_rd2/policies/): each finds its own <name>_vecnormalize.pkl, or none
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    (shipped / "normalized.zip").write_bytes(run.model.read_bytes())
    (shipped / "normalized_vecnormalize.pkl").write_bytes(run.vec_normalize.read_bytes())
    (shipped / "raw.zip").write_bytes(run.model.read_bytes())
    policy = load_policy(str(shipped / "normalized.zip"), gym.make("Pendulum-v1"))
    assert isinstance(policy, NormalizedPolicy)
    with run.vec_normalize.open("rb") as file:
        np.testing.assert_array_equal(policy.statistics.obs_rms.mean, pickle.load(file).obs_rms.mean)
    assert not isinstance(load_policy(str(shipped / "raw.zip"), gym.make("Pendulum-v1")), NormalizedPolicy)
    (run.best / run.vec_normalize.name).write_bytes(b"not a pickle")
    with pytest.raises(ValueError, match=r"vecnormalize\.pkl beside MODEL .* cannot be read"):
        load_policy(str(run.best_model), gym.make("Pendulum-v1"))


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--n-envs", "0"], "n_envs must be an integer >= 1, got 0"),
        (["--hyperparams", "policy_kwargs:dict(net_arch=[16], lstm_hiden_size=8)"], "'lstm_hiden_size' .*'lstm_hidden_size'"),
        (["--env", "CartPole-v1"], "rd2 cannot train on CartPole-v1: RD2 needs a continuous Box action space"),
        (["--timesteps", "-5"], "total_timesteps must be a positive number"),
    ],
)
def test_cli_errors_are_one_line_and_leave_no_run_folder(tmp_path, capsys, extra, message):
    run_dir = tmp_path / "run"
    argv = ["train", "--algo", "rd2", "--env", "Pendulum-v1", "--run-dir", str(run_dir), "--timesteps", "100", *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rd2 train: error: ") and re.search(message, err[0]), err
    assert not run_dir.exists()


def test_ctrl_c_is_one_line_that_says_how_to_resume(tmp_path, capsys, ddpg_config, monkeypatch):
    import sb3_rd2.training

    def interrupted(spec):
        RunDir(spec.run_dir).path.mkdir(parents=True)
        raise KeyboardInterrupt

    monkeypatch.setattr(sb3_rd2.training, "train", interrupted)
    run_dir = tmp_path / "run"
    argv = ["train", "--algo", "ddpg", "--env", "Pendulum-v1", "--config", str(ddpg_config), "--run-dir", str(run_dir)]
    assert main([*argv, "--timesteps", "100"]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"rd2 train: interrupted; the same command resumes {run_dir} from the start"]


def test_default_run_folder_is_the_readmes(tmp_path, ddpg_config, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["train", "--algo", "ddpg", "--env", "Pendulum-v1", "--config", str(ddpg_config), "--timesteps", "60"]
    assert main([*argv, "--eval-episodes", "1", "--no-tensorboard", "-v", "0"]) == 0
    assert RunDir(tmp_path / "runs" / "train" / "ddpg" / "Pendulum-v1" / "seed_0").is_finished()
    assert env_folder_name("rd2_envs/PegInHole-L1-v0") == "rd2_envs_PegInHole-L1-v0"  # README, "Command line"


def test_a_trained_agent_continues_with_its_weights_buffer_and_a_budget_from_zero(tmp_path, ddpg_config, capsys):
    import numpy as np
    from stable_baselines3 import DDPG

    first = RunDir(tmp_path / "first")
    train(prepare_run("ddpg", "Pendulum-v1", first.path, config=ddpg_config, total_timesteps=200, eval_freq=100,
                      n_eval_episodes=1, tensorboard=False))  # fmt: skip
    trained = DDPG.load(first.model)
    fresh = DDPG("MlpPolicy", "Pendulum-v1", seed=0, policy_kwargs=dict(net_arch=[16, 16]))

    def actor_weights(model):
        return np.concatenate([p.detach().numpy().ravel() for p in model.actor.parameters()])

    assert not np.allclose(actor_weights(trained), actor_weights(fresh))
    # 40 steps are fewer than the agent's learning_starts (50): no update, so its weights must come out unchanged
    sizes = {}
    for source in (first.model, first.checkpoint / "model.zip"):
        run = RunDir(tmp_path / f"continued_{source.parent.name}")
        spec = prepare_run("ddpg", "Pendulum-v1", run.path, config=ddpg_config, total_timesteps=40, eval_freq=40,
                           n_eval_episodes=1, tensorboard=False, verbose=1, trained_agent=source)  # fmt: skip
        if source == first.model:  # no replay buffer beside it
            with pytest.warns(UserWarning, match=r"has no replay_buffer.pkl beside it: its replay starts empty"):
                train(spec)
        else:
            train(spec)
        assert f"continuing {source} on Pendulum-v1 from step 0" in capsys.readouterr().out
        continued = DDPG.load(run.model)
        np.testing.assert_array_equal(actor_weights(continued), actor_weights(DDPG.load(source)))
        assert continued.num_timesteps == 40
        assert [row["timesteps"] for row in run.read_evaluations()] == [40]
        assert run.done_record()["trained_agent"] == str(source)
        continued.load_replay_buffer(run.checkpoint / "replay_buffer.pkl")
        sizes[source] = continued.replay_buffer.size()
    # the trained agent's checkpoint had its replay buffer beside it: it came along; the final model had none
    trained.load_replay_buffer(first.checkpoint / "replay_buffer.pkl")
    assert sizes[first.checkpoint / "model.zip"] - sizes[first.model] == trained.replay_buffer.size() > 100


def test_a_trained_agent_takes_the_entrys_learner_values_and_keeps_its_buffer_only_with_its_layout(tmp_path):
    from sb3_rd2.apex_ddpg import ApeXDDPG

    entry = {"policy": "MlpPolicy", "learning_starts": 50, "batch_size": 16, "n_step": 3,
             "policy_kwargs": "dict(net_arch=[16])"}  # fmt: skip
    first = RunDir(tmp_path / "first")
    config = write_config(tmp_path / "first.yml", {"Pendulum-v1": entry})
    train(prepare_run("apex_ddpg", "Pendulum-v1", first.path, config=config, total_timesteps=120, eval_freq=120,
                      n_eval_episodes=1, tensorboard=False))  # fmt: skip
    source = first.checkpoint / "model.zip"
    saved = ApeXDDPG.load(source)
    saved.load_replay_buffer(first.checkpoint / "replay_buffer.pkl")
    trained_transitions = saved.replay_buffer.size()
    assert saved.learning_rate == 1e-3 and trained_transitions > 100

    # as rl-zoo: the networks are the saved model's (a policy_kwargs of the entry is not applied), the rest the
    # entry's; the same n_step keeps the buffer, another one starts it empty with a warning naming n_step
    for n_step, kept in ((3, True), (2, False)):
        changed = {**entry, "learning_rate": 2e-4, "learning_starts": 500, "n_step": n_step,
                   "policy_kwargs": "dict(net_arch=[8])"}  # fmt: skip
        config = write_config(tmp_path / f"n{n_step}.yml", {"Pendulum-v1": changed})
        run = RunDir(tmp_path / f"continued_n{n_step}")
        spec = prepare_run("apex_ddpg", "Pendulum-v1", run.path, config=config, total_timesteps=20, eval_freq=20,
                           n_eval_episodes=1, tensorboard=False, trained_agent=source)  # fmt: skip
        if kept:
            train(spec)
        else:
            with pytest.warns(UserWarning, match=r"filled with other n_step than the run's: its replay starts empty"):
                train(spec)
        continued = ApeXDDPG.load(run.model)
        assert continued.learning_rate == 2e-4 and continued.learning_starts == 500 and continued.n_step == n_step
        assert continued.policy_kwargs["net_arch"] == [16]
        continued.load_replay_buffer(run.checkpoint / "replay_buffer.pkl")
        # the continued run adds at most its 20 steps
        size = continued.replay_buffer.size()
        expected = (trained_transitions < size <= trained_transitions + 20) if kept else (0 < size <= 20)
        assert expected, (n_step, size)


def test_a_trained_agent_must_exist_fit_the_env_and_see_the_observations_it_learned_on(tmp_path, ddpg_config, capsys):
    run = RunDir(tmp_path / "first")
    train(prepare_run("ddpg", "Pendulum-v1", run.path, config=ddpg_config, total_timesteps=60, eval_freq=100,
                      n_eval_episodes=1, tensorboard=False))  # fmt: skip
    with pytest.raises(ValueError, match=r"trained_agent: checkpoint '.*missing.zip' does not exist"):
        prepare_run(
            "ddpg",
            "Pendulum-v1",
            tmp_path / "r",
            config=ddpg_config,
            total_timesteps=40,
            trained_agent=tmp_path / "missing.zip",
        )
    normalised = write_config(tmp_path / "n.yml", {"Pendulum-v1": {**TINY_DDPG, "normalize": True}})
    with pytest.raises(ValueError, match=r"has no VecNormalize statistics beside it, but .* sets normalize=True"):
        prepare_run("ddpg", "Pendulum-v1", tmp_path / "r", config=normalised, total_timesteps=40, trained_agent=run.model)
    (run.path / "vecnormalize.pkl").write_bytes(b"")
    with pytest.raises(
        ValueError, match=r"trained on normalised observations \(vecnormalize.pkl beside it\), .* no 'normalize'"
    ):
        prepare_run("ddpg", "Pendulum-v1", tmp_path / "r", config=ddpg_config, total_timesteps=40, trained_agent=run.model)
    (run.path / "vecnormalize.pkl").unlink()

    # another env's spaces: one error line, exit 2, no run folder left behind
    other = write_config(tmp_path / "o.yml", {"MountainCarContinuous-v0": TINY_DDPG})
    run_dir = tmp_path / "other"
    argv = ["train", "--algo", "ddpg", "--env", "MountainCarContinuous-v0", "--config", str(other), "--run-dir",
            str(run_dir), "--timesteps", "40", "-i", str(run.model), "--no-tensorboard"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "trained_agent cannot continue as ddpg on MountainCarContinuous-v0" in err[0], err
    assert not run_dir.exists()


def test_the_recorded_entry_holds_the_budget_the_run_trains_for(tmp_path, ddpg_config):
    config = write_config(tmp_path / "budget.yml", {"Pendulum-v1": {**TINY_DDPG, "n_timesteps": 100000}})
    spec = prepare_run("ddpg", "Pendulum-v1", tmp_path / "run", config=config, total_timesteps=400)
    assert spec.total_timesteps == 400 and spec.hyperparams["n_timesteps"] == 400, "not the entry's 100 000"
    assert prepare_run("ddpg", "Pendulum-v1", tmp_path / "run2", config=config).hyperparams["n_timesteps"] == 100000


def test_the_last_steps_are_checkpointed_and_a_resumed_run_starts_new_episodes(tmp_path, ddpg_config, capsys):
    from sb3_rd2.training.build import build_vec_env
    from sb3_rd2.training.runner import _load_or_create

    run_dir = tmp_path / "run"
    spec = prepare_run(
        "ddpg", "Pendulum-v1", run_dir, config=ddpg_config, total_timesteps=150, eval_freq=100, n_eval_episodes=1,
        tensorboard=False,
    )  # fmt: skip
    train(spec)
    run = RunDir(run_dir)
    assert run.checkpoint_step() == 150  # not only the evaluated step 100: -i checkpoint/ keeps every step
    assert [row["timesteps"] for row in read_evaluations(run.evaluations)] == [100, 150]

    run.done.unlink()  # as if it had been interrupted after its last checkpoint
    env = build_vec_env(spec, spec.n_envs, spec.seed, monitor_dir=None)
    model, resumed = _load_or_create(spec, run, env)
    fresh = build_vec_env(spec, spec.n_envs, spec.seed, monitor_dir=None)
    fresh.seed(spec.seed)
    assert resumed and model.num_timesteps == 150
    assert not (model.get_env().reset() == fresh.reset()).all()  # not the run's first episode again


def test_ctrl_c_after_a_checkpoint_names_the_checkpoints_step(tmp_path, capsys, ddpg_config, monkeypatch):
    import sb3_rd2.training

    real_train = sb3_rd2.training.train

    def interrupted_after_a_checkpoint(spec):
        real_train(spec)
        RunDir(spec.run_dir).done.unlink()
        raise KeyboardInterrupt

    monkeypatch.setattr(sb3_rd2.training, "train", interrupted_after_a_checkpoint)
    run_dir = tmp_path / "run"
    argv = ["train", "--algo", "ddpg", "--env", "Pendulum-v1", "--config", str(ddpg_config), "--run-dir", str(run_dir)]
    assert main([*argv, "--timesteps", "120", "--eval-freq", "100", "--eval-episodes", "1", "--no-tensorboard"]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"rd2 train: interrupted; the same command resumes {run_dir} from step 120"]


def test_seeded_evaluations_play_the_same_episodes_for_every_policy_and_call():
    from stable_baselines3.common.env_util import make_vec_env

    import rd2_envs  # noqa: F401  (registers the ids)
    from sb3_rd2.evaluation import load_policy
    from sb3_rd2.training import evaluate

    def scripted_returns(env_seed: int, seed: int | None) -> list[float]:
        env = make_vec_env("rd2_envs/LapJoint-L2-v0", n_envs=1, seed=env_seed)
        try:
            policy = load_policy("scripted", env)
            return [evaluate(policy, env, 2, timesteps=0, seed=seed)["mean_return"] for _ in range(2)]
        finally:
            env.close()

    first, second = scripted_returns(env_seed=1, seed=7), scripted_returns(env_seed=2, seed=7)
    assert first[0] == first[1] == second[0] == second[1]  # the same two episodes each time
    unseeded = scripted_returns(env_seed=1, seed=None)
    assert unseeded[0] != unseeded[1]  # SB3's evaluate_policy goes on with the env's episodes


@pytest.mark.slow
def test_an_async_run_records_its_actors_episodes_and_resumes_them(tmp_path):
    """The actors' envs write no Monitor files and the learner's env steps no episodes; the learner writes one file
    per actor, cut back on a resume."""
    config = write_config(tmp_path / "apex.yml", {"Pendulum-v1": {
        "policy": "MlpPolicy", "learning_starts": 50, "batch_size": 16, "buffer_size": 4000,
        "policy_kwargs": "dict(net_arch=[16])", "actors": "async", "n_actors": 2, "replay_ratio_cap": 0.05,
    }})  # fmt: skip
    run_dir = tmp_path / "run"
    run = RunDir(run_dir)
    argv = ["train", "--algo", "apex_ddpg", "--env", "Pendulum-v1", "--config", str(config), "--run-dir", str(run_dir)]
    argv += ["--eval-freq", "400", "--eval-episodes", "1", "--no-tensorboard", "-v", "0"]
    assert main([*argv, "--timesteps", "800"]) == 0
    actor_files = [run.monitor / f"actor_{i}.monitor.csv" for i in range(2)]
    assert sorted(run.monitor.iterdir()) == actor_files  # and no empty file of the learner's own env
    episodes = [len(path.read_text().splitlines()) - 2 for path in actor_files]  # a comment and the header
    assert episodes == [2, 2]  # 400 steps of each actor: two 200-step episodes
    assert json.loads((run.checkpoint / "monitor_rows.json").read_text())["actor_0.monitor.csv"] == 2

    run.done.unlink()
    run.model.unlink()
    with actor_files[0].open("a") as file:
        file.write("-1234.5,200,9.9,\n")  # an episode recorded after the checkpoint, which the resumed run plays again
    assert main([*argv, "--timesteps", "1600"]) == 0
    lines = actor_files[0].read_text().splitlines()
    assert "-1234.5,200,9.9," not in lines and sum(line.startswith("#") for line in lines) == 1
    assert len(lines) - 2 == 4
