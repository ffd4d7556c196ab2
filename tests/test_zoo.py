"""The rl-zoo bridge: registration, samplers, and rl_zoo3's own train / enjoy / --optimize with tiny budgets."""

from __future__ import annotations

import re

import optuna
import pytest
import yaml

from sb3_rd2.algorithms import get_algorithm
from sb3_rd2.pbt.space import SEARCH_SPACES
from sb3_rd2.training import constructor_parameters, default_config_path
from sb3_rd2.zoo import SAMPLERS, ZOO_ALGOS, _plot_arguments, convert_params, main, register, train_arguments

TINY_APEX = {
    "n_timesteps": 200,
    "policy": "MlpPolicy",
    "n_envs": 2,
    "learning_starts": 50,
    "batch_size": 16,
    "n_step": 3,
    "policy_kwargs": "dict(net_arch=[16])",
}


def test_register_adds_algorithms_and_samplers():
    import rl_zoo3
    import rl_zoo3.hyperparams_opt as zoo_opt

    assert register() == list(ZOO_ALGOS)
    for name in ZOO_ALGOS:
        assert rl_zoo3.ALGOS[name] is get_algorithm(name)  # the dict rl_zoo3's scripts read
        assert zoo_opt.HYPERPARAMS_SAMPLER[name] is SAMPLERS[name]
        assert zoo_opt.HYPERPARAMS_CONVERTER[name] is convert_params


@pytest.mark.parametrize("algo", ZOO_ALGOS)
def test_samplers_give_constructor_arguments(algo):
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    accepted = constructor_parameters(get_algorithm(algo))
    for _ in range(5):
        trial = study.ask()
        params = SAMPLERS[algo](trial, n_actions=1, n_envs=2, additional_args={})
        assert set(params) <= accepted, set(params) - accepted
        assert 0.95 <= params["gamma"] < 1.0 and params["gradient_steps"] == params["train_freq"]
        assert convert_params(trial.params) == params  # what --trial-id reloads from the storage
        # the ranges are the package's one table of them (sb3_rd2.pbt.space)
        assert set(trial.params) == set(SEARCH_SPACES[algo])
        for name, dimension in SEARCH_SPACES[algo].items():
            value = trial.params[name]
            assert value in dimension.values if hasattr(dimension, "values") else dimension.low <= value <= dimension.high
        study.tell(trial, 0.0)


def test_unknown_script_is_an_error(capsys):
    assert main(["bogus"]) == 2
    assert "expected a script name" in capsys.readouterr().err


