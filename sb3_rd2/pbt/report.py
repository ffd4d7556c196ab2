"""What a finished population leaves behind: the best model, its hyperparameter schedule, plots.

``<checkpoint_dir>/``
    ``best_model.zip``       the best member's latest checkpoint (scores averaged over its lineage's last
                             ready points: :func:`~sb3_rd2.pbt.population.best_trial`)
    ``vecnormalize.pkl``     its VecNormalize statistics, when the entry sets ``normalize`` (``rd2 evaluate``
                             and :func:`sb3_rd2.evaluation.load_policy` read them from beside the model)
    ``best_lineage.json``    the segments that produced it, oldest first, with their hyperparameters (the workers
                             delete the checkpoints of all but the last two segments of each member)
    ``population.json``      every completed segment
    ``scores.png``           each member's evaluation over its own steps (crosses mark exploits)
    ``hyperparameters.png``  each hyperparameter's schedule per member and along the best lineage
"""

from __future__ import annotations

import json
import pathlib
import shutil
from collections.abc import Sequence
from typing import Any

from optuna.trial import FrozenTrial

from sb3_rd2.common.checkpoint import atomic_write
from sb3_rd2.pbt.population import PBTConfig, best_trial, completed, lineage, lineage_record
from sb3_rd2.training.run_dir import VEC_NORMALIZE_FILE, vec_normalize_file


def _copy(source: pathlib.Path, destination: pathlib.Path) -> None:
    with open(source, "rb") as file_in:
        atomic_write(destination, lambda file: shutil.copyfileobj(file_in, file))


def _write_json(path: pathlib.Path, data: Any) -> None:
    atomic_write(path, lambda file: file.write(json.dumps(data, indent=2).encode()))


def write_outputs(config: PBTConfig, trials: Sequence[FrozenTrial]) -> dict[str, pathlib.Path]:
    """Write the best model, the lineage, the population table and the plots into the checkpoint directory.

    :return: name -> path of every file written
    """
    directory = pathlib.Path(config.checkpoint_dir)
    best = best_trial(trials)
    chain = lineage(trials, best)
    paths = {
        "best_model": directory / "best_model.zip",
        "best_lineage": directory / "best_lineage.json",
        "population": directory / "population.json",
        "scores_plot": directory / "scores.png",
        "hyperparameters_plot": directory / "hyperparameters.png",
    }
    _copy(pathlib.Path(best.user_attrs["checkpoint"]), paths["best_model"])
    # the network was trained on normalised observations: without its statistics it would read raw ones
    statistics = vec_normalize_file(best.user_attrs["checkpoint"])
    if statistics is not None:
        paths["vec_normalize"] = directory / VEC_NORMALIZE_FILE
        _copy(statistics, paths["vec_normalize"])
    else:
        (directory / VEC_NORMALIZE_FILE).unlink(missing_ok=True)  # a previous study's, not this model's
    _write_json(
        paths["best_lineage"],
        {
            "algo": config.algo,
            "env_id": config.env_id,
            "best_member": best.user_attrs["member"],
            "segments": lineage_record(chain),
        },
    )
    _write_json(paths["population"], lineage_record(sorted(completed(trials), key=lambda trial: trial.number)))
    plot_scores(trials, paths["scores_plot"])
    plot_hyperparameters(trials, chain, paths["hyperparameters_plot"])
    return paths


def _by_member(trials: Sequence[FrozenTrial]) -> dict[int, list[FrozenTrial]]:
    members: dict[int, list[FrozenTrial]] = {}
    for trial in sorted(completed(trials), key=lambda trial: trial.user_attrs["generation"]):
        members.setdefault(trial.user_attrs["member"], []).append(trial)
    return dict(sorted(members.items()))


def plot_scores(trials: Sequence[FrozenTrial], path: pathlib.Path) -> None:
    """Mean evaluation return (and success rate where the env reports it) per member against its own steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    members = _by_member(trials)
    has_success = any(trial.user_attrs.get("success_rate") is not None for group in members.values() for trial in group)
    metrics = ["mean_return", "success_rate"] if has_success else ["mean_return"]
    figure, axes = plt.subplots(len(metrics), 1, figsize=(7, 3.2 * len(metrics)), squeeze=False)
    for axis, metric in zip(axes[:, 0], metrics, strict=False):
        for member, group in members.items():
            x = [trial.user_attrs["member_steps_end"] for trial in group]
            y = [trial.user_attrs.get(metric) for trial in group]
            (line,) = axis.plot(x, [float("nan") if v is None else v for v in y], marker="o", ms=3, label=f"member {member}")
            exploits = [
                (xi, yi)
                for xi, yi, trial in zip(x, y, group, strict=True)
                if trial.user_attrs.get("exploited_from") is not None
            ]
            if exploits:
                axis.plot(*zip(*exploits, strict=True), "x", color=line.get_color(), ms=8)
        axis.set_ylabel(metric.replace("_", " "))
        axis.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("member environment steps (x: segment started from a copied member)")
    axes[0, 0].legend(fontsize=7, ncol=2)
    axes[0, 0].set_title("PBT population: evaluation at each ready point")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def plot_hyperparameters(trials: Sequence[FrozenTrial], chain: Sequence[FrozenTrial], path: pathlib.Path) -> None:
    """Each hyperparameter's value per segment and member (thin), and along the best lineage (thick, black)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    members = _by_member(trials)
    names = sorted({name for group in members.values() for trial in group for name in trial.params})
    figure, axes = plt.subplots(max(1, len(names)), 1, figsize=(7, 2.4 * max(1, len(names))), squeeze=False)
    for axis, name in zip(axes[:, 0], names, strict=False):
        for member, group in members.items():
            x = [trial.user_attrs["member_steps_start"] for trial in group] + [group[-1].user_attrs["member_steps_end"]]
            y = [trial.params.get(name) for trial in group]
            axis.step(x, [*y, y[-1]], where="post", alpha=0.5, label=f"member {member}")
        # member steps are the steps of the model each segment trains, so the lineage shares the members' axis
        lineage_x = [trial.user_attrs["member_steps_start"] for trial in chain] + [chain[-1].user_attrs["member_steps_end"]]
        lineage_y = [trial.params.get(name) for trial in chain]
        axis.step(lineage_x, [*lineage_y, lineage_y[-1]], where="post", color="k", lw=2, label="best lineage")
        axis.set_ylabel(name, fontsize=8)
        axis.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=3)
    axes[0, 0].set_title("PBT hyperparameter schedules (thick: the best model's lineage)")
    axes[-1, 0].set_xlabel("training steps of the member's model")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
