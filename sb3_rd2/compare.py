"""Learning-curve comparisons of several algorithms over several seeds on one environment (``rd2 compare``).

Every (algorithm, seed) is one run of :func:`sb3_rd2.training.train` in ``out_dir/<algo>/seed_<k>/``; runs are
independent processes when ``jobs > 1``. On an assembly env the baselines run beside the learners
(:data:`sb3_rd2.evaluation.BASELINES`): ``open-loop``, the level's best open-loop policy, and ``scripted``, the
env's scripted force-guided controller, each evaluated (not trained) once per seed and drawn as a flat dashed
line. After the runs the comparison writes, into ``out_dir``:

- ``curves.csv``: algo, seed, timesteps, mean_return, success_rate, n_episodes (one row per evaluation),
- ``curves.png``: mean return and success rate against timesteps, mean over seeds with a 95 % confidence band
  (Student t over seeds, the paper's figures 5 and 6),
- ``summary.md``: the final evaluation per algorithm: success rate with a Wilson 95 % interval over all final
  evaluation episodes of all seeds, and the mean return with a t interval over seeds.

Rerunning the same command skips finished runs and resumes interrupted ones from their checkpoints.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from sb3_rd2.common.stats import t_interval, wilson_interval
from sb3_rd2.evaluation import BASELINES, OPEN_LOOP, SCRIPTED
from sb3_rd2.training import (
    RunDir,
    RunSpec,
    check_env_id,
    env_folder_name,
    evaluate,
    evaluation_seed,
    make_env_factory,
    prepare_run,
    train,
)

CURVE_COLUMNS = ("algo", "seed", "timesteps", "mean_return", "success_rate", "n_episodes")

# --- planning and running ---------------------------------------------------------------------------------------


@dataclasses.dataclass
class BaselineSpec:
    """One seed of a baseline's evaluation (:data:`BASELINES`)."""

    policy: str
    env_id: str
    run_dir: Path
    seed: int
    n_episodes: int
    timesteps: int
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def label(self) -> str:
        """The name of its curve."""
        return self.policy