TINY_RD2 = {
    "n_timesteps": 200,
    "policy": "LSTMPolicy",
    "n_envs": 2,
    "learning_starts": 50,
    "batch_size": 4,
    "sequence_length": 8,
    "n_step": 3,
    "policy_kwargs": "dict(net_arch=[8], lstm_hidden_size=8)",
}


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--algo", "rd3", "--env", "Pendulum-v1"], "unknown algorithm 'rd3'"),
        (["--algo", "rd2", "--env", "Pendulum-v9"], "unknown env id 'Pendulum-v9'"),
        (["--algo", "apex_ddpg", "--env", "Pendulum-v1", "-conf", "missing.yml"], "cannot read zoo config"),
        (["--algo", "apex_ddpg", "--env", "Pendulum-v1", "-conf", "bad.yml"], "unknown hyperparameter.*'nstep'"),
        (["--algo", "rd2", "--env", "Pendulum-v1", "-n", "-5"], r"-n/--n-timesteps must be a positive number.*-5"),
        (["--algo", "rd2", "--env", "Pendulum-v1", "-n", "0"], r"-n/--n-timesteps must be a positive number.*0"),
        (["--algo", "apex_ddpg", "--env", "Pendulum-v1", "-conf", "typo.yml"], "policy_kwargs.*'net_arc'"),
    ],
)
def test_zoo_train_bad_input_fails_before_rl_zoo3_starts(tmp_path, monkeypatch, capsys, arguments, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.yml").write_text(yaml.safe_dump({"Pendulum-v1": {**TINY_APEX, "nstep": 3}}))
    (tmp_path / "typo.yml").write_text(yaml.safe_dump({"Pendulum-v1": {**TINY_APEX, "policy_kwargs": "dict(net_arc=[8])"}}))
    assert main(["train", *arguments, "-f", "logs"]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "logs").exists()


@pytest.mark.slow
@pytest.mark.parametrize("algo, entry", [("apex_ddpg", TINY_APEX), ("rd2", TINY_RD2)])
def test_zoo_train_then_enjoy(tmp_path, monkeypatch, capsys, algo, entry):
    monkeypatch.chdir(tmp_path)
    (tmp_path / f"{algo}.yml").write_text(yaml.safe_dump({"Pendulum-v1": entry}))
    common = ["--algo", algo, "--env", "Pendulum-v1", "-f", "logs"]
    assert main(["train", *common, "-conf", f"{algo}.yml", "--eval-freq", "100", "--eval-episodes", "1", "--seed", "1"]) == 0
    run = tmp_path / "logs" / algo / "Pendulum-v1_1"
    assert (run / "Pendulum-v1.zip").exists() and (run / "evaluations.npz").exists()
    model = get_algorithm(algo).load(run / "Pendulum-v1.zip")
    assert model.n_step == 3 and model.num_timesteps >= 200  # RD2 collects train_freq steps per round
    capsys.readouterr()
    # enjoy threads the recurrent state through predict(obs, state, episode_start) like RecurrentPPO's
    assert main(["enjoy", *common, "--no-render", "-n", "250", "--exp-id", "1"]) == 0
    assert "Episode Reward" in capsys.readouterr().out


@pytest.mark.slow
def test_zoo_optimize_with_storage(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "apex_ddpg.yml").write_text(yaml.safe_dump({"Pendulum-v1": TINY_APEX}))
    storage = f"sqlite:///{tmp_path / 'optuna.db'}"
    argv = ["train", "--algo", "apex_ddpg", "--env", "Pendulum-v1", "-conf", "apex_ddpg.yml", "-f", "logs", "-optimize"]
    argv += [
        "--n-trials",
        "2",
        "--n-startup-trials",
        "2",
        "--n-evaluations",
        "1",
        "--eval-episodes",
        "1",
        "--storage",
        storage,
    ]
    argv += ["--study-name", "apex", "--no-optim-plots", "--sampler", "random", "--pruner", "none", "--seed", "0"]
    assert main(argv) == 0
    study = optuna.load_study(study_name="apex", storage=storage)
    complete = [trial for trial in study.trials if trial.state == optuna.trial.TrialState.COMPLETE]
    assert len(complete) == 2 and {"n_step", "learning_rate"} <= set(complete[0].params)


@pytest.mark.slow
def test_zoo_train_takes_the_demonstration_callback_from_the_config(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    entry = {
        **TINY_RD2,
        "n_envs": 1,
        "demonstration_bc_weight": 4.0,
        "callback": [{"sb3_rd2.demonstrations.DemonstrationCallback": {"episodes": 1}}],
    }
    (tmp_path / "rd2.yml").write_text(yaml.safe_dump({"rd2_envs/LapJoint-L1-v0": entry}))
    argv = ["train", "--algo", "rd2", "--env", "rd2_envs/LapJoint-L1-v0", "-f", "logs", "-conf", "rd2.yml"]
    assert main([*argv, "--eval-freq", "-1", "--seed", "1"]) == 0
    (run,) = (tmp_path / "logs" / "rd2").glob("rd2_envs-LapJoint-L1-v0_*")
    model = get_algorithm("rd2").load(run / "rd2_envs-LapJoint-L1-v0.zip")
    assert model.demonstration_bc_weight == 4.0
    assert len(model.demonstration_steps) > 30  # one scripted insertion: about 45 steps at L1


def test_plot_scripts_take_the_namespaced_env_id():
    arguments = ["--algo", "rd2", "-e", "rd2_envs/LapJoint-L1-v0", "PendulumNoVel-v1", "-f", "logs/a/b"]
    assert _plot_arguments(arguments) == [
        "--algo",
        "rd2",
        "-e",
        "rd2_envs-LapJoint-L1-v0",
        "PendulumNoVel-v1",
        "-f",
        "logs/a/b",
    ]
    assert _plot_arguments(["--env", "a/b"]) == ["--env", "a-b"]


@pytest.mark.slow
def test_zoo_train_without_conf_reads_the_packages_config_and_plot_train_saves_a_file(tmp_path, monkeypatch, capsys):
    """What a new user types: no -conf (rl_zoo3 has no rd2.yml), then a plot on a machine without a display."""
    import matplotlib

    monkeypatch.chdir(tmp_path)
    arguments = train_arguments(["--algo", "rd2", "--env", "rd2_envs/LapJoint-L1-v0"])
    assert arguments[-2:] == ["-conf", str(default_config_path("rd2"))] and default_config_path("rd2").is_file()
    argv = ["train", "--algo", "rd2", "--env", "rd2_envs/LapJoint-L1-v0", "-n", "400", "-f", "logs", "--seed", "1"]
    assert main(argv) == 0
    (run,) = (tmp_path / "logs" / "rd2").glob("rd2_envs-LapJoint-L1-v0_*")
    model = get_algorithm("rd2").load(run / "rd2_envs-LapJoint-L1-v0.zip")
    assert model.sequence_length == 16 and model.n_envs == 2  # the shipped entry's values
    assert len(model.demonstration_steps) > 0  # its DemonstrationCallback ran
    capsys.readouterr()
    matplotlib.use("Agg")
    plot = ["plot_train", "--algo", "rd2", "--env", "rd2_envs/LapJoint-L1-v0", "-f", "logs", "-y", "success", "-w", "1"]
    assert main(plot) == 0
    assert (tmp_path / "plot_train_1.png").stat().st_size > 5_000
    assert "saved" in capsys.readouterr().out
