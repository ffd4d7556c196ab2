"""PBT against independent seeds of the same total budget, on one level (the paper's PBT claim, measured).

Two ways to spend ``population x budget`` env steps on one zoo entry (``--config-dir``, default the
no-demonstration recipe ``zoo_configs/own_experience``):

- ``rd2 pbt``: a population of ``--population`` members of ``--budget`` steps each, the paper's mutable
  hyperparameters (``sb3_rd2.pbt.space``, ``--space``, by default the ``rd2`` space: gradient steps, sequence
  length, hard target updates every so many updates, n-step, iteration length; ``rd2_soft_targets`` keeps the
  entry's soft target updates, as the seeds train them), exploit and explore at every ready point;
- ``rd2 compare``: ``--population`` independent seeds of ``--budget`` steps each with the entry's fixed values,
  beside the open-loop and scripted baselines.

Then the population's best model and every seed's final model are rolled out over the same fresh episodes
(``--episodes``, episode seeds 0 ..), which neither training nor the selecting evaluations used, with the open-loop
and scripted baselines on the same episodes. Both halves resume: run the same command again after a stop. Outputs
in ``--out``: ``seeds/`` (curves, plot, table), ``pbt/`` (best model, lineage, score and hyperparameter plots),
``fresh/`` (each model's cells, which a rerun reuses), ``fresh.md`` (the table printed at the end).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies/pbt_against_seeds.py --env rd2_envs/PegInHole-L2-v0 \\
        --population 4 --budget 100000 --workers 2 --out runs/pbt_against_seeds/PegInHole-L2
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

from sb3_rd2.compare import compare
from sb3_rd2.evaluation import BASELINES, Cell, evaluate_transfer, pool_cells, read_results, write_results
from sb3_rd2.pbt.coordinator import run_pbt
from sb3_rd2.training.run_dir import RunDir

TASKS = {"PegInHole": "peg-in-hole", "LapJoint": "lap-joint"}


def task_and_level(env_id: str) -> tuple[str, int]:
    """``("peg-in-hole", 2)`` for ``rd2_envs/PegInHole-L2-v0``; raises ``ValueError`` for another id."""
    name = env_id.removeprefix("rd2_envs/").removesuffix("-v0")
    task, _, level = name.partition("-L")
    if task not in TASKS or not level.isdigit():
        raise ValueError(f"--env must be a levelled assembly id such as rd2_envs/PegInHole-L2-v0, got {env_id!r}")
    return TASKS[task], int(level)


def fresh_row(label: str, cells: list[Cell]) -> str:
    """One table row: the policy's success over its cells' episodes, pooled, with the Wilson interval."""
    pooled = pool_cells(cells, policy=label)
    low, high = pooled.interval
    per_cell = ", ".join(f"{cell.success_rate:.2f}" for cell in cells)
    counts = f"{pooled.successes} / {pooled.episodes}"
    return f"| {label} | {pooled.success_rate:.2f} [{low:.2f}-{high:.2f}] | {counts} | {per_cell} |"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="rd2_envs/PegInHole-L2-v0")
    parser.add_argument("--config-dir", type=pathlib.Path, default=pathlib.Path("zoo_configs/own_experience"))
    parser.add_argument("--population", type=int, default=4, help="members, and independent seeds")
    parser.add_argument("--budget", type=int, default=100_000, help="env steps per member and per seed")
    parser.add_argument("--workers", type=int, default=2, help="processes for each half")
    parser.add_argument("--ready-every", type=int, default=10, help="iterations per PBT segment")
    parser.add_argument("--pbt-eval-episodes", type=int, default=5, help="episodes per PBT ready point")
    parser.add_argument(
        "--space", help="the population's space (default rd2; rd2_soft_targets: the entry's soft target updates)"
    )
    parser.add_argument("--eval-freq", type=int, default=25_000, help="the seeds' evaluations")
    parser.add_argument("--eval-episodes", type=int, default=20, help="the seeds' evaluations")
    parser.add_argument("--episodes", type=int, default=100, help="fresh episodes per final model")
    parser.add_argument("--algo-kwargs", type=json.loads, default={}, help="JSON values over the entry, both halves")
    parser.add_argument("--out", type=pathlib.Path, required=True)
    args = parser.parse_args(argv)
    task, level = task_and_level(args.env)
    config = args.config_dir / "rd2.yml"
    if not config.is_file():
        parser.error(f"--config-dir {args.config_dir} has no rd2.yml")
    args.out.mkdir(parents=True, exist_ok=True)

    seeds = compare(
        args.env, ["rd2"], seeds=args.population, timesteps=args.budget, out_dir=args.out / "seeds",
        jobs=args.workers, config_dir=args.config_dir, eval_freq=args.eval_freq, n_eval_episodes=args.eval_episodes,
        hyperparams=args.algo_kwargs or None,
    )  # fmt: skip
    print(seeds["markdown"], flush=True)
    if seeds["failures"]:
        print(f"failed seed runs: {seeds['failures']}", file=sys.stderr)
        return 1
    options = {
        "algo": "rd2", "env_id": args.env, "population": args.population, "budget": args.budget,
        "checkpoint_dir": str(args.out / "pbt"), "config": str(config), "ready_every": args.ready_every,
        "eval_episodes": args.pbt_eval_episodes, "algo_kwargs": args.algo_kwargs, "space": args.space,
    }  # fmt: skip
    if run_pbt(f"sqlite:///{(args.out / 'pbt.db').resolve()}", "pbt", options, workers=args.workers) != 0:
        return 1

    models = {"PBT, best member": str(args.out / "pbt" / "best_model.zip")}
    models.update(
        {f"seed {seed}": str(RunDir(args.out / "seeds" / "rd2" / f"seed_{seed}").model) for seed in range(args.population)}
    )
    lines = [
        f"{args.env}: PBT ({args.population} members x {args.budget} steps) against {args.population} independent "
        f"seeds x {args.budget} steps; {args.episodes} fresh episodes (seeds 0-{args.episodes - 1}) each",
        "",
        "| policy | success [95 % CI] | successes | per model |",
        "|---|---|---|---|",
    ]
    seed_cells: list[Cell] = []
    baselines: list[Cell] = []
    fresh_dir = args.out / "fresh"
    for label, model in models.items():
        # each model's cells are kept, so that a stopped run resumes its evaluations too
        cells_csv = fresh_dir / f"{label.replace(',', '').replace(' ', '_')}.csv"
        if cells_csv.is_file():
            cells = read_results(cells_csv)
        else:
            cells = evaluate_transfer(
                model, task, robots=["robotless"], episodes=args.episodes, level=level, algo="rd2",
                baselines=label == "PBT, best member",
            )  # fmt: skip
            write_results(cells, fresh_dir, stem=cells_csv.stem)
        learned = [cell for cell in cells if cell.policy not in BASELINES]
        baselines += [cell for cell in cells if cell.policy in BASELINES]
        if label.startswith("seed"):
            seed_cells += learned
        lines.append(fresh_row(label, learned))
        print(lines[-1], flush=True)
    lines.append(fresh_row(f"{args.population} seeds, pooled", seed_cells))
    lines += [fresh_row(cell.policy, [cell]) for cell in baselines]
    (args.out / "fresh.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
