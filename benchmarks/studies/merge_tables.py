"""One transfer table from the CSVs of several ``rd2 evaluate`` runs (cells measured apart, on the same episodes).

``rd2 evaluate`` writes one table per run; a policy's cells and the baselines' are often measured in separate runs
(``--no-baselines``, a later condition). This reads their CSVs (:func:`sb3_rd2.evaluation.read_results`), names the
learned policy, keeps the first of any repeated (policy, robot, condition) cell, and writes ``<stem>.md`` and
``<stem>.csv`` as ``rd2 evaluate`` does.

    .venv/bin/python benchmarks/studies/merge_tables.py --policy rd2_peg_in_hole_L3 \\
        --out benchmarks/results/shipped_peginhole_l3_800k --stem table_III_robotless \\
        runs/eval/peg_l3_800k_seed_1_at_L2/*.csv runs/eval/table3_peg800k_seed_1/*.csv BASELINES.csv
"""

from __future__ import annotations

import argparse
import pathlib
import sys

from sb3_rd2.evaluation import Cell, read_results, result_tables, write_results


def merge(paths: list[pathlib.Path], policy: str | None = None) -> list[Cell]:
    """The cells of every CSV in order, the first of each (policy, robot, condition) kept."""
    cells: dict[tuple[str, str, str], Cell] = {}
    for path in paths:
        for cell in read_results(path, policy=policy):
            cells.setdefault((cell.policy, cell.robot, cell.condition), cell)
    return list(cells.values())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv", nargs="+", type=pathlib.Path, help="results CSVs of rd2 evaluate or rd2 demo")
    parser.add_argument("--policy", help="name for the learned policy's cells (default: as written)")
    parser.add_argument("--out", type=pathlib.Path, required=True, help="folder for <stem>.md and <stem>.csv")
    parser.add_argument("--stem", default="transfer")
    args = parser.parse_args(argv)
    cells = merge(args.csv, args.policy)
    levels = {(cell.task, cell.level) for cell in cells}
    if len(levels) != 1:
        parser.error(f"the CSVs mix tasks or levels {sorted(levels)}; a table holds one task at one level")
    md_path, csv_path = write_results(cells, args.out, stem=args.stem)
    print(result_tables(cells))
    print(f"wrote {md_path} and {csv_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
