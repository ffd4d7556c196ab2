"""Learning curves of several seeds as one plot: mean over seeds with a 95 % confidence band, per group.

Takes the CSVs that ``benchmarks/bench_rd2_lapjoint.py`` writes (``timesteps, mean_return, success_rate``), one
group per ``--group LABEL CSV [CSV ...]``, and draws them with :func:`sb3_rd2.compare.plot_curves` (the plot of
``rd2 compare``)::

    python benchmarks/studies/plot_seed_curves.py --title LapJoint-L1 --out benchmarks/results/lapjoint_l1_demos.png \\
        --group "RD2 + 20 demonstrations" results/lapjoint_l1_td3_demo20_seed*.csv \\
        --group "RD2" results/lapjoint_l1_td3_rd2_seed*.csv
"""

from __future__ import annotations

import argparse
import csv
import pathlib

from sb3_rd2.compare import plot_curves


def read_group(label: str, paths: list[str]) -> list[dict]:
    """The rows of every CSV of a group, labelled with the group and the file's index as the seed."""
    rows = []
    for seed, path in enumerate(paths):
        with open(path, newline="") as file:
            for row in csv.DictReader(file):
                rows.append(
                    {
                        "algo": label,
                        "seed": seed,
                        "timesteps": float(row["timesteps"]),
                        "mean_return": float(row["mean_return"]),
                        "success_rate": float(row["success_rate"]),
                    }
                )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--group", nargs="+", action="append", required=True, metavar=("LABEL", "CSV"))
    parser.add_argument("--title", required=True)
    parser.add_argument("--out", type=pathlib.Path, required=True)
    args = parser.parse_args()
    rows = []
    for label, *paths in args.group:
        if not paths:
            parser.error(f"--group {label!r} needs at least one CSV")
        rows += read_group(label, paths)
    plot_curves(rows, args.out, args.title)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