def plan(
    env_id: str,
    algos: Sequence[str],
    seeds: int,
    timesteps: int,
    out_dir: str | Path,
    config_dir: str | Path | None = None,
    eval_freq: int | None = None,
    n_eval_episodes: int = 10,
    n_envs: int | None = None,
    vec_env: str = "dummy",
    baselines: bool = True,
    hyperparams: dict[str, Any] | None = None,
    variants: Sequence[tuple[str, str, dict[str, Any]]] = (),
    trained_agent: str | None = None,
) -> list[RunSpec | BaselineSpec]:
    """Check every run of the comparison and return them; raises before any training on bad input.

    :param env_id: the environment id
    :param algos: registered algorithm names, and/or the baselines ``"scripted"`` and ``"open-loop"``; may be empty
        when ``variants`` name the learners
    :param seeds: number of seeds (0 .. seeds-1)
    :param timesteps: training budget of every learner
    :param out_dir: the comparison's directory
    :param config_dir: folder with ``<algo>.yml`` zoo configs; default the shipped ``zoo_configs/``
    :param eval_freq: timesteps between evaluations; default ``timesteps // 10``
    :param n_eval_episodes: episodes per evaluation (the scripted controller gets ``max(n_eval_episodes, 20)``)
    :param n_envs: override of the configs' number of actors
    :param vec_env: ``"dummy"`` or ``"subproc"``
    :param baselines: on an assembly env (``rd2_envs/...``), add the :data:`BASELINES` that ``algos`` lacks
    :param hyperparams: values that override every learner's config entry; its ``env_kwargs`` (the task variant,
        e.g. ``{"sensor_bias": [0, 0]}``) also reach the baselines' envs
    :param variants: ``(label, algo, hyperparams)``: one more learner per entry, ``algo``'s config entry with
        ``hyperparams`` on top (after ``hyperparams`` above), drawn and tabled as ``label`` (an ablation)
    :param trained_agent: the saved model each learner's run continues (a curriculum over levels), as a path with
        the fields ``{label}``, ``{algo}`` and ``{seed}``, e.g. ``runs/compare/L3/{label}/seed_{seed}/model.zip``
    :raises ValueError: for an unknown algorithm or env id, an unreadable config, unknown config keys, bad counts,
        a repeated name
    """
    labels = [*algos, *(label for label, _algo, _values in variants)]
    if not labels:
        raise ValueError("algos or variants must name at least one algorithm")
    if len(set(labels)) != len(labels):
        raise ValueError(f"algos and variant labels must not repeat a name, got {labels}")
    for label, algo, values in variants:
        if not label or "/" in label or label in BASELINES:
            raise ValueError(f"a variant label must be a non-empty folder name other than {BASELINES}, got {label!r}")
        if algo in BASELINES:
            raise ValueError(f"variant {label!r}: the baselines take no hyperparameters, got algo {algo!r}")
        if not isinstance(values, dict):
            raise ValueError(f"variant {label!r}: hyperparams must be a dict, got {values!r}")
    shared = dict(hyperparams or {})
    env_kwargs = dict(shared.get("env_kwargs") or {})
    if not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"seeds must be a positive int, got {seeds!r}")
    if not isinstance(timesteps, int) or timesteps < 1:
        raise ValueError(f"timesteps must be a positive int, got {timesteps!r}")
    out_dir = Path(out_dir)
    eval_freq = eval_freq or max(1, timesteps // 10)
    if baselines and env_id.startswith("rd2_envs/"):
        algos = [*algos, *(b for b in BASELINES if b not in algos)]
    learners = [(algo, algo, shared) for algo in algos if algo not in BASELINES]
    learners += [(label, algo, {**shared, **values}) for label, algo, values in variants]
    runs: list[RunSpec | BaselineSpec] = []
    for label, algo, values in learners:
        config = Path(config_dir) / f"{algo}.yml" if config_dir is not None else None
        for seed in range(seeds):
            spec = prepare_run(
                algo, env_id, out_dir / label / f"seed_{seed}", config=config, hyperparams=values, seed=seed,
                total_timesteps=timesteps, n_envs=n_envs, eval_freq=eval_freq, n_eval_episodes=n_eval_episodes,
                vec_env=vec_env, trained_agent=_trained_agent_path(trained_agent, label, algo, seed),
            )  # fmt: skip
            runs.append(dataclasses.replace(spec, variant="" if label == algo else label))
    for policy in (algo for algo in algos if algo in BASELINES):
        check_baseline(policy, env_id)
        for seed in range(seeds):
            run_dir = out_dir / policy / f"seed_{seed}"
            runs.append(BaselineSpec(policy, env_id, run_dir, seed, max(n_eval_episodes, 20), timesteps, env_kwargs))
    return runs


def _trained_agent_path(template: str | None, label: str, algo: str, seed: int) -> str | None:
    """``template`` with its fields filled for one run."""
    if template is None:
        return None
    try:
        return template.format(label=label, algo=algo, seed=seed)
    except (KeyError, IndexError, ValueError) as error:
        raise ValueError(
            f"trained_agent {template!r} must be a path whose only fields are {{label}}, {{algo}} and {{seed}} "
            f"({type(error).__name__}: {error})"
        ) from None


def check_baseline(policy: str, env_id: str) -> None:
    """The baselines drive only the assembly environments."""
    check_env_id(env_id)
    if not env_id.startswith("rd2_envs/"):
        raise ValueError(f"{policy!r} needs an assembly env (an rd2_envs/... id), got {env_id!r}")


def run_baseline(spec: BaselineSpec) -> None:
    """Evaluate a baseline for one seed; two rows (start and end of the budget) draw a flat line."""
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_rd2.evaluation import load_policy

    run = RunDir(spec.run_dir)
    run.path.mkdir(parents=True, exist_ok=True)
    env = make_vec_env(make_env_factory(spec.env_id, spec.env_kwargs, None), n_envs=1, seed=evaluation_seed(spec.seed))
    try:  # the episodes the learners of the same seed are evaluated on
        row = evaluate(load_policy(spec.policy, env), env, spec.n_episodes, timesteps=0, seed=evaluation_seed(spec.seed))
    finally:
        env.close()
    run.write_evaluations([row, {**row, "timesteps": spec.timesteps}])
    run.mark_done(algo=spec.policy, env_id=spec.env_id, seed=spec.seed, timesteps=spec.timesteps)


def run_one(spec: RunSpec | BaselineSpec) -> str:
    """Run one (algorithm, seed); the entry point of each worker process.

    :return: the run directory
    """
    import time

    import torch

    torch.set_num_threads(1)  # one core per run: runs, not threads, are the parallel unit
    start = time.perf_counter()
    print(f"rd2 compare: {spec.run_dir} started", flush=True)
    if isinstance(spec, BaselineSpec):
        run_baseline(spec)
    else:
        train(spec)
    print(f"rd2 compare: {spec.run_dir} finished in {time.perf_counter() - start:.0f} s", flush=True)
    return str(spec.run_dir)


def exit_with_parent(parent_pid: int, poll_s: float = 1.0) -> None:
    """A worker's initializer: end the worker once the process that started it is gone.

    Killing ``rd2 compare`` (or a study that calls it) otherwise leaves its workers training into the run folders,
    where the same command, run again to resume, starts a second process on the same run. An ended run resumes
    from its last checkpoint.

    :param parent_pid: the starting process's id
    :param poll_s: seconds between two checks
    """
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def run_all(runs: Sequence[RunSpec | BaselineSpec], jobs: int = 1) -> list[tuple[Path, str]]:
    """Run the unfinished runs, ``jobs`` at a time (separate processes when ``jobs > 1``).

    :return: ``(run_dir, error message)`` for each run that failed (the others go on)
    """
    pending = [spec for spec in runs if not RunDir(spec.run_dir).is_finished()]
    failures: list[tuple[Path, str]] = []
    if jobs <= 1 or len(pending) <= 1:
        for spec in pending:
            try:
                run_one(spec)
            except Exception as error:  # one failed run must not lose the others
                failures.append((spec.run_dir, f"{type(error).__name__}: {error}"))
        return failures
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawn, not fork: pybullet clients and torch thread pools do not survive a fork
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(jobs, mp_context=context, initializer=exit_with_parent, initargs=(os.getpid(),)) as pool:
        futures = {pool.submit(run_one, spec): spec for spec in pending}
        for future, spec in futures.items():
            try:
                future.result()
            except Exception as error:
                failures.append((spec.run_dir, f"{type(error).__name__}: {error}"))
    return failures


# --- outputs ----------------------------------------------------------------------------------------------------


def collect(runs: Sequence[RunSpec | BaselineSpec]) -> list[dict[str, Any]]:
    """All evaluation rows of the runs, labelled with algorithm and seed."""
    rows = []
    for spec in runs:
        for row in RunDir(spec.run_dir).read_evaluations():
            rows.append({"algo": spec.label, "seed": spec.seed, **{key: row[key] for key in CURVE_COLUMNS[2:]}})
    return rows


def write_curves(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Write the evaluation rows as ``curves.csv``."""
    with path.open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=CURVE_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def band(rows: Sequence[dict[str, Any]], metric: str) -> dict[str, list[tuple[float, float, float, float]]]:
    """Per algorithm: ``(timesteps, mean, low, high)`` over seeds at each evaluated timestep."""
    grouped: dict[str, dict[float, list[float]]] = defaultdict(lambda: defaultdict(list))
    for row in rows:
        grouped[row["algo"]][row["timesteps"]].append(row[metric])
    return {
        algo: [(steps, *t_interval(values)) for steps, values in sorted(by_steps.items())]
        for algo, by_steps in grouped.items()
    }


def plot_curves(rows: Sequence[dict[str, Any]], path: Path, title: str) -> None:
    """Mean return and success rate against timesteps with 95 % bands; headless (Agg)."""
    plot_panels([(title, rows)], path, "{} (mean over seeds, 95 % confidence band)".format)


def plot_panels(
    panels: Sequence[tuple[str, Sequence[dict[str, Any]]]],
    path: Path,
    suptitle: Callable[[str], str] | None = None,
) -> None:
    """One row per panel (its title and its evaluation rows): mean return and success rate against timesteps, mean
    over seeds with a 95 % t band; the baselines dashed, each held at its last value to the panel's last step.
    Headless (Agg).

    :param panels: ``(title, rows)`` per row of the figure, rows as :func:`collect` returns them
    :param path: the image file
    :param suptitle: the figure's title from the titles joined by ", " (default: the panels' own titles only)
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = [("mean_return", "mean evaluation return"), ("success_rate", "evaluation success rate")]
    colours = curve_colours([row["algo"] for _title, rows in panels for row in rows], plt.rcParams)
    # constrained layout keeps the figure's title clear of the first row's titles at any number of rows
    figure, grid = plt.subplots(len(panels), 2, figsize=(12, 4.5 * len(panels)), squeeze=False, layout="constrained")
    for axes, (title, rows) in zip(grid, panels, strict=True):
        last_step = max((row["timesteps"] for row in rows), default=0.0)
        for axis, (metric, label) in zip(axes, metrics, strict=True):
            for algo, points in band(rows, metric).items():
                if algo in BASELINES and points[-1][0] < last_step:
                    # a baseline does not learn: its line spans the panel, not only the run it was measured beside
                    points = [*points, (last_step, *points[-1][1:])]
                steps, mean, low, high = (list(column) for column in zip(*points, strict=True))
                if metric == "success_rate":  # a rate's t band of a few seeds can leave [0, 1]
                    low, high = [max(0.0, value) for value in low], [min(1.0, value) for value in high]
                linestyle = "--" if algo in BASELINES else "-"
                axis.plot(steps, mean, label=algo, linestyle=linestyle, color=colours[algo])
                axis.fill_between(steps, low, high, color=colours[algo], alpha=0.2)
            if all(math.isnan(row[metric]) for row in rows):
                axis.text(0.5, 0.5, f"the env reports no {metric.split('_')[0]}", ha="center", transform=axis.transAxes)
            axis.set_xlabel("timesteps")
            axis.set_ylabel(label)
            axis.grid(alpha=0.3)
            if len(panels) > 1:
                axis.set_title(title)
        axes[1].set_ylim(-0.05, 1.05)
        axes[0].legend()
    names = ", ".join(title for title, _rows in panels)
    figure.suptitle(suptitle(names) if suptitle else names)
    figure.savefig(path, dpi=120)
    plt.close(figure)


#: the baselines keep one colour in every figure
BASELINE_COLOURS = {OPEN_LOOP: "0.45", SCRIPTED: "black"}


def curve_colours(labels: Sequence[str], rc_params: Any) -> dict[str, Any]:
    """One colour per curve label, the same in every panel: the baselines' own, the learners' from the property
    cycle in order of first appearance.

    :param labels: the curves' labels, repeats allowed
    :param rc_params: matplotlib's ``rcParams`` (its ``axes.prop_cycle``)
    """
    cycle = [entry["color"] for entry in rc_params["axes.prop_cycle"]]
    learners = [label for label in dict.fromkeys(labels) if label not in BASELINE_COLOURS]
    return {**{label: cycle[index % len(cycle)] for index, label in enumerate(learners)}, **BASELINE_COLOURS}


def final_rows(rows: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Per algorithm, the last evaluation row of each seed."""
    last: dict[tuple[str, int], dict[str, Any]] = {}
    for row in rows:
        key = (row["algo"], row["seed"])
        if key not in last or row["timesteps"] >= last[key]["timesteps"]:
            last[key] = row
    finals: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for (algo, _seed), row in sorted(last.items()):
        finals[algo].append(row)
    return finals


def summary_table(rows: Sequence[dict[str, Any]], env_id: str) -> str:
    """Markdown table of the final evaluations: success rate (Wilson 95 %) and mean return (t 95 % over seeds)."""
    lines = [
        f"Final evaluation on `{env_id}`",
        "",
        "| algorithm | seeds | timesteps | success rate [95 % CI] | episodes | mean return [95 % CI] |",
        "|---|---|---|---|---|---|",
    ]
    for algo, finals in final_rows(rows).items():
        episodes = int(sum(row["n_episodes"] for row in finals))
        rates = [row["success_rate"] for row in finals]
        if any(math.isnan(rate) for rate in rates):
            success = "n/a (no is_success)"
        else:
            successes = sum(row["success_rate"] * row["n_episodes"] for row in finals)
            low, high = wilson_interval(round(successes), episodes)
            success = f"{successes / episodes:.2f} [{low:.2f}, {high:.2f}]"
        mean, low_r, high_r = t_interval([row["mean_return"] for row in finals])
        steps = int(max(row["timesteps"] for row in finals))
        lines.append(f"| {algo} | {len(finals)} | {steps} | {success} | {episodes} | {mean:.1f} [{low_r:.1f}, {high_r:.1f}] |")
    return "\n".join(lines) + "\n"


def compare(
    env_id: str,
    algos: Sequence[str],
    seeds: int = 3,
    timesteps: int = 100_000,
    out_dir: str | Path | None = None,
    jobs: int | None = None,
    **plan_kwargs: Any,
) -> dict[str, Any]:
    """Check, run (resuming), and summarise a comparison; see the module docstring for the outputs.

    :param env_id: the environment id
    :param algos: algorithm names and/or the baselines ``"scripted"``, ``"open-loop"``
    :param seeds: seeds per algorithm
    :param timesteps: training budget per run
    :param out_dir: default ``runs/compare/<env id with / replaced>``
    :param jobs: parallel runs; default the number of CPU cores, at most the number of runs
    :param plan_kwargs: passed to :func:`plan` (config_dir, eval_freq, n_eval_episodes, n_envs, vec_env, baselines,
        hyperparams, variants, trained_agent)
    :return: paths of the outputs, the markdown table and the failed runs
    """
    out_dir = Path(out_dir) if out_dir is not None else Path("runs") / "compare" / env_folder_name(env_id)
    runs = plan(env_id, algos, seeds, timesteps, out_dir, **plan_kwargs)
    if jobs is not None and jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    jobs = jobs or min(len(runs), os.cpu_count() or 1)
    failures = run_all(runs, jobs=jobs)
    rows = collect(runs)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"csv": out_dir / "curves.csv", "plot": out_dir / "curves.png", "table": out_dir / "summary.md"}
    write_curves(rows, paths["csv"])
    table = summary_table(rows, env_id)
    paths["table"].write_text(table)
    if rows:
        plot_curves(rows, paths["plot"], env_id)
    return {**paths, "markdown": table, "failures": failures}
