"""PBT drives RD2: sequence length and n-step mutate across ready points; the best RD2 member loads and predicts."""

from __future__ import annotations

import pathlib

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState

from sb3_rd2.common.checkpoint import load_checkpoint
from sb3_rd2.pbt.coordinator import prepare_study
from sb3_rd2.pbt.report import write_outputs
from sb3_rd2.pbt.space import SPACE_DEFAULTS, SPACES, Choice, IntRange
from sb3_rd2.pbt.worker import run_worker

TINY_RD2 = {
    "learning_starts": 50,
    "buffer_size": 2000,
    "batch_size": 8,
    "train_freq": 8,
    "policy_kwargs": {"net_arch": [16], "lstm_hidden_size": 16},
}


@pytest.mark.slow
def test_rd2_population(tmp_path: pathlib.Path, monkeypatch) -> None:
    from sb3_rd2.rd2 import RD2

    # The rd2 space scaled down once more, so that three ready points fit a few hundred steps.
    monkeypatch.setitem(
        SPACES,
        "rd2_test",
        {
            "sequence_length": Choice((4, 8)),
            "n_step": IntRange(1, 3),
            "target_update_interval": Choice((10, 20)),
            "iteration_steps": Choice((100,)),
        },
    )
    monkeypatch.setitem(SPACE_DEFAULTS, "rd2_test", SPACE_DEFAULTS["rd2"])
    url = f"sqlite:///{tmp_path / 'pbt.db'}"
    options = dict(
        algo="rd2", env_id="Pendulum-v1", population=2, budget=300, checkpoint_dir=str(tmp_path / "ck"), ready_every=1,
        quantile=0.5, space="rd2_test", eval_episodes=1, algo_kwargs=TINY_RD2,
    )  # fmt: skip
    config, created = prepare_study(url, "rd2", options)
    assert created
    assert run_worker(url, "rd2", verbose=0) == 6

    trials = optuna.load_study(study_name="rd2", storage=url).get_trials()
    assert [trial.state for trial in trials] == [TrialState.COMPLETE] * 6
    by_number = {trial.number: trial for trial in trials}
    exploited = [trial for trial in trials if trial.user_attrs["exploited_from"] is not None]
    # With two members and quantile 0.5 the worse one copies the better one, when that one is at least as far.
    assert len(exploited) >= 1
    layout_changed = []
    for trial in trials:
        if trial.user_attrs["generation"] == 0:
            continue
        previous = next(
            t
            for t in trials
            if t.user_attrs["member"] == trial.user_attrs["member"]
            and t.user_attrs["generation"] == trial.user_attrs["generation"] - 1
        )
        layout_changed.append(any(trial.params[key] != previous.params[key] for key in ("sequence_length", "n_step")))
        assert trial.user_attrs["replay_buffer_kept"] is True  # cut anew into the new windows where they changed
        parent = by_number[trial.user_attrs["parent_trial"]]
        assert trial.user_attrs["num_timesteps_start"] == parent.user_attrs["num_timesteps"]
        assert parent.user_attrs["member_steps_end"] >= previous.user_attrs["member_steps_end"]  # never an older model

    assert set(layout_changed) == {True, False}  # this seed exercises both: the same and a changed window layout
    paths = write_outputs(config, trials)
    model = load_checkpoint(RD2, paths["best_model"])
    best = max(trials, key=lambda trial: (trial.user_attrs["generation"], trial.user_attrs["mean_return"]))
    assert model.sequence_length == best.params["sequence_length"] and model.n_step == best.params["n_step"]
    action, state = model.predict(np.zeros((1, 3), dtype=np.float32), deterministic=True)
    assert action.shape == (1, 1) and state is not None
