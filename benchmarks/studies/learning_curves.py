"""The learning-curve figure of several comparisons: one row per panel (a task level), learners and baselines drawn
from the ``curves.csv`` files that ``rd2 compare`` and ``rd2_ablation.py`` write, mean over seeds with 95 % bands
(:func:`sb3_rd2.compare.plot_panels`, the plot of ``rd2 compare``).

Each ``--panel TITLE CURVE [CURVE ...]`` names its curves as ``LABEL=ALGO@CSV``: the rows of ``CSV`` whose ``algo``
column is ``ALGO``, drawn as ``LABEL`` (the labels ``open-loop`` and ``scripted`` are drawn dashed); ``LABEL=run@CSV``
takes a run's own ``evaluations.csv`` (no ``algo`` and ``seed`` columns) as one more seed of ``LABEL``::

    python benchmarks/studies/learning_curves.py --out benchmarks/results/learning_curves.png \\
        --panel PegInHole-L2 "RD2=rd2-curriculum-edge@benchmarks/results/ablation_peginhole_l2_v04_ln_edge_400k/curves.csv" \\
            "scripted=scripted@benchmarks/results/ablation_peginhole_l2_v04_ln_edge_400k/curves.csv"

It also prints each curve's final success over its seeds (Wilson 95 %), the table beside the figure, and with
``--by-step`` each panel's learners side by side at every step all their seeds were evaluated at.
"""

from __future__ import annotations

import argparse
import csv
import pathlib
import re

from sb3_rd2.common.stats import wilson_interval
from sb3_rd2.compare import final_rows, plot_panels

CURVE = re.compile(r"^(?P<label>[^=]+)=(?P<algo>[^@]+)@(?P<path>.+)$")


def read_curve(spec: str, seeds_before: int = 0) -> list[dict]:
    """The rows of one ``LABEL=ALGO@CSV`` curve, relabelled; raises ``ValueError`` on a bad spec or no rows.

    :param seeds_before: seeds of the same label already read: a run's ``evaluations.csv`` is numbered after them
    """
    match = CURVE.match(spec)
    if match is None:
        raise ValueError(f"a curve must be LABEL=ALGO@CSV, got {spec!r}")
    with open(match["path"], newline="") as file:
        table = list(csv.DictReader(file))
    one_run = match["algo"] == "run"
    rows = [
        {
            "algo": match["label"],
            "seed": seeds_before if one_run else int(row["seed"]),
            "timesteps": float(row["timesteps"]),
            "mean_return": float(row["mean_return"]),
            "success_rate": float(row["success_rate"]),
            "n_episodes": float(row["n_episodes"]),
        }
        for row in table
        if one_run or row.get("algo") == match["algo"]
    ]
    if not rows:
        raise ValueError(f"{match['path']} has no rows of algo {match['algo']!r}")
    return rows


def by_step_table(rows: list[dict]) -> str:
    """Markdown: per evaluated step, each learner's success per seed and pooled (Wilson 95 %), for the steps at which
    every seed of every learner was evaluated (the baselines, which do not change with steps, left out)."""
    learners = [label for label in dict.fromkeys(row["algo"] for row in rows) if label not in ("open-loop", "scripted")]
    if not learners:
        return "(no learner in this panel)"
    table: dict[str, dict[int, dict[int, dict]]] = {label: {} for label in learners}
    for row in rows:
        if row["algo"] in table:
            table[row["algo"]].setdefault(int(row["timesteps"]), {})[row["seed"]] = row
    seeds = {label: {seed for runs in steps.values() for seed in runs} for label, steps in table.items()}
    common = sorted(
        set.intersection(*({step for step, runs in table[label].items() if set(runs) == seeds[label]} for label in learners))
    )
    lines = ["| steps | " + " | ".join(f"{label}: seeds | pooled" for label in learners) + " |"]
    lines.append("|---|" + "---|---|" * len(learners))
    for step in common:
        cells = []
        for label in learners:
            runs = [table[label][step][seed] for seed in sorted(seeds[label])]
            episodes = int(sum(run["n_episodes"] for run in runs))
            successes = round(sum(run["success_rate"] * run["n_episodes"] for run in runs))
            low, high = wilson_interval(successes, episodes)
            rates = ", ".join(f"{run['success_rate']:.2f}" for run in runs)
            cells.append(f"{rates} | {successes / episodes:.2f} [{low:.2f}-{high:.2f}]")
        lines.append(f"| {step} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--panel", nargs="+", action="append", required=True, metavar=("TITLE", "CURVE"))
    parser.add_argument("--out", type=pathlib.Path, required=True)
    parser.add_argument("--by-step", action="store_true", help="also print each panel's learners at every step")
    args = parser.parse_args()
    panels = []
    for title, *specs in args.panel:
        if not specs:
            parser.error(f"--panel {title!r} needs at least one curve")
        rows: list[dict] = []
        for spec in specs:
            label = spec.split("=", 1)[0]
            seeds_before = len({row["seed"] for row in rows if row["algo"] == label})
            try:
                rows += read_curve(spec, seeds_before)
            except ValueError as error:
                parser.error(str(error))
        panels.append((title, rows))
        print(f"{title}:")
        for label, finals in final_rows(rows).items():
            episodes = int(sum(row["n_episodes"] for row in finals))
            successes = round(sum(row["success_rate"] * row["n_episodes"] for row in finals))
            low, high = wilson_interval(successes, episodes)
            steps = int(max(row["timesteps"] for row in finals))
            print(f"  {label}: {successes / episodes:.2f} [{low:.2f}, {high:.2f}] over {episodes} episodes, "
                  f"{len(finals)} seeds, at {steps} steps")  # fmt: skip
        if args.by_step:
            print(by_step_table(rows))
    # each panel has its title; the figure's says what the lines and bands are (the titles joined overflow it)
    plot_panels(panels, args.out, lambda _titles: "Evaluation during training: mean over seeds, 95 % confidence band")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
