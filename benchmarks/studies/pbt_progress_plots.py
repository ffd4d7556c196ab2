"""The plots and the segment table of a PBT study that is still running (``rd2 pbt`` writes them only at its end).

Reads the study from its storage and writes ``scores.png`` and ``hyperparameters.png`` (the best lineage so far) with
:mod:`sb3_rd2.pbt.report`'s plotting, and ``population.json``, every completed segment. Reading does not disturb the
workers.

    .venv/bin/python benchmarks/studies/pbt_progress_plots.py \\
        --storage sqlite:///runs/pbt_against_seeds/PegInHole-L2/pbt.db --study pbt \\
        --out runs/pbt_progress
"""

from __future__ import annotations

import argparse
import json
import pathlib

import optuna

from sb3_rd2.pbt.population import best_trial, completed, lineage, lineage_record
from sb3_rd2.pbt.report import plot_hyperparameters, plot_scores


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--storage", required=True, help="the study's storage URL")
    parser.add_argument("--study", required=True, help="study name")
    parser.add_argument("--out", type=pathlib.Path, required=True)
    args = parser.parse_args(argv)
    trials = optuna.load_study(study_name=args.study, storage=args.storage).get_trials()
    done = sorted(completed(trials), key=lambda trial: trial.number)
    if not done:
        parser.error(f"study {args.study!r} has no completed segment yet")
    args.out.mkdir(parents=True, exist_ok=True)
    plot_scores(trials, args.out / "scores.png")
    plot_hyperparameters(trials, lineage(trials, best_trial(trials)), args.out / "hyperparameters.png")
    (args.out / "population.json").write_text(json.dumps(lineage_record(done), indent=1, default=str) + "\n")
    steps = {trial.user_attrs["member"]: trial.user_attrs["member_steps_end"] for trial in done}
    print(f"{len(done)} segments completed; steps per member: {dict(sorted(steps.items()))}; wrote {args.out}")


if __name__ == "__main__":
    main()
