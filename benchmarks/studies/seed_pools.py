"""A learner's seeds pooled per level, beside the open-loop and scripted baselines on the same episodes.

Reads the CSVs that ``rd2 evaluate MODEL --task T --robots robotless --level L --no-baselines --out DIR`` wrote
(one ``DIR`` per seed, e.g. the ``STAGE_seed_N`` folders of ``own_experience_chain.sh``) and the baselines'
CSVs of the same levels (``--baselines``: folders of ``rd2 evaluate scripted`` / ``open-loop`` runs on the same
episode seeds). Per level: each pool's success over all its seeds' episodes with the Wilson 95 % interval (which
counts every episode as independent), the seeds' own rates with the 95 % t interval of their mean (the spread
between seeds), and the mean time to insertion, then the baselines, and whether the pool is at least 0.5 above
the open-loop baseline and whether it is above, level with or below the scripted controller (the intervals part or
overlap).

    .venv/bin/python benchmarks/studies/seed_pools.py --task lap-joint \\
        --pool "RD2 L2 400k" benchmarks/results/lap_chain_06/L2_seed_{0,1,2} \\
        --baselines benchmarks/results/levels_contact_breaking_1mm benchmarks/results/demo_100
"""

from __future__ import annotations

import argparse
import pathlib
import sys

from sb3_rd2.common.stats import t_interval
from sb3_rd2.evaluation import BASELINES, OPEN_LOOP, SCRIPTED, Cell, format_insertion_time, pool_cells, read_results


def level_cells(folder: pathlib.Path, task: str, learned: bool) -> dict[int, list[Cell]]:
    """The robotless nominal cells of ``task`` in a folder's CSVs, by level: the learned ones or the baselines."""
    by_level: dict[int, list[Cell]] = {}
    for csv_path in sorted(folder.glob("*.csv")):
        try:
            cells = read_results(csv_path)
        except (ValueError, KeyError):
            continue  # a table that is not rd2 evaluate's (a merged or a study's table)
        for cell in cells:
            if (cell.task, cell.robot, cell.condition) == (task, "robotless", "nominal") and (
                (cell.policy not in BASELINES) == learned
            ):
                by_level.setdefault(cell.level, []).append(cell)
    return by_level


def rate(cell: Cell) -> str:
    low, high = cell.interval
    return f"{cell.success_rate:.2f} [{low:.2f}-{high:.2f}]"


def against(cell: Cell, peer: Cell) -> str:
    """``above`` or ``below`` where the two Wilson intervals part, ``level`` where they overlap."""
    if cell.interval[0] > peer.interval[1]:
        return "above"
    return "below" if cell.interval[1] < peer.interval[0] else "level"


def pool_table(task: str, pools: dict[str, list[pathlib.Path]], baseline_dirs: list[pathlib.Path]) -> str:
    """The markdown table: a row per level with every pool, the two baselines and the two tests."""
    baselines: dict[tuple[int, str], Cell] = {}
    for folder in baseline_dirs:
        for level, cells in level_cells(folder, task, learned=False).items():
            for cell in cells:
                baselines.setdefault((level, cell.policy), cell)  # the first folder named wins
    pooled: dict[str, dict[int, tuple[Cell, list[Cell]]]] = {}
    for label, folders in pools.items():
        seeds = [level_cells(folder, task, learned=True) for folder in folders]
        pooled[label] = {}
        for level in sorted(set().union(*seeds)):
            cells = [seed[level][0] for seed in seeds if level in seed]
            if len(cells) < len(folders):
                print(f"{label}: level {level} has {len(cells)} of {len(folders)} seeds, left out", file=sys.stderr)
                continue
            episodes = {cell.episodes for cell in cells}
            if len(episodes) > 1:
                raise ValueError(f"{label}: level {level}'s seeds ran different episode counts {sorted(episodes)}")
            pooled[label][level] = (pool_cells(cells, policy=label), cells)
    levels = sorted({level for by_level in pooled.values() for level in by_level})
    headers = ["level"]
    for label in pools:
        headers += [f"{label}: pooled (seeds)", "time to insertion", "open-loop + 0.5", "against scripted"]
    headers += ["scripted", "open-loop"]
    lines = ["| " + " | ".join(headers) + " |", "|---" * len(headers) + "|"]
    for level in levels:
        scripted, open_loop = baselines.get((level, SCRIPTED)), baselines.get((level, OPEN_LOOP))
        row = [f"{task} L{level}"]
        for label in pools:
            if level not in pooled[label]:
                row += ["", "", "", ""]
                continue
            cell, seeds = pooled[label][level]
            per_seed = ", ".join(f"{seed.success_rate:.2f}" for seed in seeds)
            # the pooled interval counts every episode as independent; this one is the spread between the seeds
            _, low, high = t_interval([seed.success_rate for seed in seeds])
            spread = f"seeds' t {max(low, 0.0):.2f}-{min(high, 1.0):.2f}"
            row += [f"{rate(cell)} ({per_seed}; {spread})", format_insertion_time(cell)]
            # a margin of exactly 0.5 passes (0.57 - 0.07 is 0.49999... in floating point)
            ahead = open_loop is not None and cell.success_rate - open_loop.success_rate >= 0.5 - 1e-9
            row.append("" if open_loop is None else "yes" if ahead else "no")
            row.append("" if scripted is None else against(cell, scripted))
        row += [rate(scripted) if scripted else "", rate(open_loop) if open_loop else ""]
        lines.append("| " + " | ".join(row) + " |")
    episodes = sorted({seed.episodes for by_level in pooled.values() for _, seeds in by_level.values() for seed in seeds})
    lines += [
        "",
        f"Robotless, nominal; {'/'.join(map(str, episodes))} episodes per seed, pooled with the Wilson 95 % interval; "
        "'against scripted': above or below where the intervals part, level where they overlap.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True, choices=["lap-joint", "peg-in-hole"])
    parser.add_argument(
        "--pool", nargs="+", action="append", required=True, metavar=("LABEL", "DIR"),
        help="a pool's label and its seeds' rd2 evaluate folders; repeat for more pools",
    )  # fmt: skip
    parser.add_argument("--baselines", nargs="+", type=pathlib.Path, default=[], help="folders with the baselines' CSVs")
    parser.add_argument("--out", type=pathlib.Path, help="also write the table here")
    args = parser.parse_args(argv)
    pools: dict[str, list[pathlib.Path]] = {}
    for label, *folders in args.pool:
        if not folders:
            parser.error(f"--pool {label!r} names no folder")
        missing = [folder for folder in folders if not pathlib.Path(folder).is_dir()]
        if missing:
            parser.error(f"--pool {label!r}: no such folder {missing[0]}")
        pools[label] = [pathlib.Path(folder) for folder in folders]
    table = pool_table(args.task, pools, args.baselines)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(table)
    print(table, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
